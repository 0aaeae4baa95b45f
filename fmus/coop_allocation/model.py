"""The payload-level controller and the allocation of its wrench to the cables (docs/coop.md).

Payload control (Lee, Sreenath and Kumar, "Geometric control of cooperating
multiple quadrotor UAVs with a suspended payload", CDC 2013, their eqs. for
the payload's desired force and moment): with the position error
``e_x = X_l - X_d``, velocity error ``e_v``, attitude error
``e_R = 1/2 vee(R_d^T R - R^T R_d)`` and body rates ``Omega``,

    F_d = m_l (a_d + g e_3 - K_x e_x - K_v e_v)          (world frame)
    M_d = J_l (-K_R e_R - K_Omega Omega) + Omega x J_l Omega   (body frame)

Allocation: in the payload's body frame, the cable forces ``mu_i`` (on the
payload, at ``r_i``) must give ``sum mu_i = R^T F_d`` and ``sum r_i x mu_i =
M_d``: ``P mu = w`` with ``P = [I ... I; [r_1]x ... [r_N]x]`` (6 x 3N; 3 x 3N
for a point mass, no moment).  The least-norm solution ``P^+ w`` (numpy's
pseudo-inverse, computed once: ``P`` is constant in the body frame) plus an
internal force in the null space of ``P``, ``(I - P^+ P) mu_0`` with
``mu_0,i = (m_l g / N) tan(alpha) h_i`` (``h_i`` the horizontal outward
direction of attachment ``i``), which spreads the cables by ``alpha`` from
vertical for a symmetric payload at rest and keeps the vehicles apart.  At
rest and symmetric: ``|mu_i| = m_l g / (N cos(alpha))`` at ``alpha`` from
vertical (the test's closed form).

Each vehicle ``i`` receives ``mu_i = R mu_i^b`` (world), where it keeps its
quad: ``X_d,i = P_i + l_i mu_i/|mu_i|`` (``P_i = X_l + R r_i``, the attachment
point where the payload *is*, so that the vehicle tracks its cable's
direction, Lee et al.'s ``q_d = -mu_i/|mu_i|`` in their sign convention), that
point's velocity, and the payload's commanded acceleration as feedforward.

Departures from Lee et al.: their vehicles run a cable-direction controller
with ``q_d``, its rate and acceleration; here a position loop on ``X_d,i``
(fmus/coop_controller), which for a taut cable is the same error times
``l_i``, without the rates of ``q_d``.  An axis about which the attachment
points give little moment (the bar's own long axis: its attachment points lie
on it, 9.7 mm above its centre) takes zero gains (``K_R``, ``K_Omega`` per
axis), so that the allocation does not command large forces for it.

The commanded trajectory is either the internal shaped move (from the
payload's start position to ``x_ref, y_ref, z_ref`` from ``t_move``, through
the critically damped third-order filter of :mod:`fmus.trajectories`) or the
inputs ``x_d .. psi_d`` (``reference_mode = 1``), the outputs of a trajectory
component.
"""
import math

import numpy as np

from ..checks import ModelInputError
from ..trajectories import shaped_step

INTERNAL, INPUTS = 0, 1

#: The smallest upward force commanded of the cables, in payload weights (see Allocation.wrench).
MIN_LIFT = 0.1

PAYLOAD_INPUTS = ("x_l", "y_l", "z_l", "vx_l", "vy_l", "vz_l", "roll_l", "pitch_l", "yaw_l",
                  "omega_x_l", "omega_y_l", "omega_z_l")
REFERENCE_INPUTS = ("x_d", "y_d", "z_d", "vx_d", "vy_d", "vz_d", "ax_d", "ay_d", "az_d", "psi_d")


def rotation(phi, theta, psi):
    """``R_z(psi) R_y(theta) R_x(phi)`` as three rows."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf))


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class Allocation:
    """The payload controller and allocation for fixed parameters.

    Parameters
    ----------
    m_l : float
        Payload mass (kg).
    J_l : (float, float, float) or None
        Payload inertia (kg m^2); None: a point mass (no moment, no attitude).
    r : sequence of (float, float, float)
        Attachment points in the payload's body frame (m).
    l : sequence of float
        Cable lengths (m).
    g : float
        Gravitational acceleration (m/s^2).
    alpha : float
        Spread of the cables from vertical at rest (rad), ``0 <= alpha < pi/2``.
    gains : dict
        ``K_x``, ``K_v`` (horizontal), ``K_z``, ``K_vz`` (vertical), and
        ``K_R``, ``K_Omega`` as 3-tuples (per body axis, per unit inertia).
    """

    def __init__(self, m_l, J_l, r, l, g, alpha, gains):
        self.n = n = len(l)
        self.m_l, self.g, self.l = float(m_l), float(g), [float(x) for x in l]
        self.rigid = J_l is not None
        self.J_l = np.array(J_l, float) if self.rigid else None
        self.r = np.array(r, float).reshape(n, 3) if r is not None else np.zeros((n, 3))
        if not 0.0 <= alpha < 0.5 * math.pi:
            raise ModelInputError(f"alpha must be in [0, pi/2), got {alpha!r}")
        self.gains = gains
        rows = 6 if self.rigid else 3
        P = np.zeros((rows, 3 * n))
        for i in range(n):
            P[0:3, 3 * i:3 * i + 3] = np.eye(3)
            if self.rigid:
                P[3:6, 3 * i:3 * i + 3] = skew(self.r[i])
        self.P = P
        self.P_pinv = np.linalg.pinv(P)
        mu0 = np.zeros(3 * n)
        for i in range(n):
            h = np.array([self.r[i, 0], self.r[i, 1], 0.0])
            if np.linalg.norm(h) < 1e-9:  # at the centre: evenly around it
                a = 2.0 * math.pi * i / n
                h = np.array([math.cos(a), math.sin(a), 0.0])
            mu0[3 * i:3 * i + 3] = self.m_l * self.g / n * math.tan(alpha) * h / np.linalg.norm(h)
        self.mu0 = mu0 - self.P_pinv @ (P @ mu0)  # its part in the null space of P
        # the per-step arithmetic in floats (see wrench)
        self._pinv = tuple(tuple(float(x) for x in row) for row in self.P_pinv)
        self._mu0 = tuple(float(x) for x in self.mu0)
        self._r = tuple(tuple(float(x) for x in ri) for ri in self.r)
        self.J_l_tuple = tuple(float(x) for x in self.J_l) if self.rigid else None

    def wrench(self, X, V, R, W, Xd, Vd, Ad, psi_d):
        """``(F_d world, M_d body)``; vectors as 3-tuples, ``R`` as rows.

        Plain floats rather than numpy: on 3-vectors numpy's per-call cost
        (``np.cross`` alone some 20 us) is most of the component's step."""
        gn, m, g = self.gains, self.m_l, self.g
        K = (gn["K_x"], gn["K_x"], gn["K_z"])
        Kv = (gn["K_v"], gn["K_v"], gn["K_vz"])
        F = [m * (Ad[a] + (g if a == 2 else 0.0) - K[a] * (X[a] - Xd[a]) - Kv[a] * (V[a] - Vd[a])) for a in range(3)]
        # cables only pull: below a tenth of the payload's weight upwards the
        # cables would turn towards the horizontal or below it (a braking
        # harder than gravity, which only slack cables and gravity can give)
        F = (F[0], F[1], max(F[2], MIN_LIFT * m * g))
        if not self.rigid:
            return F, (0.0, 0.0, 0.0)
        # level at the commanded yaw: R_d = R_z(psi_d); e_R = 1/2 vee(R_d^T R - R^T R_d)
        c, s_ = math.cos(psi_d), math.sin(psi_d)
        Rd = ((c, -s_, 0.0), (s_, c, 0.0), (0.0, 0.0, 1.0))
        E = [[sum(Rd[k][i] * R[k][j] for k in range(3)) for j in range(3)] for i in range(3)]  # R_d^T R
        e_R = (0.5 * (E[2][1] - E[1][2]), 0.5 * (E[0][2] - E[2][0]), 0.5 * (E[1][0] - E[0][1]))
        J = self.J_l_tuple
        JW = (J[0] * W[0], J[1] * W[1], J[2] * W[2])
        gyro = _cross(W, JW)
        KR, KW = gn["K_R"], gn["K_Omega"]
        M = tuple(J[a] * (-KR[a] * e_R[a] - KW[a] * W[a]) + gyro[a] for a in range(3))
        return F, M

    def cable_forces(self, R, F, M):
        """``mu`` (per cable, world frame 3-tuples) for the wrench ``F`` (world) and ``M`` (body)."""
        Fb = tuple(R[0][a] * F[0] + R[1][a] * F[1] + R[2][a] * F[2] for a in range(3))  # R^T F
        w = Fb + tuple(M) if self.rigid else Fb
        mu_b = [sum(p * x for p, x in zip(row, w)) + m0 for row, m0 in zip(self._pinv, self._mu0)]
        out = []
        for i in range(self.n):
            bx, by, bz = mu_b[3 * i:3 * i + 3]
            out.append(tuple(R[a][0] * bx + R[a][1] * by + R[a][2] * bz for a in range(3)))
        return out

    def commands(self, X, V, R, W, Xd, Vd, Ad, psi_d):
        """Per vehicle ``(X_d, V_d, mu)`` and the feedforward acceleration ``a_d`` (3-tuples; ``R`` as rows)."""
        F, M = self.wrench(X, V, R, W, Xd, Vd, Ad, psi_d)
        mu = self.cable_forces(R, F, M)
        w_world = tuple(R[a][0] * W[0] + R[a][1] * W[1] + R[a][2] * W[2] for a in range(3))
        out = []
        for i in range(self.n):
            ri = self._r[i]
            s = tuple(R[a][0] * ri[0] + R[a][1] * ri[1] + R[a][2] * ri[2] for a in range(3))
            norm = math.sqrt(sum(c * c for c in mu[i]))
            if not norm > 0.0:
                raise ModelInputError(f"the allocation asks cable {i + 1} for no force: the payload would not "
                                      "be carried")
            ws = _cross(w_world, s)
            out.append((tuple(X[a] + s[a] + self.l[i] * mu[i][a] / norm for a in range(3)),
                        tuple(V[a] + ws[a] for a in range(3)), mu[i]))
        return out, tuple(Ad)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


class ShapedMove:
    """The payload's internal reference: at ``start`` until ``t_move``, then
    to ``target`` through ``w^3/(s + w)^3`` (:func:`fmus.trajectories.shaped_step`)."""

    def __init__(self, start, target, t_move, omega_ref):
        self.start, self.delta = np.array(start, float), np.array(target, float) - np.array(start, float)
        self.t_move, self.w = t_move, omega_ref

    def __call__(self, t):
        s, sd, sdd = shaped_step(t - self.t_move, self.w)
        return (tuple((self.start + s * self.delta).tolist()), tuple((sd * self.delta).tolist()),
                tuple((sdd * self.delta).tolist()))
