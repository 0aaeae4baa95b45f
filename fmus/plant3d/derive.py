"""Symbolic derivation of the spatial (8-DOF) quad-payload model; writes ``equations.py``.

Run ``python -m fmus.plant3d.derive`` (or ``python fmus/plant3d/derive.py``)
to regenerate ``fmus/plant3d/equations.py``; ``--out FILE`` writes elsewhere,
``--check`` only reports whether the checked-in file is up to date.  sympy is
needed here and in the tests, never at run time: the generated module uses
only :mod:`math`.

Conventions (the seed paper's Sec. II, eqs. 1-8)
------------------------------------------------
* Inertial frame with z up, gravity along -z.  Generalized coordinates
  ``q = [x_Q, y_Q, z_Q, theta_l, phi_l, phi, theta, psi]``: the quad's
  position, the cable's two swing angles and the quad's roll, pitch, yaw.
* Payload (seed eqs. 1-2): ``X_l = X_Q + R_y(phi_l) R_x(theta_l) [0, 0, -l]^T``,
  i.e. ``x_l = x_Q - l cos(theta_l) sin(phi_l)``, ``y_l = y_Q + l sin(theta_l)``,
  ``z_l = z_Q - l cos(theta_l) cos(phi_l)``.  With ``theta_l = 0`` this is the
  planar plant's ``x_l = x_Q - l sin(phi_l)``, ``z_l = z_Q - l cos(phi_l)``:
  ``phi_l`` keeps its sign and meaning, no sign mapping is needed.  (The
  seed's eq. 4, the payload Jacobian, has the wrong sign in both swing entries
  of its first row: they belong to ``x_l = x_Q + l cos(theta_l) sin(phi_l)``,
  which contradicts its eqs. 1-2.  Nothing here uses eq. 4: velocities are
  obtained by differentiating the positions.)
* Attitude: Z-Y-X (yaw-pitch-roll) Euler angles, body-to-inertial rotation
  ``R(phi, theta, psi) = R_z(psi) R_y(theta) R_x(phi)``.  The thrust
  ``u1`` acts along the body z axis, ``F = R [0, 0, u1]^T`` (seed eq. 8),
  which for ``phi = psi = 0`` is the planar plant's ``u1 (sin theta, 0, cos theta)``.
* Body rates from ``[w]_x = R^T dR/dt`` (derived below, not copied)::

      w_x = phi_dot                      - sin(theta)            psi_dot
      w_y =          cos(phi) theta_dot + sin(phi) cos(theta)   psi_dot
      w_z =        - sin(phi) theta_dot + cos(phi) cos(theta)   psi_dot

  i.e. ``w = J_2(phi, theta) [phi_dot, theta_dot, psi_dot]^T``.  The seed's
  eq. 5 (``-sin(theta)`` in the first row) is right for this convention; its
  eq. 6, which repeats the matrix as ``J_2`` with ``+sin(theta)``, has the sign
  wrong.  ``det J_2 = cos(theta)``: the map is singular at ``|theta| = 90 deg``.
* Energies (seed Sec. II-A): ``T = 1/2 m_Q |v_Q|^2 + 1/2 w^T J_Q w
  + 1/2 m_l |v_l|^2 + 1/2 I_l (theta_l_dot^2 + phi_l_dot^2)`` with
  ``J_Q = diag(I_xx, I_yy, I_zz)``; ``V = m_Q g z_Q + m_l g z_l``.  (The
  payload term is the rotational energy of a payload with isotropic inertia
  ``I_l`` about its centre of mass turning with the cable: the cable frame's
  angular velocity ``phi_l_dot e_y + theta_l_dot R_y(phi_l) e_x`` has exactly
  that squared norm.)
* Generalized forces by virtual work: ``Q_i = F . dX_Q/dq_i + tau . dw/dqdot_i``,
  so the thrust enters the three translational equations and the body torques
  ``tau = [tau_x, tau_y, tau_z]`` (body frame) enter the Euler-angle
  equations as ``J_2^T tau``.  The swing equations are unforced.

Euler-Lagrange, ``d/dt dL/dqdot - dL/dq = Q``, is put in the form of the seed's
eq. 7, ``M(q) qdd + C(q, qd) qd + G(q) = f_ext``, with ``M`` the coefficient of
``qdd``, ``G = dV/dq`` and ``C`` built from the Christoffel symbols of ``M``
(so that ``Mdot - 2 C`` is skew-symmetric); the script checks that ``C qd``
equals the velocity terms of the Euler-Lagrange equations.

The cable tension (positive when the cable pulls) is the axial component of the
payload's equation of motion, ``T = m_l (a_l + g e_z) . n`` with
``n = (X_Q - X_l)/l``; it reduces to the planar plant's formula in the plane.

What ``equations.py`` provides (all plain functions of tuples of floats,
``p = (m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l)``):

* ``dynamics(q, qd, u, p) -> (M, rhs)``: ``M`` as 8 tuples of 8 floats and
  ``rhs = f_ext - C qd - G`` (8 floats), ``u = (u1, tau_x, tau_y, tau_z)``;
* ``coriolis_matrix(q, qd, p)``, ``gravity(q, p)``, ``generalized_force(q, u, p)``;
* ``energy(q, qd, p)``, ``power(q, qd, u, p)`` (the power of thrust and torques);
* ``cable_tension(q, qd, qdd, p)``, ``body_rates(q, qd)``, ``payload_position(q, p)``;
* ``BLOCKS``: index ranges of the diagonal blocks of ``M`` (the quad's
  attitude does not couple inertially with translation and swing), checked
  symbolically here and used by the model to solve the two blocks apart.
"""
import argparse
import functools
import sys
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

Q_NAMES = ("x_Q", "y_Q", "z_Q", "theta_l", "phi_l", "phi", "theta", "psi")
QD_NAMES = tuple(n + "_dot" for n in Q_NAMES)
QDD_NAMES = tuple(n + "_ddot" for n in Q_NAMES)
PARAM_NAMES = ("m_Q", "m_l", "l", "g", "I_xx", "I_yy", "I_zz", "I_l")
INPUT_NAMES = ("u1", "tau_x", "tau_y", "tau_z")

OUTPUT = Path(__file__).resolve().parent / "equations.py"


def rot_x(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# -- trigonometric polynomials -------------------------------------------------------
# Every expression of this model is a polynomial in the sines and cosines of the
# angles (and in the velocities, accelerations, parameters and inputs).  Writing
# sin(a) = S_a, cos(a) = C_a and replacing S_a^2 by 1 - C_a^2 until each S_a
# appears at most linearly gives a canonical form: two such expressions are
# equal iff their canonical forms are identical.  This is exact, deterministic
# and much faster than trigsimp.
_ANGLES = None  # filled by Derivation: tuple of the angle symbols


def _trig_symbols(angles):
    return (tuple(sp.Symbol(f"S_{a}") for a in angles), tuple(sp.Symbol(f"C_{a}") for a in angles))


def canonical(expr, angles):
    """The canonical trigonometric-polynomial form of ``expr`` (see above)."""
    S, C = _trig_symbols(angles)
    to_sc = {}
    for a, s_, c_ in zip(angles, S, C):
        to_sc[sp.sin(a)] = s_
        to_sc[sp.cos(a)] = c_
    e = sp.expand(sp.sympify(expr).xreplace(to_sc))
    if any(a in e.free_symbols for a in angles):
        raise ValueError(f"not a polynomial in sin/cos of the angles: {expr}")
    if e == 0:
        return sp.Integer(0)
    n = len(angles)
    poly = sp.Poly(e, *S, *C)
    out = []
    for monom, coeff in poly.terms():
        term = coeff
        for k, s_, c_ in zip(monom[:n], S, C):
            term *= s_ ** (k % 2) * (1 - c_ ** 2) ** (k // 2)
        for k, c_ in zip(monom[n:], C):
            term *= c_ ** k
        out.append(term)
    back = {s_: sp.sin(a) for a, s_ in zip(angles, S)}
    back.update({c_: sp.cos(a) for a, c_ in zip(angles, C)})
    return sp.expand(sp.Add(*out)).xreplace(back)


@functools.lru_cache(maxsize=None)
def derivation():
    """The symbolic model, derived once per process."""
    return Derivation()


# -- code generation --------------------------------------------------------------
class _Printer(PythonCodePrinter):
    """math.sin etc.; small integer powers as products (faster than ** in CPython)."""

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= exp <= 4:
            b = self.parenthesize(base, 100)
            return "*".join([b] * int(exp))
        if exp.is_Integer and -4 <= exp <= -1:
            b = self.parenthesize(base, 100)
            return "1.0/(" + "*".join([b] * int(-exp)) + ")"
        return super()._print_Pow(expr, rational=rational)

    def _print_Rational(self, expr):
        return f"({float(expr.p)!r}/{float(expr.q)!r})" if expr.q != 1 else repr(float(expr.p))

    def _print_Integer(self, expr):
        return repr(float(expr))


_PRINTER = _Printer({"fully_qualified_modules": True, "standard": "python3"})


def _code(expr):
    return _PRINTER.doprint(expr)


def _function(name, args, unpack, exprs, shape, doc):
    """Source of one generated function: ``unpack`` maps argument name ->
    symbols it holds; ``exprs`` is a flat list; ``shape`` is 'scalar', 'vector'
    or (rows, cols)."""
    used = set()
    for e in exprs:
        used |= e.free_symbols
    lines = [f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    for arg, syms in unpack:
        if any(s in used for s in syms):
            targets = ", ".join(str(s) if s in used else "_" for s in syms)
            lines.append(f"    {targets} = {arg}")
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("c"), optimizations="basic", order="canonical")
    for s, e in replacements:
        lines.append(f"    {s} = {_code(e)}")
    vals = [_code(e) for e in reduced]
    if shape == "scalar":
        lines.append(f"    return {vals[0]}")
    elif shape == "vector":
        lines.append("    return (" + ", ".join(vals) + ("," if len(vals) == 1 else "") + ")")
    else:
        rows, cols = shape
        lines.append("    return (")
        for r in range(rows):
            lines.append("        (" + ", ".join(vals[r * cols:(r + 1) * cols]) + "),")
        lines.append("    )")
    return "\n".join(lines) + "\n"


def generate():
    """The text of ``equations.py``."""
    d = derivation()
    q_, qd_, qdd_, u_, p_ = ("q", d.q), ("qd", d.qd), ("qdd", d.qdd), ("u", d.inputs), ("p", d.params)
    n = len(d.q)
    parts = [f'''"""Equations of motion of the spatial quad-payload model.

GENERATED by ``python -m fmus.plant3d.derive`` (sympy {sp.__version__}): do not edit.
The derivation and the conventions are documented in ``fmus/plant3d/derive.py``;
``tests/test_plant3d_model.py`` checks that this file is what the script
generates.  Only the standard library's ``math`` is needed at run time.

Arguments are sequences of floats:
``q = (x_Q, y_Q, z_Q, theta_l, phi_l, phi, theta, psi)``, ``qd`` and ``qdd``
its first and second time derivatives, ``u = (u1, tau_x, tau_y, tau_z)``,
``p = (m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l)``.
"""
import math

Q_NAMES = {Q_NAMES!r}
PARAM_NAMES = {PARAM_NAMES!r}
INPUT_NAMES = {INPUT_NAMES!r}

#: Index ranges [start, stop) of the diagonal blocks of M; every entry of M
#: outside them is identically zero.
BLOCKS = {d.blocks!r}

''']
    flat_M = [d.M[i, j] for i in range(n) for j in range(n)]
    # One CSE over M and rhs together (they share the trigonometric terms).
    exprs = flat_M + list(d.rhs)
    parts.append(_dynamics_source(d, exprs, n))
    parts.append("\n\n")
    parts.append(_function("coriolis_matrix", ("q", "qd", "p"), (q_, qd_, p_),
                           [d.C[i, j] for i in range(n) for j in range(n)], (n, n),
                           "Coriolis/centrifugal matrix C(q, qd) from the Christoffel symbols of M (8 tuples of 8)."))
    parts.append("\n\n")
    parts.append(_function("gravity", ("q", "p"), (q_, p_), list(d.G), "vector", "G(q) = dV/dq (8-tuple)."))
    parts.append("\n\n")
    parts.append(_function("generalized_force", ("q", "u", "p"), (q_, u_, p_), list(d.Q), "vector",
                           "f_ext: thrust R [0, 0, u1] on x_Q, y_Q, z_Q; J_2^T tau on phi, theta, psi (8-tuple)."))
    parts.append("\n\n")
    parts.append(_function("energy", ("q", "qd", "p"), (q_, qd_, p_), [d.T + d.V], "scalar",
                           "Total mechanical energy T + V (J); V = 0 at z = 0."))
    parts.append("\n\n")
    parts.append(_function("power", ("q", "qd", "u", "p"), (q_, qd_, u_, p_), [d.power], "scalar",
                           "Power of thrust and body torques, f_ext . qd (W)."))
    parts.append("\n\n")
    parts.append(_function("cable_tension", ("q", "qd", "qdd", "p"), (q_, qd_, qdd_, p_), [d.tension], "scalar",
                           "Axial cable force m_l (a_l + g e_z) . n (N), n from payload to quad; <= 0 means slack."))
    parts.append("\n\n")
    parts.append(_function("body_rates", ("q", "qd"), (q_, qd_), list(d.w), "vector",
                           "Body angular velocity (w_x, w_y, w_z) = J_2(phi, theta) (phi_dot, theta_dot, psi_dot)."))
    parts.append("\n\n")
    parts.append(_function("payload_position", ("q", "p"), (q_, p_), list(d.X_l), "vector",
                           "Payload position (x_l, y_l, z_l) (m)."))
    return "".join(parts)


def _dynamics_source(d, exprs, n):
    used = set()
    for e in exprs:
        used |= e.free_symbols
    lines = ["def dynamics(q, qd, u, p):",
             '    """Mass matrix M (8 tuples of 8) and right-hand side f_ext - C qd - G (8-tuple)."""']
    for arg, syms in (("q", d.q), ("qd", d.qd), ("u", d.inputs), ("p", d.params)):
        if any(s in used for s in syms):
            lines.append(f"    {', '.join(str(s) if s in used else '_' for s in syms)} = {arg}")
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("c"), optimizations="basic", order="canonical")
    for s, e in replacements:
        lines.append(f"    {s} = {_code(e)}")
    vals = [_code(e) for e in reduced]
    lines.append("    M = (")
    for r in range(n):
        lines.append("        (" + ", ".join(vals[r * n:(r + 1) * n]) + "),")
    lines.append("    )")
    lines.append("    rhs = (" + ", ".join(vals[n * n:]) + ")")
    lines.append("    return M, rhs")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUTPUT, help=f"where to write (default {OUTPUT})")
    parser.add_argument("--check", action="store_true", help="only check that the file is up to date")
    args = parser.parse_args(argv)
    text = generate()
    if args.check:
        current = args.out.read_text() if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is out of date: run python -m fmus.plant3d.derive", file=sys.stderr)
            return 1
        print(f"{args.out} is up to date")
        return 0
    args.out.write_text(text)
    print(f"wrote {args.out} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
