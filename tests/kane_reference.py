"""The independent reference of the spatial plant's dynamics: Kane's method in
``sympy.physics.mechanics`` (shared by the plant and drag tests)."""
import numpy as np
import sympy as sp
import sympy.physics.mechanics as me

PARAM_NAMES = ("m_Q", "m_l", "l", "g", "I_xx", "I_yy", "I_zz", "I_l")


class KaneModel:
    """The spatial model built with ``sympy.physics.mechanics``: the quad is a
    rigid body in a frame oriented 'Body' ZYX (psi, theta, phi) by sympy, the
    payload a rigid body with isotropic central inertia ``I_l`` in the cable
    frame ``R_y(phi_l) R_x(theta_l)`` at ``-l`` along its z axis; thrust
    ``u1`` along the body z axis at the quad, torques on the body frame,
    gravity on both.  Generalized speeds are the coordinate rates, so Kane's
    equations are row by row the Euler-Lagrange equations.  With ``drag``,
    also ``-k_i |v_i - w| (v_i - w)`` at the two points, and the inputs
    ``(u1, tau_x, tau_y, tau_z)`` gain ``(k_Q, k_l, w_x, w_y, w_z)``."""

    def __init__(self, drag=False):
        q = me.dynamicsymbols("x y z th_l ph_l phi th psi")
        u = me.dynamicsymbols("u0:8")
        x, y, z, th_l, ph_l, phi, th, psi = q
        self.params = sp.symbols(PARAM_NAMES, positive=True)
        m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l = self.params
        self.inputs = sp.symbols("u1 tau_x tau_y tau_z", real=True)
        u1, tx, ty, tz = self.inputs
        N = me.ReferenceFrame("N")
        B = N.orientnew("B", "Body", (psi, th, phi), "ZYX")
        A = N.orientnew("A", "Axis", (ph_l, N.y))
        Cf = A.orientnew("C", "Axis", (th_l, A.x))
        kd = {qi.diff(): ui for qi, ui in zip(q, u)}
        B.set_ang_vel(N, B.ang_vel_in(N).subs(kd))
        Cf.set_ang_vel(N, Cf.ang_vel_in(N).subs(kd))
        O = me.Point("O")
        O.set_vel(N, 0)
        PQ = O.locatenew("PQ", x * N.x + y * N.y + z * N.z)
        PQ.set_vel(N, u[0] * N.x + u[1] * N.y + u[2] * N.z)
        PL = PQ.locatenew("PL", -l * Cf.z)
        PL.v2pt_theory(PQ, N, Cf)
        quad = me.RigidBody("quad", PQ, B, m_Q, (me.inertia(B, I_xx, I_yy, I_zz), PQ))
        payload = me.RigidBody("payload", PL, Cf, m_l, (me.inertia(Cf, I_l, I_l, I_l), PL))
        loads = [(PQ, -m_Q * g * N.z + u1 * B.z), (PL, -m_l * g * N.z), (B, tx * B.x + ty * B.y + tz * B.z)]
        if drag:
            air = sp.symbols("k_Q k_l w_x w_y w_z", real=True)
            self.inputs += air
            wind = air[2] * N.x + air[3] * N.y + air[4] * N.z
            for point, k in ((PQ, air[0]), (PL, air[1])):
                rel = point.vel(N) - wind
                loads.append((point, -k * sp.sqrt(rel.dot(rel)) * rel))
        kane = me.KanesMethod(N, q_ind=q, u_ind=u, kd_eqs=[qi.diff() - ui for qi, ui in zip(q, u)])
        kane.kanes_equations([quad, payload], loads)

        # Plain symbols for lambdify.
        qs = sp.symbols("q0:8", real=True)
        us = sp.symbols("v0:8", real=True)
        udots = sp.symbols("a0:8", real=True)
        subs = {ud: s for ud, s in zip([ui.diff() for ui in u], udots)}
        subs.update({qd: s for qd, s in zip([qi.diff() for qi in q], us)})
        subs.update(dict(zip(u, us)))
        subs.update(dict(zip(q, qs)))

        def plain(e):
            return sp.sympify(e).subs(subs)

        args = (*qs, *us, *self.inputs, *self.params)
        self._mass = sp.lambdify(args, plain(kane.mass_matrix), "numpy")
        self._forcing = sp.lambdify(args, plain(kane.forcing), "numpy")
        w = B.ang_vel_in(N)
        self._rates = sp.lambdify((*qs, *us), plain(sp.Matrix([w.dot(B.x), w.dot(B.y), w.dot(B.z)])), "numpy")
        pos = PL.pos_from(O)
        self._payload = sp.lambdify((*qs, *self.params), plain(sp.Matrix([pos.dot(e) for e in (N.x, N.y, N.z)])),
                                    "numpy")
        energy = quad.kinetic_energy(N) + payload.kinetic_energy(N) + m_Q * g * z + m_l * g * pos.dot(N.z)
        self._energy = sp.lambdify((*qs, *us, *self.params), plain(energy), "numpy")
        # Axial cable force from the payload's acceleration (Kane's own kinematics).
        acc = PL.acc(N).subs(kd)
        tension = m_l * (acc + g * N.z).dot(Cf.z)
        self._tension = sp.lambdify((*qs, *us, *udots, *self.params), plain(tension), "numpy")

    @staticmethod
    def _p(p):
        return [p[n] for n in PARAM_NAMES]

    def mass_and_forcing(self, state, u, p):
        args = (*state, *u, *self._p(p))
        return np.array(self._mass(*args), float), np.array(self._forcing(*args), float).ravel()

    def accelerations(self, state, u, p):
        mass, forcing = self.mass_and_forcing(state, u, p)
        return np.linalg.solve(mass, forcing)

    def body_rates(self, state):
        return np.array(self._rates(*state), float).ravel()

    def payload_position(self, state, p):
        return np.array(self._payload(*state[:8], *self._p(p)), float).ravel()

    def energy(self, state, p):
        return float(self._energy(*state, *self._p(p)))

    def tension(self, state, u, p):
        qdd = self.accelerations(state, u, p)
        return float(self._tension(*state, *qdd, *self._p(p)))


