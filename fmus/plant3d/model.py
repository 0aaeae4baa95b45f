"""Spatial (8-DOF) quadcopter with a cable-suspended payload: the paper's eq. 7.

Generalized coordinates ``q = (x_Q, y_Q, z_Q, theta_l, phi_l, phi, theta, psi)``
as in the paper; z points up, gravity along -z.  The state is ``q`` followed by
its rates, 16 values (:data:`STATE_NAMES`); the inputs are
``(u1, tau_x, tau_y, tau_z)``: total thrust along the body z axis and the
body-frame torques.

Conventions (derived and documented in :mod:`fmus.plant3d.derive`, whose
output :mod:`fmus.plant3d.equations` this module evaluates):

* payload at ``X_l = X_Q + R_y(phi_l) R_x(theta_l) [0, 0, -l]``:
  ``x_l = x_Q - l cos(theta_l) sin(phi_l)``, ``y_l = y_Q + l sin(theta_l)``,
  ``z_l = z_Q - l cos(theta_l) cos(phi_l)`` (seed eqs. 1-2);
* attitude: Z-Y-X Euler angles, ``R = R_z(psi) R_y(theta) R_x(phi)``; thrust
  ``R [0, 0, u1]``; body rates ``w = J_2 (phi_dot, theta_dot, psi_dot)`` with
  ``J_2 = [[1, 0, -sin(theta)], [0, cos(phi), sin(phi) cos(theta)],
  [0, -sin(phi), cos(phi) cos(theta)]]`` (the paper's eq. 5; its eq. 6 has the
  sign of ``sin(theta)`` wrong); torques enter as ``J_2^T tau``;
* ``T = 1/2 m_Q |v_Q|^2 + 1/2 w^T diag(I_xx, I_yy, I_zz) w + 1/2 m_l |v_l|^2
  + 1/2 I_l (theta_l_dot^2 + phi_l_dot^2)``, ``V = m_Q g z_Q + m_l g z_l``.

Mapping to the planar plant (:class:`fmus.plant.model.PlanarPlant`)
--------------------------------------------------------------------
The plane ``y = theta_l = phi = psi = 0`` (and their rates) is invariant when
``tau_x = tau_z = 0``, and there the equations are exactly the planar ones,
with the same names, signs and parameters (``I_yy``, ``I_l``), no sign mapping:

    planar (x_Q, z_Q, phi_l, theta, vx_Q, vz_Q, phi_l_dot, omega_y)
    spatial (x_Q, 0, z_Q, 0, phi_l, 0, theta, 0, vx_Q, 0, vz_Q, 0, phi_l_dot, 0, omega_y, 0)

since with ``theta_l = 0`` the payload sits at ``x_Q - l sin(phi_l)``,
``z_Q - l cos(phi_l)``, with ``phi = psi = 0`` the thrust is
``u1 (sin theta, 0, cos theta)`` and ``omega_y = theta_dot``, and the pitch
equation is ``I_yy theta_ddot = tau_y``.  :func:`from_planar` and
:func:`to_planar` convert states.  ``I_xx`` and ``I_zz`` do not enter the
restricted motion.

Singularities
-------------
``det J_2 = cos(theta)``: the Euler-angle equations are singular at
``|theta| = 90 deg``; for a point-mass payload (``I_l = 0``) the swing
coordinates are singular at ``|theta_l| = 90 deg`` (the cable along +-y, where
``phi_l`` does not move the payload).  Both angles are therefore limited to
``|angle| < ANGLE_LIMIT_DEG`` (85 deg): beyond it the model raises
:class:`ModelInputError` instead of integrating into ill-conditioned
equations and NaNs.  The limit is on the angle itself, not on its cosine: the
Z-Y-X pitch lives in (-90, 90) deg, and a continuous motion cannot reach, say,
170 deg without passing the singularity.  The planar model has no such limit
on its pitch (nor on ``phi_l``; here ``phi_l`` is unlimited too).

``step`` returns ``(new_state, minimum cable tension at the substep
boundaries)``, as the planar plant's does.

The taut/slack cable
--------------------
As in the planar plant (:mod:`fmus.cable`): slack, the state is
:data:`SLACK_NAMES`, the quad's position and attitude and the payload's own
position, then their rates.  The quad's attitude equations do not couple with
translation and swing (the mass matrix is block diagonal, ``equations.BLOCKS``),
so they are the same in both modes; the slack quad is the generated model with
a massless payload (``m_l = 0``, and a unit ``I_l`` that leaves the then
meaningless swing coordinates at rest), which is exactly a free rigid body
under thrust, torques and gravity.  The swing angles of a slack cable are
geometric: ``theta_l = asin((y_l - y_Q)/d)``, ``phi_l = atan2(x_Q - x_l, z_Q - z_l)``.
"""
import math

from ..cable import (CABLE_PARAMETERS, I_L_PARAMETER, INERTIA_RANGE, MASS_PARAMETERS, TAUT, CablePlantModel,
                     integrate, unwrap)
from ..checks import ModelInputError, Parameter, defaults, require_finite
from . import equations

Q_NAMES = equations.Q_NAMES
QD_NAMES = tuple(n + "_dot" for n in Q_NAMES)
STATE_NAMES = Q_NAMES + QD_NAMES
INPUT_NAMES = equations.INPUT_NAMES
PARAM_NAMES = equations.PARAM_NAMES

SLACK_NAMES = ("x_Q", "y_Q", "z_Q", "phi", "theta", "psi", "x_l", "y_l", "z_l",
               "x_Q_dot", "y_Q_dot", "z_Q_dot", "phi_dot", "theta_dot", "psi_dot", "vx_l", "vy_l", "vz_l")

#: The plant's parameters, declared once for the model and its FMU, in the
#: order of the generated equations: the paper's masses, length and gravity;
#: the paper gives no inertia: I_yy as in the planar plant, I_xx and I_zz our
#: choice (a quadcopter is roughly symmetric in roll and pitch; these defaults
#: are not, so that the tests see every inertia term), point-mass payload.
PARAMETERS = MASS_PARAMETERS + (
    Parameter("I_xx", 0.01, "kg.m2", "quad roll inertia", "> 0", range=INERTIA_RANGE),
    Parameter("I_yy", 0.02, "kg.m2", "quad pitch inertia", "> 0", range=INERTIA_RANGE),
    Parameter("I_zz", 0.03, "kg.m2", "quad yaw inertia", "> 0", range=INERTIA_RANGE),
    I_L_PARAMETER,
)
DEFAULTS = defaults(PARAMETERS)

#: Classical RK4 substeps per communication step, as in the planar plant.
SUBSTEPS = 3

#: Largest |theta| and |theta_l| the model accepts (deg), see the module docstring.
ANGLE_LIMIT_DEG = 85.0
_LIMIT = math.radians(ANGLE_LIMIT_DEG)

_I_THETA_L, _I_THETA = Q_NAMES.index("theta_l"), Q_NAMES.index("theta")


def _angle_error(name, value, what):
    if not math.isfinite(value):
        return ModelInputError(f"{name} must be finite, got {value!r}")
    return ModelInputError(
        f"{name} = {value!r} rad ({math.degrees(value):.2f} deg): |{name}| must stay below "
        f"{ANGLE_LIMIT_DEG:g} deg; {what}")


def check_angles(q):
    """Raise :class:`ModelInputError` if pitch or lateral swing is at or
    beyond :data:`ANGLE_LIMIT_DEG` (or not finite)."""
    th = q[_I_THETA]
    if not -_LIMIT < th < _LIMIT:
        raise _angle_error("theta", th, "the Z-Y-X Euler angles are singular at |theta| = 90 deg (gimbal lock)")
    th_l = q[_I_THETA_L]
    if not -_LIMIT < th_l < _LIMIT:
        raise _angle_error("theta_l", th_l, "the swing angles are singular at |theta_l| = 90 deg "
                                            "(cable along the y axis)")


def check_state(state):
    if len(state) != len(STATE_NAMES):
        raise ModelInputError(f"the state has {len(STATE_NAMES)} values, got {len(state)}")
    for name, value in zip(STATE_NAMES, state):
        require_finite(name, value)
    check_angles(state)


def from_planar(state):
    """The spatial state of a planar state ``(x_Q, z_Q, phi_l, theta, vx_Q, vz_Q, phi_l_dot, omega_y)``."""
    x, z, phi_l, th, vx, vz, pd, om = state
    return (x, 0.0, z, 0.0, phi_l, 0.0, th, 0.0, vx, 0.0, vz, 0.0, pd, 0.0, om, 0.0)


def to_planar(state):
    """The planar components of a spatial state (whatever its out-of-plane part)."""
    return (state[0], state[2], state[4], state[6], state[8], state[10], state[12], state[14])


class SpatialSystem:
    """The spatial dynamics with the inputs and external forces held over a
    step, as :class:`fmus.plant.model.PlanarSystem`; ``forces(X_Q, V_Q, X_l,
    V_l) -> ((F_Qx, F_Qy, F_Qz), (F_lx, F_ly, F_lz))``."""

    #: no state of the spatial plant has a derivative constant over a step
    constant_rates = ()
    #: no fused taut step: the steps are RK4 over taut_f (fmus/cable.py)
    taut_step = None

    def __init__(self, plant, inputs, forces=None, phi_ref=0.0):
        self.plant, self.u, self.forces, self.phi_ref = plant, tuple(inputs), forces, phi_ref
        self.m_Q, self.m_l, self.l = plant.m_Q, plant.m_l, plant.l
        if forces is not None:
            self.taut_f, self.tension = self._taut_forced, self._tension_forced

    def taut_f(self, y):
        return tuple(y[8:]) + tuple(self.plant._qdd(y[:8], y[8:], self.u))

    def tension(self, y, dy):
        return equations.cable_tension(y[:8], y[8:], dy[8:], self.plant.p)

    def payload(self, y):
        """Payload position and velocity of a taut state, and the swing
        Jacobian's columns ``dX_l/dtheta_l``, ``dX_l/dphi_l``."""
        x, yq, z, theta_l, phi_l = y[0:5]
        l = self.l
        st, ct = math.sin(theta_l), math.cos(theta_l)
        sp, cp = math.sin(phi_l), math.cos(phi_l)
        d_theta = (l * st * sp, l * ct, l * st * cp)
        d_phi = (-l * ct * cp, 0.0, l * ct * sp)
        X_l = (x - l * ct * sp, yq + l * st, z - l * ct * cp)
        V_l = tuple(y[8 + i] + d_theta[i] * y[11] + d_phi[i] * y[12] for i in range(3))
        return X_l, V_l, d_theta, d_phi

    def _taut_forced(self, y):
        q, v = y[:8], y[8:]
        X_l, V_l, d_theta, d_phi = self.payload(y)
        F_Q, F_l = self.forces(tuple(q[:3]), tuple(v[:3]), X_l, V_l)
        check_angles(q)
        M, rhs = equations.dynamics(q, v, self.u, self.plant.p)
        rhs = list(rhs)
        for i in range(3):  # Q = J^T F; the quad's Jacobian is the identity on x_Q, y_Q, z_Q
            rhs[i] += F_Q[i] + F_l[i]
        rhs[3] += d_theta[0] * F_l[0] + d_theta[1] * F_l[1] + d_theta[2] * F_l[2]
        rhs[4] += d_phi[0] * F_l[0] + d_phi[2] * F_l[2]
        return tuple(v) + tuple(equations.solve(M, rhs))

    def _tension_forced(self, y, dy):
        X_l, V_l, _, _ = self.payload(y)
        _, F_l = self.forces(tuple(y[:3]), tuple(y[8:11]), X_l, V_l)
        n = [(a - b) / self.l for a, b in zip(y[:3], X_l)]
        return equations.cable_tension(y[:8], y[8:], dy[8:], self.plant.p) - sum(a * b for a, b in zip(n, F_l))

    def slack_f(self, z):
        x, yq, zq, ph, th, ps = z[0:6]
        vx, vy, vz, ph_d, th_d, ps_d = z[9:15]
        plant = self.plant
        qdd = plant._qdd((x, yq, zq, 0.0, 0.0, ph, th, ps), (vx, vy, vz, 0.0, 0.0, ph_d, th_d, ps_d),
                         self.u, plant.p_free)
        if self.forces is None:
            return tuple(z[9:]) + (qdd[0], qdd[1], qdd[2], qdd[5], qdd[6], qdd[7], 0.0, 0.0, -plant.g)
        F_Q, F_l = self.forces(tuple(z[0:3]), tuple(z[9:12]), tuple(z[6:9]), tuple(z[15:18]))
        m_Q, m_l = self.m_Q, self.m_l
        return tuple(z[9:]) + (qdd[0] + F_Q[0] / m_Q, qdd[1] + F_Q[1] / m_Q, qdd[2] + F_Q[2] / m_Q,
                               qdd[5], qdd[6], qdd[7], F_l[0] / m_l, F_l[1] / m_l, F_l[2] / m_l - plant.g)

    def to_slack(self, y):
        X_l, V_l, _, _ = self.payload(y)
        self.phi_ref = y[4]
        return (y[0], y[1], y[2], y[5], y[6], y[7]) + X_l + (y[8], y[9], y[10], y[13], y[14], y[15]) + V_l

    def to_taut(self, z):
        theta_l, phi_l, theta_l_dot, phi_l_dot, _ = self.plant.swing(z, self.phi_ref)
        q = (z[0], z[1], z[2], theta_l, phi_l, z[3], z[4], z[5])
        check_angles(q)
        return q + (z[9], z[10], z[11], theta_l_dot, phi_l_dot, z[12], z[13], z[14])

    @staticmethod
    def split(z):
        return tuple(z[0:3]), tuple(z[9:12]), tuple(z[6:9]), tuple(z[15:18])

    @staticmethod
    def join(z, V_Q, V_l):
        return tuple(z[:9]) + tuple(V_Q) + tuple(z[12:15]) + tuple(V_l)


class SpatialPlant(CablePlantModel):
    """The spatial quad-payload dynamics, with a fixed-step RK4 integrator."""

    def __init__(self, **parameters):
        values = self._checked(PARAMETERS + CABLE_PARAMETERS, parameters)
        m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l = (values[p.name] for p in PARAMETERS)
        self.m_Q, self.m_l, self.l, self.g = m_Q, m_l, l, g
        self.I_xx, self.I_yy, self.I_zz, self.I_l = I_xx, I_yy, I_zz, I_l
        self.M = m_Q + m_l
        #: parameters in the order of the generated equations
        self.p = (m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l)
        #: the quad alone: a massless payload with a unit inertia that keeps the
        #: swing coordinates at rest (see the module docstring)
        self.p_free = (m_Q, 0.0, l, g, I_xx, I_yy, I_zz, 1.0)

    def system(self, inputs, forces=None, phi_ref=0.0):
        return SpatialSystem(self, inputs, forces, phi_ref)

    # -- dynamics -----------------------------------------------------------
    def mass_matrix(self, q):
        """``M(q)``, 8 tuples of 8."""
        return equations.dynamics(q, (0.0,) * 8, (0.0,) * 4, self.p)[0]

    def _qdd(self, q, qd, u, p=None):
        check_angles(q)
        M, rhs = equations.dynamics(q, qd, u, self.p if p is None else p)
        try:
            return equations.solve(M, rhs)
        except ArithmeticError as error:  # cannot happen inside the angle limits
            raise ModelInputError(f"{error} at q = {tuple(q)!r}") from None

    def accelerations(self, q, qd, u1, tau_x, tau_y, tau_z):
        """``qdd`` (8-tuple) solving ``M(q) qdd = f_ext - C(q, qd) qd - G(q)``."""
        return tuple(self._qdd(q, qd, (u1, tau_x, tau_y, tau_z)))

    def step(self, state, inputs, dt, substeps=SUBSTEPS, forces=None):
        """Advance a taut ``state`` by ``dt`` with ``inputs`` held (the rigid rod).

        Returns the new state (16-tuple) and the smallest cable tension seen at
        the substep boundaries, like :meth:`PlanarPlant.step`.
        """
        sys = self.system(inputs, forces)
        new_state, t_min, _ = integrate(sys.taut_f, sys.tension, tuple(state), dt, substeps)
        return new_state, t_min

    # -- the hybrid cable ------------------------------------------------------
    def swing(self, z, phi_ref):
        """``(theta_l, phi_l, theta_l_dot, phi_l_dot, distance)`` of a slack
        state, geometrically from the positions (``phi_l`` on the branch
        nearest ``phi_ref``)."""
        r = (z[6] - z[0], z[7] - z[1], z[8] - z[2])  # from quad to payload
        w = (z[15] - z[9], z[16] - z[10], z[17] - z[11])
        d = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        u = [c / d for c in r]
        theta_l = math.asin(max(-1.0, min(1.0, u[1])))
        phi_l = unwrap(math.atan2(-u[0], -u[2]), phi_ref)
        radial = u[0] * w[0] + u[1] * w[1] + u[2] * w[2]
        du = [(a - radial * b) / d for a, b in zip(w, u)]  # the unit vector's rate
        ct = math.cos(theta_l)
        return (theta_l, phi_l, du[1] / ct, (math.sin(phi_l) * du[2] - math.cos(phi_l) * du[0]) / ct, d)

    def outputs(self, motion, phi_ref):
        """The taut state's 16 values (swing geometric when slack), then
        ``(x_l, y_l, z_l, vx_l, vy_l, vz_l, distance)``."""
        y = motion.y
        if motion.mode == TAUT:
            X_l, V_l, _, _ = self.system((0.0,) * 4).payload(y)
            return tuple(y), X_l + V_l + (self.l,)
        theta_l, phi_l, theta_l_dot, phi_l_dot, d = self.swing(y, phi_ref)
        state = (y[0], y[1], y[2], theta_l, phi_l, y[3], y[4], y[5],
                 y[9], y[10], y[11], theta_l_dot, phi_l_dot, y[12], y[13], y[14])
        return state, tuple(y[6:9]) + tuple(y[15:18]) + (d,)

    # -- diagnostics ----------------------------------------------------------
    def energy(self, state):
        """Total mechanical energy (J), potential energy zero at z = 0."""
        return equations.energy(state[:8], state[8:], self.p)

    def power(self, state, inputs):
        """Power delivered by thrust and body torques (W): ``f_ext . qd``."""
        return equations.power(state[:8], state[8:], tuple(inputs), self.p)

    def body_rates(self, state):
        """Body angular velocity ``(w_x, w_y, w_z)`` (rad/s)."""
        return equations.body_rates(state[:8], state[8:])

    def payload_position(self, state):
        """``(x_l, y_l, z_l)`` (m)."""
        return equations.payload_position(state[:8], self.p)

    def energy_slack(self, z):
        """Total mechanical energy (J) of a slack state: the quad's (the
        generated energy with a massless payload at rest) plus the payload's."""
        q = (z[0], z[1], z[2], 0.0, 0.0, z[3], z[4], z[5])
        qd = (z[9], z[10], z[11], 0.0, 0.0, z[12], z[13], z[14])
        v2 = z[15] * z[15] + z[16] * z[16] + z[17] * z[17]
        return equations.energy(q, qd, self.p_free) + self.m_l * (0.5 * v2 + self.g * z[8])
