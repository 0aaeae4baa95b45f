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

PAYLOAD_INPUTS = ("x_l", "y_l", "z_l", "vx_l", "vy_l", "vz_l", "roll_l", "pitch_l", "yaw_l",
                  "omega_x_l", "omega_y_l", "omega_z_l")
REFERENCE_INPUTS = ("x_d", "y_d", "z_d", "vx_d", "vy_d", "vz_d", "ax_d", "ay_d", "az_d", "psi_d")


def rotation(phi, theta, psi):
    """``R_z(psi) R_y(theta) R_x(phi)`` (numpy 3x3)."""
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return np.array([[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                     [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                     [-st, ct * sf, ct * cf]])


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def vee(M):
    return np.array([M[2, 1], M[0, 2], M[1, 0]])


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

    def wrench(self, X, V, R, W, Xd, Vd, Ad, psi_d):
        """``(F_d world, M_d body)``."""
        gn = self.gains
        e_x, e_v = X - Xd, V - Vd
        K = np.array([gn["K_x"], gn["K_x"], gn["K_z"]])
        Kv = np.array([gn["K_v"], gn["K_v"], gn["K_vz"]])
        F = self.m_l * (Ad + np.array([0.0, 0.0, self.g]) - K * e_x - Kv * e_v)
        if not self.rigid:
            return F, np.zeros(3)
        Rd = rotation(0.0, 0.0, psi_d)  # level, at the commanded yaw
        e_R = 0.5 * vee(Rd.T @ R - R.T @ Rd)
        J = self.J_l
        M = J * (-np.array(gn["K_R"]) * e_R - np.array(gn["K_Omega"]) * W) + np.cross(W, J * W)
        return F, M

    def cable_forces(self, R, F, M):
        """``mu`` (n x 3, world frame) for the wrench ``F`` (world) and ``M`` (body)."""
        w = np.concatenate([R.T @ F, M]) if self.rigid else R.T @ F
        mu_b = self.P_pinv @ w + self.mu0
        return (R @ mu_b.reshape(self.n, 3).T).T

    def commands(self, X, V, R, W, Xd, Vd, Ad, psi_d):
        """Per vehicle ``(X_d, V_d, mu)`` and the feedforward acceleration ``a_d``."""
        F, M = self.wrench(X, V, R, W, Xd, Vd, Ad, psi_d)
        mu = self.cable_forces(R, F, M)
        w_world = R @ W
        out = []
        for i in range(self.n):
            s = R @ self.r[i]
            norm = np.linalg.norm(mu[i])
            if not norm > 0.0:
                raise ModelInputError(f"the allocation asks cable {i + 1} for no force: the payload would not "
                                      "be carried")
            out.append((X + s + self.l[i] * mu[i] / norm, V + np.cross(w_world, s), mu[i]))
        return out, Ad


class ShapedMove:
    """The payload's internal reference: at ``start`` until ``t_move``, then
    to ``target`` through ``w^3/(s + w)^3`` (:func:`fmus.trajectories.shaped_step`)."""

    def __init__(self, start, target, t_move, omega_ref):
        self.start, self.delta = np.array(start, float), np.array(target, float) - np.array(start, float)
        self.t_move, self.w = t_move, omega_ref

    def __call__(self, t):
        s, sd, sdd = shaped_step(t - self.t_move, self.w)
        return self.start + s * self.delta, sd * self.delta, sdd * self.delta
