"""N quadcopters carrying one payload on cables that go slack: the pure model.

Bodies, in maximal coordinates (z up, gravity along -z):

* quad ``i`` (``i = 0 .. N-1``): a rigid body of mass ``m_i`` and diagonal
  inertia ``J_i``, position ``X_i``, Z-Y-X Euler angles ``eta_i = (phi,
  theta, psi)`` (``R_i = R_z(psi) R_y(theta) R_x(phi)``), velocity ``V_i``,
  body rates ``w_i``; thrust ``f_i`` along its body z axis and body torques
  ``tau_i`` (the inputs of :mod:`fmus.plant3d`'s force mode);
* the payload: a point mass ``m_L`` at ``X_L``, or a rigid body with
  diagonal inertia ``J_L``, Euler angles ``eta_L`` and body rates ``w_L``;
  cable ``i`` joins quad ``i``'s centre to the payload point ``P_i = X_L +
  R_L r_i`` (``r_i`` in the payload's body frame; 0 for a point mass).

Cable ``i`` is taut or slack on its own.  Taut, it is the unilateral distance
constraint ``|d_i| = l_i``, ``d_i = X_i - P_i``, carrying a tension ``t_i >=
0`` that pulls quad ``i`` along ``-n_i`` and the payload along ``+n_i`` at
``P_i`` (``n_i = d_i/|d_i|``).  Slack, it carries nothing.

The tensions are Lagrange multipliers: with every body's acceleration free of
the cables (``a_i0 = f_i R_i e_3/m_i - g e_3``, ``a_L0 = -g e_3``,
``dw_L0 = J_L^-1 (-w_L x J_L w_L)``), the constraint's second derivative
``n_i . d_i'' = -|d_i'|^2/|d_i|`` for each taut cable is linear in the taut
tensions, ``A t = c`` with

    A_ij = delta_ij/m_i + n_i . n_j/m_L + b_i . J_L^-1 b_j,   b_i = r_i x (R_L^T n_i)
    c_i = n_i . (a_i0 - a_L0) - b_i . dw_L0 - n_i . (w x (w x s_i)) + |d_i'|^2/|d_i|

(``s_i = R_L r_i``, ``w = R_L w_L``).  ``A`` is the inverse mass seen along
the cables: symmetric, positive definite for any set of taut cables (the
diagonal ``1/m_i`` alone is), so one small Cholesky solve per evaluation
gives the exact tensions of that taut set, for any ``N`` and any subset.
This is why the model solves them rather than taking them, as RotorTM does,
from the payload acceleration of the previous evaluation: the lagged tension
is an algebraic loop broken by a delay, whose error depends on the step; the
solved one is the equations.

Events (:class:`CoopMotion`), located inside the RK4 substep as the
single-cable plant's (:mod:`fmus.cable`): taut -> slack where a tension would
go negative; slack -> taut where the distance returns to ``l_i`` while
separating.  Then an impulse (:func:`impulse`) acts along every cable that
is taut or becomes taut at that instant: the newly taut ones' separating
speed ``sigma_i = n_i . d_i'`` becomes ``-e sigma_i`` (``e``: restitution),
the taut ones' stays 0: ``A P = (1 + e) sigma`` (the same matrix, as an
impulse is a tension over an instant).  A taut cable the impulse would push
(``P_i < 0``) goes slack and the system is solved again without it.

The state is one flat tuple (:func:`layout`): per quad ``X, eta, V, w``,
then ``X_L, V_L`` and, for a rigid payload, ``eta_L, w_L``.

The maximal coordinates drift off the constraint by the integrator's error;
at the end of every communication step the taut cables' lengths and separating speeds are
projected back (:meth:`CoopModel.project`: a mass-weighted correction with
the same matrix), so a taut cable keeps its length to round-off.

Singularities: the Z-Y-X Euler angles of quads and payload are singular at
``|theta| = 90 deg``; the model refuses ``|theta| >= 85 deg``
(:data:`ANGLE_LIMIT_DEG`, as :mod:`fmus.plant3d`).
"""
import functools
import importlib
import itertools
import math

from ..checks import ModelInputError
from ..integration import locate

#: Largest |theta| of any body the model accepts (deg), as fmus/plant3d.
ANGLE_LIMIT_DEG = 85.0
_LIMIT = math.radians(ANGLE_LIMIT_DEG)

#: Events located to this width in time (s), as fmus/cable.py.
EVENT_TIME_TOL = 1e-12
#: A slack cable may snap taut only after its distance has been this much
#: (relative, on ``d^2 - l^2``) inside its length, or beyond it by as much:
#: right after slackening the distance is ``l`` to round-off (fmus/cable.py).
GAP_TOL = 1e-10
#: Rebounds per communication step before further jerks are made inelastic,
#: and the slowest rebound: they end a Zeno chain of ever smaller rebounds.
MAX_REBOUNDS = 8
MIN_REBOUND_SPEED = 1e-4
#: A slack cable that meets its length separating slower than this (m/s)
#: becomes taut without a jerk: with several cables a jerk on one can release
#: another, which meets its length again, and so on, ever smaller (a chatter
#: between cables, the Zeno chain of MIN_REBOUND_SPEED between two of them).
MIN_JERK_SPEED = 1e-4
#: Any further event in one step is an error, not a hang.
MAX_EVENTS = 64


def rotation(phi, theta, psi):
    """``R_z(psi) R_y(theta) R_x(phi)`` as 9 floats, row by row."""
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), \
        math.sin(psi)
    return (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
            sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
            -st, ct * sf, ct * cf)


def euler_rates(phi, theta, wx, wy, wz):
    """``(phi_dot, theta_dot, psi_dot)`` of body rates ``w`` (Z-Y-X angles)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct = math.cos(theta)
    a = (sf * wy + cf * wz) / ct
    return wx + a * math.sin(theta), cf * wy - sf * wz, a


def cholesky_solve(A, b):
    """``x`` of ``A x = b``, ``A`` symmetric positive definite (lists of lists)."""
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = A[i][j] - sum(L[i][k] * L[j][k] for k in range(j))
            if i == j:
                if not s > 0.0:
                    raise ModelInputError("the cables' constraint matrix is not positive definite")
                L[i][i] = math.sqrt(s)
            else:
                L[i][j] = s / L[j][j]
    y = [0.0] * n
    for i in range(n):
        y[i] = (b[i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return x


def layout(n, rigid):
    """State indices: ``(quad_base(i), payload_base, size)``; quad ``i``'s
    ``X, eta, V, w`` start at ``12 i``, the payload's ``X_L, V_L`` (and
    ``eta_L, w_L``) at ``12 N``."""
    return 12 * n, 12 * n + (12 if rigid else 6)


def parameter_number(model, key):
    """The number of ``model``'s parameters that a generated derivative
    reads under ``key`` (the keys of ``MAKERS`` in the generated modules,
    fmus/coop_plant/derive.py): ``"g"``, ``"m_L"``, ``("m", i)``,
    ``("1/m", i)``, ``("Jx", i)`` .. ``("Jz", i)``, the differences
    ``("Jz-Jy", i)``, ``("Jx-Jz", i)``, ``("Jy-Jx", i)``, ``("J_L", axis)``,
    ``"JLz-JLy"``, ``"JLx-JLz"``, ``"JLy-JLx"`` and ``("r", i, axis)``."""
    if key == "g":
        return model.g
    if key == "m_L":
        return model.m_L
    if key in ("JLz-JLy", "JLx-JLz", "JLy-JLx"):
        Jx, Jy, Jz = model.J_L
        return {"JLz-JLy": Jz - Jy, "JLx-JLz": Jx - Jz, "JLy-JLx": Jy - Jx}[key]
    name, i = key[0], key[1]
    if name == "m":
        return model.m[i]
    if name == "1/m":
        return 1.0 / model.m[i]
    if name == "J_L":
        return model.J_L[i]
    if name == "r":
        return model.r[i][key[2]]
    Jx, Jy, Jz = model.J[i]
    return {"Jx": Jx, "Jy": Jy, "Jz": Jz, "Jz-Jy": Jz - Jy, "Jx-Jz": Jx - Jz, "Jy-Jx": Jy - Jx}[name]


#: The generated derivatives' modules by N (fmus/coop_plant/derivatives_n<N>.py,
#: written at build time by fmus/coop_plant/derive.py): each is imported
#: when the first model of its N is built and kept here, outside the models,
#: so that it is no part of a model's state and a model rebuilt from a saved
#: state (whatever numbers and payload kind it holds) imports nothing.
_MODULES = {}


def _derivatives(n):
    """``MAKERS`` of the generated module of ``n`` quads (:data:`_MODULES`)."""
    makers = _MODULES.get(n)
    if makers is None:
        name = f"derivatives_n{n}"
        try:
            module = importlib.import_module(f"{__package__}.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"{__package__}.{name}":
                raise
            # an FMU carries its own N's module only (fmus/build.py)
            raise ModelInputError(f"the derivative of {n} quads ({name}.py) is not in this copy of "
                                  f"{__package__}: regenerate it with python -m fmus.coop_plant.derive") from None
        makers = _MODULES[n] = module.MAKERS
    return makers


@functools.lru_cache(maxsize=1024)
def _bound(key):
    """The derivative of ``key = (N, rigid, taut set, numbers)``: the
    generated maker given the numbers (a closure, no code made), kept by the
    numbers so that a model rebuilt from the same parameters finds it."""
    n, rigid, taut, numbers = key
    return _MODULES[n][rigid, taut][0](numbers)


class CoopModel:
    """The equations of :mod:`fmus.coop_plant.model` for fixed parameters.

    Parameters
    ----------
    m : sequence of float
        Quad masses (kg), one per quad.
    J : sequence of (float, float, float)
        Quad inertias ``(J_xx, J_yy, J_zz)`` (kg m^2).
    l : sequence of float
        Cable lengths (m).
    m_L : float
        Payload mass (kg).
    J_L : (float, float, float) or None
        Payload inertia (kg m^2); None: a point mass.
    r : sequence of (float, float, float)
        Attachment points in the payload's body frame (m); zeros for a point mass.
    g : float
        Gravitational acceleration (m/s^2).
    """

    def __init__(self, m, J, l, m_L, J_L=None, r=None, g=9.81):
        self.n = n = len(m)
        if not 1 <= n <= 6:
            raise ModelInputError(f"the model carries 1 to 6 quads, got {n}")
        self.m, self.J, self.l = [float(x) for x in m], [tuple(map(float, j)) for j in J], [float(x) for x in l]
        if len(self.J) != n or len(self.l) != n:
            raise ModelInputError(f"{n} quads need {n} inertias and {n} cable lengths, got {len(self.J)} and "
                                  f"{len(self.l)}")
        self.m_L, self.g = float(m_L), float(g)
        self.rigid = J_L is not None
        self.J_L = tuple(map(float, J_L)) if self.rigid else None
        self.r = [tuple(map(float, ri)) for ri in r] if r is not None else [(0.0, 0.0, 0.0)] * n
        if len(self.r) != n:
            raise ModelInputError(f"{n} quads need {n} attachment points, got {len(self.r)}")
        if not self.rigid and any(any(c != 0.0 for c in ri) for ri in self.r):
            raise ModelInputError("a point-mass payload has its attachment points at its centre (r = 0)")
        self.base, self.size = layout(n, self.rigid)
        #: per taut set, the key of its derivative bound to this model's numbers (:func:`_bound`)
        self._keys = {taut: (n, rigid, taut, tuple(parameter_number(self, key) for key in keys))
                      for (rigid, taut), (_, keys) in _derivatives(n).items() if rigid == self.rigid}

    # -- kinematics --------------------------------------------------------------
    def payload_frame(self, y):
        """``(R_L, w)``: the payload's rotation (9 floats) and world angular velocity."""
        if not self.rigid:
            return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
        b = self.base
        R = rotation(y[b + 6], y[b + 7], y[b + 8])
        wx, wy, wz = y[b + 9], y[b + 10], y[b + 11]
        return R, (R[0] * wx + R[1] * wy + R[2] * wz, R[3] * wx + R[4] * wy + R[5] * wz,
                   R[6] * wx + R[7] * wy + R[8] * wz)

    def cables(self, y):
        """Per cable ``(d, dist, n, d_dot, b, kappa, s)``: the vector from the
        attachment point to the quad, its length and direction, its rate, the
        body-frame lever ``b = r x R^T n``, ``n . (w x (w x s))``, and ``s = R r``."""
        R, w = self.payload_frame(y)
        base = self.base
        XL, VL = y[base:base + 3], y[base + 3:base + 6]
        out = []
        for i, (rx, ry, rz) in enumerate(self.r):
            s = (R[0] * rx + R[1] * ry + R[2] * rz, R[3] * rx + R[4] * ry + R[5] * rz,
                 R[6] * rx + R[7] * ry + R[8] * rz)
            k = 12 * i
            d = (y[k] - XL[0] - s[0], y[k + 1] - XL[1] - s[1], y[k + 2] - XL[2] - s[2])
            dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            nv = (d[0] / dist, d[1] / dist, d[2] / dist)
            ws = (w[1] * s[2] - w[2] * s[1], w[2] * s[0] - w[0] * s[2], w[0] * s[1] - w[1] * s[0])
            dd = (y[k + 6] - VL[0] - ws[0], y[k + 7] - VL[1] - ws[1], y[k + 8] - VL[2] - ws[2])
            wws = (w[1] * ws[2] - w[2] * ws[1], w[2] * ws[0] - w[0] * ws[2], w[0] * ws[1] - w[1] * ws[0])
            kappa = nv[0] * wws[0] + nv[1] * wws[1] + nv[2] * wws[2]
            # R^T n, then r x R^T n
            nb = (R[0] * nv[0] + R[3] * nv[1] + R[6] * nv[2], R[1] * nv[0] + R[4] * nv[1] + R[7] * nv[2],
                  R[2] * nv[0] + R[5] * nv[1] + R[8] * nv[2])
            bv = (ry * nb[2] - rz * nb[1], rz * nb[0] - rx * nb[2], rx * nb[1] - ry * nb[0])
            out.append((d, dist, nv, dd, bv, kappa, s))
        return out

    def inverse_mass(self, cab, idx):
        """``A`` restricted to the cables ``idx`` (see the module docstring)."""
        mL, JL = self.m_L, self.J_L
        A = []
        for i in idx:
            ni, bi = cab[i][2], cab[i][4]
            row = []
            for j in idx:
                nj, bj = cab[j][2], cab[j][4]
                a = (ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2]) / mL
                if JL is not None:
                    a += bi[0] * bj[0] / JL[0] + bi[1] * bj[1] / JL[1] + bi[2] * bj[2] / JL[2]
                if i == j:
                    a += 1.0 / self.m[i]
                row.append(a)
            A.append(row)
        return A

    # -- dynamics ------------------------------------------------------------------
    def derivative(self, y, u, taut):
        """``(dy/dt, tensions)`` at state ``y`` with inputs ``u`` (per quad
        ``(f, tau_x, tau_y, tau_z)``) and ``taut`` (per cable, bool); the
        tension of a slack cable is 0.  The straight-line code generated for
        this N, payload kind and taut set (fmus/coop_plant/derivatives_n<N>.py,
        written by fmus/coop_plant/derive.py), bound to this model's numbers."""
        return _bound(self._keys[tuple(bool(x) for x in taut)])(y, u)

    def derivative_loops(self, y, u, taut):
        """:meth:`derivative` as loops over the cables, the readable form of the
        generated code (the tests compare both with the reference).

        ``(dy/dt, tensions)`` at state ``y`` with inputs ``u`` (per quad
        ``(f, tau_x, tau_y, tau_z)``) and ``taut`` (per cable, bool); the
        tension of a slack cable is 0.

        The hot path of the plant (every RK4 stage): the geometry of
        :meth:`cables` and the matrix of :meth:`inverse_mass` written out in
        place, which halves its cost in CPython; the tests check it against
        the independent reference."""
        n, base, g, rigid = self.n, self.base, self.g, self.rigid
        cos, sin = math.cos, math.sin
        dy = [0.0] * self.size
        acc = []
        for i in range(n):
            k = 12 * i
            phi, theta, psi, wx, wy, wz = y[k + 3], y[k + 4], y[k + 5], y[k + 9], y[k + 10], y[k + 11]
            if not -_LIMIT < theta < _LIMIT:
                raise _angle_error(f"theta of quad {i + 1}", theta)
            f, tx, ty, tz = u[i]
            Jx, Jy, Jz = self.J[i]
            cf, sf, ct, st, cp, sp = cos(phi), sin(phi), cos(theta), sin(theta), cos(psi), sin(psi)
            fm = f / self.m[i]
            acc.append([fm * (cp * st * cf + sp * sf), fm * (sp * st * cf - cp * sf), fm * ct * cf - g])
            dy[k], dy[k + 1], dy[k + 2] = y[k + 6], y[k + 7], y[k + 8]
            e = (sf * wy + cf * wz) / ct
            dy[k + 3], dy[k + 4], dy[k + 5] = wx + e * st, cf * wy - sf * wz, e
            dy[k + 9] = (tx - (Jz - Jy) * wy * wz) / Jx
            dy[k + 10] = (ty - (Jx - Jz) * wz * wx) / Jy
            dy[k + 11] = (tz - (Jy - Jx) * wx * wy) / Jz
        xL, yL, zL, uL, vL, wL = y[base:base + 6]
        aLx = aLy = 0.0
        aLz = -g
        if rigid:
            pL, tL, sL = y[base + 6], y[base + 7], y[base + 8]
            if not -_LIMIT < tL < _LIMIT:
                raise _angle_error("theta_L of the payload", tL)
            bx, by, bz = y[base + 9], y[base + 10], y[base + 11]
            JLx, JLy, JLz = self.J_L
            d0x, d0y, d0z = -(JLz - JLy) * by * bz / JLx, -(JLx - JLz) * bz * bx / JLy, -(JLy - JLx) * bx * by / JLz
            cf, sf, ct, st, cp, sp = cos(pL), sin(pL), cos(tL), sin(tL), cos(sL), sin(sL)
            e = (sf * by + cf * bz) / ct
            dy[base + 6], dy[base + 7], dy[base + 8] = bx + e * st, cf * by - sf * bz, e
            R0, R1, R2 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
            R3, R4, R5 = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
            R6, R7, R8 = -st, ct * sf, ct * cf
            Wx, Wy, Wz = R0 * bx + R1 * by + R2 * bz, R3 * bx + R4 * by + R5 * bz, R6 * bx + R7 * by + R8 * bz
            dwx, dwy, dwz = d0x, d0y, d0z
        tensions = [0.0] * n
        idx = [i for i in range(n) if taut[i]]
        if idx:
            ns, bs, c = [], [], []
            for i in idx:
                k = 12 * i
                if rigid:
                    rx, ry, rz = self.r[i]
                    sx, sy, sz = R0 * rx + R1 * ry + R2 * rz, R3 * rx + R4 * ry + R5 * rz, R6 * rx + R7 * ry + R8 * rz
                    dx, dyy, dz = y[k] - xL - sx, y[k + 1] - yL - sy, y[k + 2] - zL - sz
                    wsx, wsy, wsz = Wy * sz - Wz * sy, Wz * sx - Wx * sz, Wx * sy - Wy * sx
                    ex, ey, ez = y[k + 6] - uL - wsx, y[k + 7] - vL - wsy, y[k + 8] - wL - wsz
                else:
                    dx, dyy, dz = y[k] - xL, y[k + 1] - yL, y[k + 2] - zL
                    ex, ey, ez = y[k + 6] - uL, y[k + 7] - vL, y[k + 8] - wL
                dist = math.sqrt(dx * dx + dyy * dyy + dz * dz)
                nx, ny, nz = dx / dist, dyy / dist, dz / dist
                a = acc[i]
                ci = nx * a[0] + ny * a[1] + nz * (a[2] + g) + (ex * ex + ey * ey + ez * ez) / dist
                if rigid:
                    ci -= nx * (Wy * wsz - Wz * wsy) + ny * (Wz * wsx - Wx * wsz) + nz * (Wx * wsy - Wy * wsx)
                    mx, my, mz = R0 * nx + R3 * ny + R6 * nz, R1 * nx + R4 * ny + R7 * nz, R2 * nx + R5 * ny + R8 * nz
                    b = (ry * mz - rz * my, rz * mx - rx * mz, rx * my - ry * mx)
                    ci -= b[0] * d0x + b[1] * d0y + b[2] * d0z
                    bs.append(b)
                ns.append((nx, ny, nz))
                c.append(ci)
            mL = self.m_L
            A = []
            for p_, i in enumerate(idx):
                ni = ns[p_]
                row = []
                for q_, j in enumerate(idx):
                    nj = ns[q_]
                    v = (ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2]) / mL
                    if rigid:
                        bi, bj = bs[p_], bs[q_]
                        v += bi[0] * bj[0] / JLx + bi[1] * bj[1] / JLy + bi[2] * bj[2] / JLz
                    if i == j:
                        v += 1.0 / self.m[i]
                    row.append(v)
                A.append(row)
            if len(idx) == 1:
                t = [c[0] / A[0][0]]
            elif len(idx) == 2:
                a00, a01, a11 = A[0][0], A[0][1], A[1][1]
                det = a00 * a11 - a01 * a01
                t = [(a11 * c[0] - a01 * c[1]) / det, (a00 * c[1] - a01 * c[0]) / det]
            else:
                t = cholesky_solve(A, c)
            for p_, (i, ti) in enumerate(zip(idx, t)):
                tensions[i] = ti
                nx, ny, nz = ns[p_]
                tm = ti / self.m[i]
                a = acc[i]
                a[0] -= tm * nx
                a[1] -= tm * ny
                a[2] -= tm * nz
                tl = ti / mL
                aLx += tl * nx
                aLy += tl * ny
                aLz += tl * nz
                if rigid:
                    b = bs[p_]
                    dwx += ti * b[0] / JLx
                    dwy += ti * b[1] / JLy
                    dwz += ti * b[2] / JLz
        for i in range(n):
            k = 12 * i
            dy[k + 6], dy[k + 7], dy[k + 8] = acc[i]
        dy[base], dy[base + 1], dy[base + 2] = uL, vL, wL
        dy[base + 3], dy[base + 4], dy[base + 5] = aLx, aLy, aLz
        if rigid:
            dy[base + 9], dy[base + 10], dy[base + 11] = dwx, dwy, dwz
        return dy, tensions

    def apply_impulses(self, y, cab, idx, P):
        """``y`` with impulses ``P`` along the cables ``idx`` (pulling the payload along ``+n``)."""
        y = list(y)
        base = self.base
        for i, Pi in zip(idx, P):
            nv, bv = cab[i][2], cab[i][4]
            k = 12 * i
            for a in range(3):
                y[k + 6 + a] -= Pi * nv[a] / self.m[i]
                y[base + 3 + a] += Pi * nv[a] / self.m_L
            if self.rigid:
                for a in range(3):
                    y[base + 9 + a] += Pi * bv[a] / self.J_L[a]
        return y

    def separating_speeds(self, cab):
        """``sigma_i = n_i . d_i'`` of every cable (> 0: quad and attachment point separate)."""
        return [c[2][0] * c[3][0] + c[2][1] * c[3][1] + c[2][2] * c[3][2] for c in cab]

    def impulse(self, y, taut, new, e):
        """The jerk when the cables ``new`` snap taut while ``taut`` are taut.

        The impulses ``P >= 0`` along the taut and new cables ``C`` make each
        new cable's separating speed ``sigma_i`` become ``-e sigma_i`` and keep
        each taut one's at 0 (``A P = (1 + e) sigma`` on the cables that take
        an impulse, the same matrix as the tensions'); a cable of ``C`` that
        takes none must not separate faster than that afterwards.  That is a
        linear complementarity problem with a symmetric positive definite
        matrix, so it has one solution; for N <= 6 the subsets of ``C`` are
        tried from the largest down (at most 64 small solves).  A taut cable
        without an impulse goes slack; a new one stays slack.  Returns ``(y',
        P per cable, cables that went slack, cables that snapped taut)``."""
        cab = self.cables(y)
        sigma = self.separating_speeds(cab)
        C = sorted(set(i for i in range(self.n) if taut[i]) | set(new))
        target = {i: (-e * sigma[i] if i in new else 0.0) for i in C}
        A_all = self.inverse_mass(cab, C)
        row = {i: r for i, r in zip(C, A_all)}
        col = {i: k for k, i in enumerate(C)}
        tol = 1e-12 * (1.0 + max(abs(sigma[i]) for i in C))
        found = None
        for size in range(len(C), 0, -1):
            for S in itertools.combinations(C, size):
                A = [[row[i][col[j]] for j in S] for i in S]
                P = cholesky_solve(A, [sigma[i] - target[i] for i in S])
                if min(P) < 0.0:
                    continue
                after = {j: sigma[j] - sum(row[j][col[k]] * p for k, p in zip(S, P)) for j in C if j not in S}
                if all(v <= target[j] + tol for j, v in after.items()):
                    found = (list(S), P)
                    break
            if found:
                break
        if found is None:  # not reached for a positive definite A; nothing is applied rather than a guess
            return list(y), [0.0] * self.n, [], []
        S, P = found
        Pn = [0.0] * self.n
        for i, p in zip(S, P):
            Pn[i] = p
        released = [i for i in C if taut[i] and i not in S]
        joined = [i for i in new if i in S]
        return self.apply_impulses(y, cab, S, P), Pn, released, joined

    def project(self, y, taut, iterations=1):
        """``y`` moved onto the taut cables' constraints: lengths to ``l_i``,
        separating speeds to 0, by the mass-weighted least correction (the
        impulse system's matrix ``A``).  The payload's attitude is corrected
        through its Euler angles to first order, which the iteration makes
        exact to round-off
        (one iteration leaves an error of the order of the square of the drift)."""
        idx = [i for i in range(self.n) if taut[i]]
        if not idx:
            return y
        y = list(y)
        base = self.base
        for _ in range(iterations):
            cab = self.cables(y)
            err = [cab[i][1] - self.l[i] for i in idx]
            if max(abs(x) for x in err) == 0.0:
                break
            A = self.inverse_mass(cab, idx)
            lam = cholesky_solve(A, err)
            for i, li in zip(idx, lam):
                nv, bv = cab[i][2], cab[i][4]
                k = 12 * i
                for a in range(3):
                    y[k + a] -= li * nv[a] / self.m[i]
                    y[base + a] += li * nv[a] / self.m_L
                if self.rigid:
                    # a small body-frame rotation dtheta = J_L^-1 b lam, as Euler angles
                    dth = [li * bv[a] / self.J_L[a] for a in range(3)]
                    de = euler_rates(y[base + 6], y[base + 7], *dth)
                    for a in range(3):
                        y[base + 6 + a] += de[a]
        cab = self.cables(y)
        sigma = self.separating_speeds(cab)
        A = self.inverse_mass(cab, idx)
        dv = cholesky_solve(A, [sigma[i] for i in idx])
        return self.apply_impulses(y, cab, idx, dv)

    # -- diagnostics --------------------------------------------------------------
    def energy(self, y):
        """Kinetic plus potential energy (J), potential zero at z = 0."""
        E = 0.0
        for i in range(self.n):
            k = 12 * i
            Jx, Jy, Jz = self.J[i]
            E += 0.5 * self.m[i] * (y[k + 6] ** 2 + y[k + 7] ** 2 + y[k + 8] ** 2) + self.m[i] * self.g * y[k + 2]
            E += 0.5 * (Jx * y[k + 9] ** 2 + Jy * y[k + 10] ** 2 + Jz * y[k + 11] ** 2)
        b = self.base
        E += 0.5 * self.m_L * (y[b + 3] ** 2 + y[b + 4] ** 2 + y[b + 5] ** 2) + self.m_L * self.g * y[b + 2]
        if self.rigid:
            Jx, Jy, Jz = self.J_L
            E += 0.5 * (Jx * y[b + 9] ** 2 + Jy * y[b + 10] ** 2 + Jz * y[b + 11] ** 2)
        return E

    def momentum(self, y):
        """Total linear momentum and angular momentum about the origin (world frame)."""
        p, L = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]

        def add(mass, X, V):
            for a in range(3):
                p[a] += mass * V[a]
            L[0] += mass * (X[1] * V[2] - X[2] * V[1])
            L[1] += mass * (X[2] * V[0] - X[0] * V[2])
            L[2] += mass * (X[0] * V[1] - X[1] * V[0])

        def spin(R, J, w):
            h = (J[0] * w[0], J[1] * w[1], J[2] * w[2])
            for a in range(3):
                L[a] += R[3 * a] * h[0] + R[3 * a + 1] * h[1] + R[3 * a + 2] * h[2]

        for i in range(self.n):
            k = 12 * i
            add(self.m[i], y[k:k + 3], y[k + 6:k + 9])
            spin(rotation(*y[k + 3:k + 6]), self.J[i], y[k + 9:k + 12])
        b = self.base
        add(self.m_L, y[b:b + 3], y[b + 3:b + 6])
        if self.rigid:
            spin(rotation(*y[b + 6:b + 9]), self.J_L, y[b + 9:b + 12])
        return tuple(p), tuple(L)


def _angle_error(name, value):
    if not math.isfinite(value):
        return ModelInputError(f"{name} must be finite, got {value!r}")
    return ModelInputError(f"{name} = {value!r} rad ({math.degrees(value):.2f} deg): it must stay below "
                           f"{ANGLE_LIMIT_DEG:g} deg; the Z-Y-X Euler angles are singular at 90 deg")


def _rk4(f, y, h, k1):
    y2 = [a + 0.5 * h * b for a, b in zip(y, k1)]
    k2 = f(y2)
    y3 = [a + 0.5 * h * b for a, b in zip(y, k2)]
    k3 = f(y3)
    y4 = [a + h * b for a, b in zip(y, k3)]
    k4 = f(y4)
    h6 = h / 6.0
    return [a + h6 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]


class CoopEvent:
    """One cable event: ``t``, ``kind`` ("slack", "taut", "rebound"), the
    cables it concerns, the impulse per cable (N s), the kinetic energy
    lost (J), and the states just before and after it."""

    def __init__(self, t, kind, cables, impulses, energy_lost, before, after):
        self.t, self.kind, self.cables, self.impulses = t, kind, tuple(cables), tuple(impulses)
        self.energy_lost, self.before, self.after = energy_lost, tuple(before), tuple(after)


class CoopMotion:
    """The state and the cables' modes, advanced by :meth:`advance`.

    Parameters
    ----------
    model : CoopModel
    y : sequence of float
        The initial state (:func:`layout`).
    restitution : float
        ``e`` in [0, 1] of the jerks (0: inelastic).
    taut : sequence of bool or None
        The initial modes; None: taut where the distance is ``l_i`` (to
        ``GAP_TOL``), then released one by one while a tension is negative.
    project : bool
        Project onto the taut constraints at the end of every step (see the module docstring).
    """

    def __init__(self, model, y, restitution=0.0, taut=None, project=True):
        self.model, self.e, self.do_project = model, float(restitution), project
        self.y = list(y)
        cab = model.cables(self.y)
        for i, c in enumerate(cab):
            if c[1] > model.l[i] * (1.0 + 1e-9):
                raise ModelInputError(f"cable {i + 1}: quad {i + 1} is {c[1]:.9g} m from its attachment point, "
                                      f"beyond the cable length {model.l[i]:g} m")
        if taut is None:
            taut = [abs(c[1] * c[1] - li * li) <= GAP_TOL * li * li for c, li in zip(cab, model.l)]
        self.taut = list(taut)
        self.armed = [not t for t in self.taut]  # a slack start may snap taut once its distance reaches l

    def settle(self, u, t, events):
        """Release, one by one, the taut cables whose tension is negative
        (the most negative first: releasing one changes the others')."""
        while True:
            _, T = self.model.derivative(self.y, u, self.taut)
            negative = [(Ti, i) for i, Ti in enumerate(T) if self.taut[i] and Ti < 0.0]
            if not negative:
                return T
            i = min(negative)[1]
            self.taut[i], self.armed[i] = False, False
            events.append(CoopEvent(t, "slack", (i,), (0.0,) * self.model.n, 0.0, self.y, self.y))

    def _gaps(self, y):
        cab = self.model.cables(y)
        return [(c[1] * c[1] - li * li, c[2][0] * c[3][0] + c[2][1] * c[3][1] + c[2][2] * c[3][2])
                for c, li in zip(cab, self.model.l)]

    def advance(self, u, t0, dt, substeps, events):
        """Advance by ``dt`` with ``u`` held; append the events to ``events``.

        Returns ``(smallest tension of each cable while taut, whether each was
        slack at any time in the step, the tensions at the end)``.  The taut
        cables are projected onto their constraints once, at the end of the
        step (:meth:`CoopModel.project`)."""
        model, n = self.model, self.model.n
        tol = [GAP_TOL * li * li for li in model.l]
        t_min = [math.inf] * n
        slack_seen = [not x for x in self.taut]
        h = dt / substeps
        y, rebounds, count = self.y, 0, len(events)
        k = T = None  # the derivative and tensions at y in the current modes
        for s_i in range(substeps):
            t, rem = t0 + s_i * h, h
            while rem > 0.0:
                if len(events) - count > MAX_EVENTS:
                    raise ModelInputError(f"more than {MAX_EVENTS} cable events in the step from t = {t0:.6g} s: "
                                          + "; ".join(f"{e.kind} {e.cables} {e.impulses}" for e in events[-4:]))
                taut = list(self.taut)
                if k is None:
                    k, T = model.derivative(y, u, taut)
                negative = [(Ti, i) for i, Ti in enumerate(T) if taut[i] and Ti < 0.0]
                if negative:  # a cable would push: the most negative goes slack here
                    i = min(negative)[1]
                    self.taut[i], self.armed[i], slack_seen[i] = False, False, True
                    events.append(CoopEvent(t, "slack", (i,), (0.0,) * n, 0.0, y, y))
                    k = None
                    continue
                for i in range(n):
                    if taut[i] and T[i] < t_min[i]:
                        t_min[i] = T[i]

                def f(z, taut=taut):
                    return model.derivative(z, u, taut)[0]

                y1 = _rk4(f, y, rem, k)
                k1, T1 = model.derivative(y1, u, taut)
                gaps1 = self._gaps(y1) if not all(taut) else None
                crossed = self._crossings(T1, gaps1, taut, tol)
                if not crossed:
                    y, k, T, rem = y1, k1, T1, 0.0
                    if gaps1 is not None:
                        for i, (gap, _) in enumerate(gaps1):
                            if not self.taut[i] and gap < -tol[i]:
                                self.armed[i] = True
                    continue
                # the earliest event of those that crossed within the substep
                best = None
                for kind, i in crossed:
                    def G(s, kind=kind, i=i, y=y, k=k):
                        ys = _rk4(f, y, s, k) if s > 0.0 else y
                        if kind == "slack":
                            return model.derivative(ys, u, taut)[1][i], ys
                        return self._gaps(ys)[i][0], ys

                    gap0, rate0 = self._gaps(y)[i] if kind == "taut" else (-1.0, 0.0)
                    if gap0 >= 0.0 and rate0 > 0.0:
                        s, ys = 0.0, y  # at its length and separating already at the substep's start
                    elif gap0 >= 0.0:
                        # at its length (to round-off) but not yet separating: where it begins to
                        def R(s, i=i, y=y, k=k):
                            ys = _rk4(f, y, s, k) if s > 0.0 else y
                            return self._gaps(ys)[i][1], ys

                        s, ys = locate(R, lambda v: v <= 0.0, rem, gaps1[i][1], EVENT_TIME_TOL)
                    else:
                        end = T1[i] if kind == "slack" else gaps1[i][0]
                        s, ys = locate(G, (lambda v: v >= 0.0) if kind == "slack" else (lambda v: v < 0.0),
                                       rem, end, EVENT_TIME_TOL)
                    if best is None or s < best[0]:
                        best = (s, ys, kind, i)
                s, y, kind, i = best
                t, rem, k = t + s, rem - s, None
                if kind == "slack":
                    self.taut[i], self.armed[i], slack_seen[i] = False, False, True
                    events.append(CoopEvent(t, "slack", (i,), (0.0,) * n, 0.0, y, y))
                    continue
                # snaps taut: with every slack cable at its length and separating at this instant
                gaps = self._gaps(y)
                new = [i] + [j for j in range(n) if j != i and not self.taut[j] and gaps[j][1] > 0.0 and
                             gaps[j][0] >= -tol[j] and self.armed[j]]
                sigma = model.separating_speeds(model.cables(y))
                fastest = max(sigma[j] for j in new)
                if fastest < MIN_JERK_SPEED:
                    # meeting their lengths this slowly the cables just become taut (the step's
                    # projection takes their separating speed): no chatter of ever smaller jerks
                    for j in new:
                        self.taut[j] = True
                    events.append(CoopEvent(t, "taut", new, (0.0,) * n, 0.0, y, y))
                    continue
                e = self.e if rebounds < MAX_REBOUNDS and self.e * fastest >= MIN_REBOUND_SPEED else 0.0
                E0 = model.energy(y)
                y_after, P, released, new = model.impulse(y, self.taut, new, e)
                lost = E0 - model.energy(y_after)
                for j in released:
                    self.taut[j], self.armed[j], slack_seen[j] = False, False, True
                if e > 0.0:  # the new cables bounce back into slack
                    rebounds += 1
                    for j in new:
                        self.armed[j] = False
                    events.append(CoopEvent(t, "rebound", new, P, lost, y, y_after))
                else:
                    for j in new:
                        self.taut[j] = True
                    events.append(CoopEvent(t, "taut", new, P, lost, y, y_after))
                y = y_after
        if k is None:  # the step ended at an event
            _, T = model.derivative(y, u, self.taut)
        if self.do_project and any(self.taut):
            # the tensions returned are those before it: it moves the state by the drift only
            y = model.project(y, self.taut)
        self.y = y
        return t_min, slack_seen, T

    def _crossings(self, T1, gaps1, taut, tol):
        """The events at a substep's end: ``[("slack" | "taut", cable), ...]``
        from the tensions and (if a cable is slack) the gaps there."""
        crossed = []
        for i in range(self.model.n):
            if taut[i]:
                if T1[i] < 0.0:
                    crossed.append(("slack", i))
            else:
                gap, rate = gaps1[i]
                if gap >= 0.0 and rate > 0.0 and (self.armed[i] or gap > tol[i]):
                    crossed.append(("taut", i))
        return crossed
