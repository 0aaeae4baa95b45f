"""An independent formulation of the cooperative plant, for its tests.

Where :mod:`fmus.coop_plant.model` works in body frames with Euler angles and
eliminates the tensions by a Schur complement on the cables (its matrix
``A``), this reference writes the same mechanics the textbook way, with numpy
and scipy: every body's attitude a rotation matrix (scipy's ``Rotation``, not
the model's Euler formulas), angular velocities and Euler's equations in the
world frame, and the full constrained system as one KKT solve

    [ M   G^T ] [ a      ]   [ F      ]
    [ G   0   ] [ lambda ] = [ -gamma ]

for the constraints ``phi_i = 1/2 (|X_i - X_L - R_L r_i|^2 - l_i^2)``, with
``G = d phi_dot / d nu`` and ``gamma`` the rest of ``phi_ddot`` (``nu``: the
velocities ``V_i, omega_i, V_L, omega_L``).  The cable force on quad ``i`` is
``-lambda_i d_i``, so the tension is ``lambda_i |d_i|``.  A trajectory is
integrated by ``solve_ivp`` (DOP853) at ``rtol = atol = 1e-12``, events by
its event location.
"""
import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class Reference:
    """The plant's mechanics; ``J_L=None`` for a point-mass payload."""

    def __init__(self, m, J, l, m_L, J_L=None, r=None, g=9.81):
        self.n = len(m)
        self.m, self.J, self.l = np.array(m, float), [np.diag(j) for j in J], np.array(l, float)
        self.m_L, self.g = float(m_L), float(g)
        self.rigid = J_L is not None
        self.J_L = np.diag(J_L) if self.rigid else None
        self.r = np.zeros((self.n, 3)) if r is None else np.array(r, float)

    # state: per quad X(3) R(9) V(3) omega_world(3); payload X_L V_L [R_L(9) omega_L_world(3)]
    def from_model(self, y):
        """The reference state of a model state (Euler angles and body rates)."""
        y = np.asarray(y, float)
        out = []
        for i in range(self.n):
            k = 12 * i
            R = Rotation.from_euler("ZYX", [y[k + 5], y[k + 4], y[k + 3]]).as_matrix()
            out += [y[k:k + 3], R.ravel(), y[k + 6:k + 9], R @ y[k + 9:k + 12]]
        b = 12 * self.n
        out += [y[b:b + 3], y[b + 3:b + 6]]
        if self.rigid:
            R = Rotation.from_euler("ZYX", [y[b + 8], y[b + 7], y[b + 6]]).as_matrix()
            out += [R.ravel(), R @ y[b + 9:b + 12]]
        return np.concatenate(out)

    def unpack(self, z):
        quads = []
        for i in range(self.n):
            k = 18 * i
            quads.append((z[k:k + 3], z[k + 3:k + 12].reshape(3, 3), z[k + 12:k + 15], z[k + 15:k + 18]))
        b = 18 * self.n
        XL, VL = z[b:b + 3], z[b + 3:b + 6]
        if self.rigid:
            return quads, XL, VL, z[b + 6:b + 15].reshape(3, 3), z[b + 15:b + 18]
        return quads, XL, VL, np.eye(3), np.zeros(3)

    def system(self, z, u, taut):
        """``(M, F, G, gamma)`` at ``z``: mass matrix, forces, constraint
        Jacobian of the taut cables and the rest of their ``phi_ddot``."""
        quads, XL, VL, RL, wL = self.unpack(z)
        n, g = self.n, self.g
        dof = 6 * n + (6 if self.rigid else 3)
        M = np.zeros((dof, dof))
        F = np.zeros(dof)
        for i, (X, R, V, w) in enumerate(quads):
            Iw = R @ self.J[i] @ R.T
            M[6 * i:6 * i + 3, 6 * i:6 * i + 3] = self.m[i] * np.eye(3)
            M[6 * i + 3:6 * i + 6, 6 * i + 3:6 * i + 6] = Iw
            F[6 * i:6 * i + 3] = u[i][0] * R[:, 2] - self.m[i] * g * np.array([0, 0, 1.0])
            F[6 * i + 3:6 * i + 6] = R @ np.asarray(u[i][1:4], float) - np.cross(w, Iw @ w)
        b = 6 * n
        M[b:b + 3, b:b + 3] = self.m_L * np.eye(3)
        F[b:b + 3] = -self.m_L * g * np.array([0, 0, 1.0])
        if self.rigid:
            IL = RL @ self.J_L @ RL.T
            M[b + 3:b + 6, b + 3:b + 6] = IL
            F[b + 3:b + 6] = -np.cross(wL, IL @ wL)
        idx = [i for i in range(n) if taut[i]]
        G = np.zeros((len(idx), dof))
        gamma = np.zeros(len(idx))
        for row, i in enumerate(idx):
            X, R, V, w = quads[i]
            s = RL @ self.r[i]
            d = X - XL - s
            dd = V - VL - np.cross(wL, s)
            G[row, 6 * i:6 * i + 3] = d
            G[row, b:b + 3] = -d
            if self.rigid:
                G[row, b + 3:b + 6] = np.cross(d, s)  # d . (s x omega) = omega . (d x s)
            gamma[row] = dd @ dd + d @ np.cross(np.cross(wL, s), wL)
        return M, F, G, gamma

    @staticmethod
    def kkt(M, G, top, bottom):
        dof, c = len(M), len(G)
        K = np.zeros((dof + c, dof + c))
        K[:dof, :dof], K[:dof, dof:], K[dof:, :dof] = M, G.T, G
        sol = np.linalg.solve(K, np.concatenate([top, bottom]))
        return sol[:dof], sol[dof:]

    def velocities(self, z):
        quads, XL, VL, RL, wL = self.unpack(z)
        parts = [np.concatenate([q[2], q[3]]) for q in quads] + [VL] + ([wL] if self.rigid else [])
        return np.concatenate(parts)

    def impulse(self, z, taut):
        """The state after the inelastic jerk that leaves every cable in
        ``taut`` with a zero separating speed: ``M dv + G^T P = 0``, ``G (v + dv) = 0``."""
        M, _, G, _ = self.system(z, [(0.0,) * 4] * self.n, taut)
        dv, _ = self.kkt(M, G, np.zeros(len(M)), -G @ self.velocities(z))
        z = np.array(z, float)
        for i in range(self.n):
            z[18 * i + 12:18 * i + 18] += dv[6 * i:6 * i + 6]
        b, k = 6 * self.n, 18 * self.n
        z[k + 3:k + 6] += dv[b:b + 3]
        if self.rigid:
            z[k + 15:k + 18] += dv[b + 3:b + 6]
        return z

    def solve(self, z, u, taut):
        """``(accelerations per quad [(a, alpha_world)], a_L, alpha_L_world, tensions)``."""
        quads, XL, VL, RL, wL = self.unpack(z)
        n = self.n
        M, F, G, gamma = self.system(z, u, taut)
        acc, lam = self.kkt(M, G, F, -gamma)
        idx = [i for i in range(n) if taut[i]]
        tensions = np.zeros(n)
        for row, i in enumerate(idx):
            tensions[i] = lam[row] * np.linalg.norm(quads[i][0] - XL - RL @ self.r[i])
        b = 6 * n
        per_quad = [(acc[6 * i:6 * i + 3], acc[6 * i + 3:6 * i + 6]) for i in range(n)]
        alpha_L = acc[b + 3:b + 6] if self.rigid else np.zeros(3)
        return per_quad, acc[b:b + 3], alpha_L, tensions

    def rhs(self, z, u, taut):
        quads, XL, VL, RL, wL = self.unpack(z)
        per_quad, aL, alL, _ = self.solve(z, u, taut)
        out = []
        for (X, R, V, w), (a, al) in zip(quads, per_quad):
            out += [V, (skew(w) @ R).ravel(), a, al]
        out += [VL, aL]
        if self.rigid:
            out += [(skew(wL) @ RL).ravel(), alL]
        return np.concatenate(out)

    def positions(self, z):
        """Quad positions (n, 3) and payload position."""
        quads, XL, _, _, _ = self.unpack(z)
        return np.array([q[0] for q in quads]), XL

    def gap(self, z, i):
        quads, XL, _, RL, _ = self.unpack(z)
        d = quads[i][0] - XL - RL @ self.r[i]
        return d @ d - self.l[i] ** 2

    def integrate(self, z0, u, taut, t_end, events=None):
        return solve_ivp(lambda t, z: self.rhs(z, u, taut), (0.0, t_end), z0, method="DOP853", rtol=1e-12,
                         atol=1e-12, events=events, dense_output=False)
