"""Symbolic derivation of the spatial (8-DOF) quad-payload model; writes ``equations.py``.

Run ``python -m fmus.plant3d.derive`` (or ``python fmus/plant3d/derive.py``)
to regenerate ``fmus/plant3d/equations.py``; ``--out FILE`` writes elsewhere,
``--check`` only reports whether the checked-in file is up to date.  sympy is
needed here and in the tests, never at run time: the generated module uses
only :mod:`math`.

Conventions (the paper's Sec. II, eqs. 1-8)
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

  i.e. ``w = J_2(phi, theta) [phi_dot, theta_dot, psi_dot]^T``.  The paper's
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

Euler-Lagrange, ``d/dt dL/dqdot - dL/dq = Q``, is put in the form of the paper's
eq. 7, ``M(q) qdd + C(q, qd) qd + G(q) = f_ext``, with ``M`` the coefficient of
``qdd``, ``G = dV/dq`` and ``C`` built from the Christoffel symbols of ``M``
(so that ``Mdot - 2 C`` is skew-symmetric); the script asserts, symbolically,
that ``C qd`` equals the velocity terms of the Euler-Lagrange equations, that
``Mdot - 2 C`` is skew, that ``M`` is the Hessian of ``T`` in ``qd``, and that
its Euler-rate map is the paper's eq. 5 and not its eq. 6.  Simplification
uses an exact canonical form of trigonometric polynomials (``canonical``),
not ``trigsimp``: the whole derivation and code generation take about 1.5 s.

The cable tension (positive when the cable pulls) is the axial component of the
payload's equation of motion, ``T = m_l (a_l + g e_z) . n`` with
``n = (X_Q - X_l)/l``; it reduces to the planar plant's formula in the plane.

What ``equations.py`` provides (all plain functions of tuples of floats,
``p = (m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l)``):

* ``dynamics(q, qd, u, p) -> (M, rhs)``: ``M`` as 8 tuples of 8 floats and
  ``rhs = f_ext - C qd - G`` (8 floats), ``u = (u1, tau_x, tau_y, tau_z)``;
* ``coriolis_matrix(q, qd, p)``, ``gravity(q, p)``;
* ``energy(q, qd, p)``, ``power(q, qd, u, p)`` (the power of thrust and torques);
* ``cable_tension(q, qd, qdd, p)``, ``body_rates(q, qd)``, ``payload_position(q, p)``;
* ``solve(M, b)``: ``M^-1 b`` by an unrolled Cholesky factorization over the
  sparsity pattern of ``M`` (raises ``ArithmeticError`` for a pivot <= 0);
* ``BLOCKS``: index ranges of the diagonal blocks of ``M`` (the quad's
  attitude does not couple inertially with translation and swing), checked
  symbolically here; ``solve`` exploits it.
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


class Derivation:
    """The symbolic model, in plain symbols (no functions of time).

    Attributes: ``q, qd, qdd, params, inputs`` (tuples of symbols); ``R``
    (body to inertial), ``J2`` (Euler-rate map), ``w`` (body rates),
    ``X_Q, X_l`` (positions); ``T, V`` (energies); ``F`` (thrust), ``Q``
    (generalized forces, 8x1); ``M`` (8x8), ``C`` (8x8, Christoffel), ``G``
    (8x1), ``rhs = Q - C qd - G``; ``tension``; ``power``; ``blocks``.
    Every expression is in the canonical form of :func:`canonical`.
    """

    def __init__(self):
        self.q = sp.symbols(Q_NAMES, real=True)
        self.qd = sp.symbols(QD_NAMES, real=True)
        self.qdd = sp.symbols(QDD_NAMES, real=True)
        self.params = sp.symbols(PARAM_NAMES, positive=True)
        self.inputs = sp.symbols(INPUT_NAMES, real=True)
        self.angles = self.q[3:]
        m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l = self.params
        u1, tau_x, tau_y, tau_z = self.inputs
        x, y, z, th_l, ph_l, phi, th, psi = self.q
        q, qd, qdd = self.q, self.qd, self.qdd
        n = len(q)
        half = sp.Rational(1, 2)

        def canon(expr):
            return canonical(expr, self.angles)

        def ddt(expr):
            """Total time derivative along q(t): chain rule through q and qd."""
            return sum(sp.diff(expr, a) * ad for a, ad in zip(q, qd)) + sum(
                sp.diff(expr, ad) * add for ad, add in zip(qd, qdd))

        def is_zero(expr):
            return canon(expr) == 0

        # Attitude and body rates: [w]_x = R^T dR/dt.
        R = rot_z(psi) * rot_y(th) * rot_x(phi)
        W = (R.T * R.applyfunc(ddt)).applyfunc(canon)
        assert all(e == 0 for e in (W + W.T)), "R^T R' must be skew-symmetric"
        w = sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])
        eul_d = sp.Matrix(qd[5:])
        J2 = w.jacobian(eul_d).applyfunc(canon)
        assert all(is_zero(e) for e in w - J2 * eul_d), "w must be linear in the Euler rates"
        sphi, cphi, sth, cth = sp.sin(phi), sp.cos(phi), sp.sin(th), sp.cos(th)
        seed_eq5 = sp.Matrix([[1, 0, -sth], [0, cphi, cth * sphi], [0, -sphi, cth * cphi]])
        seed_eq6 = sp.Matrix([[1, 0, sth], [0, cphi, cth * sphi], [0, -sphi, cth * cphi]])
        assert all(is_zero(e) for e in J2 - seed_eq5), "the Euler-rate map must be the paper's eq. 5"
        assert not all(is_zero(e) for e in J2 - seed_eq6)
        assert is_zero(J2.det() - cth), "det J_2 = cos(theta)"

        # Positions (seed eqs. 1-2), velocities, energies, generalized forces.
        X_Q = sp.Matrix([x, y, z])
        X_l = (X_Q + rot_y(ph_l) * rot_x(th_l) * sp.Matrix([0, 0, -l])).applyfunc(canon)
        v_Q, v_l = X_Q.applyfunc(ddt), X_l.applyfunc(ddt)
        J_Q = sp.diag(I_xx, I_yy, I_zz)
        T = canon(half * m_Q * v_Q.dot(v_Q) + half * (w.T * J_Q * w)[0, 0]
                  + half * m_l * v_l.dot(v_l) + half * I_l * (qd[3] ** 2 + qd[4] ** 2))
        V = canon(m_Q * g * z + m_l * g * X_l[2])
        L = T - V
        F = (R * sp.Matrix([0, 0, u1])).applyfunc(canon)
        tau = sp.Matrix([tau_x, tau_y, tau_z])
        # Virtual work: delta W = F . delta X_Q + tau . (w dt), w = J_2 eul_dot.
        Q = sp.Matrix([canon(F.dot(X_Q.diff(a)) + tau.dot(w.diff(ad))) for a, ad in zip(q, qd)])

        # Euler-Lagrange: d/dt dL/dqd - dL/dq = Q.
        el = sp.Matrix([canon(ddt(sp.diff(L, ad)) - sp.diff(L, a)) for a, ad in zip(q, qd)])
        M = el.jacobian(qdd).applyfunc(canon)
        assert M == M.T, "the mass matrix must be symmetric"
        assert all(is_zero(e) for e in el.jacobian(qdd) - sp.hessian(T, qd)), "M must be the Hessian of T in qd"
        rest = el.xreplace({s: 0 for s in qdd})  # C qd + G
        assert all(is_zero(e) for e in el - M * sp.Matrix(qdd) - rest), "the equations must be linear in qdd"
        G = sp.Matrix([canon(sp.diff(V, a)) for a in q])
        assert all(is_zero(e) for e in rest.xreplace({s: 0 for s in qd}) - G), "G must be the qd-free part"

        # Christoffel form: C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k.
        dM = [M.diff(a) for a in q]
        C = sp.Matrix(n, n, lambda i, j: canon(sum(
            half * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * qd[k] for k in range(n))))
        h = (C * sp.Matrix(qd)).applyfunc(canon)
        assert all(is_zero(e) for e in h - (rest - G)), "C qd must be the velocity terms of Euler-Lagrange"
        Mdot = M.applyfunc(ddt)
        S = Mdot - 2 * C
        assert all(is_zero(e) for e in S + S.T), "Mdot - 2 C must be skew-symmetric"

        # Block structure of M: the attitude does not couple with translation and swing.
        assert all(e == 0 for e in M[:5, 5:]), "attitude must not couple inertially with the rest"
        self.blocks = ((0, 5), (5, 8))

        # Cable tension: axial component of the payload's equation of motion.
        a_l = v_l.applyfunc(ddt)
        n_cable = (X_Q - X_l) / l
        tension = canon(m_l * (a_l + sp.Matrix([0, 0, g])).dot(n_cable))
        assert all(sp.diff(tension, s) == 0 for s in qdd[3:]), "tension must not depend on the swing accelerations"

        self.R, self.J2, self.w = R, J2, w.applyfunc(canon)
        self.X_Q, self.X_l = X_Q, X_l
        self.T, self.V, self.F, self.Q = T, V, F, Q
        self.M, self.C, self.G = M, C, G
        self.rhs = (Q - h - G).applyfunc(canon)
        self.tension = tension
        self.power = canon(Q.dot(sp.Matrix(qd)))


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
        if expr.q & (expr.q - 1) == 0:  # a power of two: the float literal is exact
            return repr(float(expr))
        return f"({float(expr.p)!r}/{float(expr.q)!r})"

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
``tests/models/test_plant3d_model.py`` checks that this file is what the script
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
    parts.append("\n\n")
    parts.append(_solver_source(d.M))
    return "".join(parts)


def _solver_source(M):
    """An unrolled Cholesky solve of ``M x = b`` for the sparsity pattern of
    the symbolic ``M``: only the entries of the factor that can be nonzero
    (with fill-in) are computed.  Straight-line code, several times faster in
    CPython than a loop over an 8x8 matrix."""
    n = M.shape[0]
    nz = {(i, j) for i in range(n) for j in range(i + 1) if M[i, j] != 0}
    # Symbolic factorization: L_ij can be nonzero if M_ij is or some L_ik L_jk is (k < j).
    Lnz = set()
    for i in range(n):
        for j in range(i + 1):
            if (i, j) in nz or any((i, k) in Lnz and (j, k) in Lnz for k in range(j)):
                Lnz.add((i, j))
    lines = ["def solve(M, b):",
             '    """x with M x = b, for M as returned by dynamics (symmetric positive definite),',
             "    by an unrolled Cholesky factorization M = L L^T over the nonzero pattern of M.",
             '    Raises ArithmeticError if a pivot is not positive."""']
    for i in range(n):
        lines.append(f"    M{i} = M[{i}]")
    for i in range(n):
        for j in range(i + 1):
            if (i, j) not in Lnz:
                continue
            terms = [f"L{i}_{k}*L{j}_{k}" for k in range(j) if (i, k) in Lnz and (j, k) in Lnz]
            s = f"M{i}[{j}]" + "".join(" - " + t for t in terms)
            if i == j:
                lines.append(f"    s = {s}")
                lines.append("    if not s > 0.0:")
                lines.append(f"        raise ArithmeticError('mass matrix not positive definite: pivot %r in row {i}' % s)")
                lines.append(f"    L{i}_{i} = math.sqrt(s)")
                lines.append(f"    d{i} = 1.0/L{i}_{i}")
            else:
                lines.append(f"    L{i}_{j} = ({s})*d{j}")
    for i in range(n):
        terms = [f"L{i}_{k}*y{k}" for k in range(i) if (i, k) in Lnz]
        lines.append(f"    y{i} = (b[{i}]" + "".join(" - " + t for t in terms) + f")*d{i}")
    for i in range(n - 1, -1, -1):
        terms = [f"L{k}_{i}*x{k}" for k in range(i + 1, n) if (k, i) in Lnz]
        lines.append(f"    x{i} = (y{i}" + "".join(" - " + t for t in terms) + f")*d{i}")
    lines.append("    return [" + ", ".join(f"x{i}" for i in range(n)) + "]")
    return "\n".join(lines) + "\n"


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
    if not args.check:
        from quadpayload_util.files import OutputError, output_file

        try:
            output_file(args.out)  # before the derivation's seconds of sympy, not after
        except OutputError as error:
            parser.error(str(error))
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
