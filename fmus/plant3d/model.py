"""Spatial (8-DOF) quadcopter with a cable-suspended payload: the seed paper's eq. 7.

Generalized coordinates ``q = (x_Q, y_Q, z_Q, theta_l, phi_l, phi, theta, psi)``
as in the seed; z points up, gravity along -z.  The state is ``q`` followed by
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
  [0, -sin(phi), cos(phi) cos(theta)]]`` (the seed's eq. 5; its eq. 6 has the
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
"""
import math

from ..checks import ModelInputError, require_finite, require_nonnegative, require_positive
from . import equations

Q_NAMES = equations.Q_NAMES
QD_NAMES = tuple(n + "_dot" for n in Q_NAMES)
STATE_NAMES = Q_NAMES + QD_NAMES
INPUT_NAMES = equations.INPUT_NAMES
PARAM_NAMES = equations.PARAM_NAMES

#: Default parameters: the seed's masses, length and gravity; the seed gives
#: no inertia: I_yy as in the planar plant, I_xx and I_zz our choice (a
#: quadcopter is roughly symmetric in roll and pitch; these defaults are not,
#: so that the tests see every inertia term), point-mass payload.
DEFAULTS = dict(m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_xx=0.01, I_yy=0.02, I_zz=0.03, I_l=0.0)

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


def check_inputs(inputs):
    if len(inputs) != len(INPUT_NAMES):
        raise ModelInputError(f"the inputs are {INPUT_NAMES}, got {len(inputs)} values")
    for name, value in zip(INPUT_NAMES, inputs):
        require_finite(name, value)


def from_planar(state):
    """The spatial state of a planar state ``(x_Q, z_Q, phi_l, theta, vx_Q, vz_Q, phi_l_dot, omega_y)``."""
    x, z, phi_l, th, vx, vz, pd, om = state
    return (x, 0.0, z, 0.0, phi_l, 0.0, th, 0.0, vx, 0.0, vz, 0.0, pd, 0.0, om, 0.0)


def to_planar(state):
    """The planar components of a spatial state (whatever its out-of-plane part)."""
    return (state[0], state[2], state[4], state[6], state[8], state[10], state[12], state[14])


class SpatialPlant:
    """The spatial quad-payload dynamics, with a fixed-step RK4 integrator."""

    def __init__(self, m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_xx=0.01, I_yy=0.02, I_zz=0.03, I_l=0.0):
        require_positive("m_Q", m_Q)
        require_nonnegative("m_l", m_l)
        require_positive("l", l)
        require_positive("g", g)
        require_positive("I_xx", I_xx)
        require_positive("I_yy", I_yy)
        require_positive("I_zz", I_zz)
        require_nonnegative("I_l", I_l)
        if m_l == 0.0 and I_l == 0.0:
            raise ModelInputError("m_l and I_l are both 0: the payload has no inertia")
        self.m_Q, self.m_l, self.l, self.g = m_Q, m_l, l, g
        self.I_xx, self.I_yy, self.I_zz, self.I_l = I_xx, I_yy, I_zz, I_l
        self.M = m_Q + m_l
        #: parameters in the order of the generated equations
        self.p = (m_Q, m_l, l, g, I_xx, I_yy, I_zz, I_l)

    # -- dynamics -----------------------------------------------------------
    def mass_matrix(self, q):
        """``M(q)``, 8 tuples of 8."""
        return equations.dynamics(q, (0.0,) * 8, (0.0,) * 4, self.p)[0]

    def _qdd(self, q, qd, u):
        check_angles(q)
        M, rhs = equations.dynamics(q, qd, u, self.p)
        try:
            return equations.solve(M, rhs)
        except ArithmeticError as error:  # cannot happen inside the angle limits
            raise ModelInputError(f"{error} at q = {tuple(q)!r}") from None

    def accelerations(self, q, qd, u1, tau_x, tau_y, tau_z):
        """``qdd`` (8-tuple) solving ``M(q) qdd = f_ext - C(q, qd) qd - G(q)``."""
        return tuple(self._qdd(q, qd, (u1, tau_x, tau_y, tau_z)))

    def derivatives(self, state, inputs):
        """Time derivative of the 16-value state with inputs ``(u1, tau_x, tau_y, tau_z)``."""
        return tuple(state[8:]) + tuple(self._qdd(state[:8], state[8:], tuple(inputs)))

    def cable_tension(self, state, inputs):
        """Axial force in the cable (N); zero or less means the taut-cable
        assumption no longer holds.  ``T = m_l (a_l + g e_z) . n``, ``n`` the
        unit vector from payload to quad; the planar plant's formula in the plane."""
        q, qd = state[:8], state[8:]
        return equations.cable_tension(q, qd, self._qdd(q, qd, tuple(inputs)), self.p)

    def step(self, state, inputs, dt, substeps=SUBSTEPS):
        """Advance ``state`` by ``dt`` with ``inputs`` held; classical RK4 in ``substeps``.

        Returns the new state (16-tuple) and the smallest cable tension seen at
        the substep boundaries, like :meth:`PlanarPlant.step`.
        """
        u = tuple(inputs)
        h = dt / substeps
        h2 = 0.5 * h
        h6 = h / 6.0
        acc = self._qdd
        tension = equations.cable_tension
        p = self.p
        q = list(state[:8])
        v = list(state[8:])
        r8 = range(8)
        t_min = math.inf
        for _ in range(substeps):
            a1 = acc(q, v, u)
            t = tension(q, v, a1, p)
            if t < t_min:
                t_min = t
            q2 = [q[i] + h2 * v[i] for i in r8]
            v2 = [v[i] + h2 * a1[i] for i in r8]
            a2 = acc(q2, v2, u)
            q3 = [q[i] + h2 * v2[i] for i in r8]
            v3 = [v[i] + h2 * a2[i] for i in r8]
            a3 = acc(q3, v3, u)
            q4 = [q[i] + h * v3[i] for i in r8]
            v4 = [v[i] + h * a3[i] for i in r8]
            a4 = acc(q4, v4, u)
            q = [q[i] + h6 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]) for i in r8]
            v = [v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]) for i in r8]
        # kept for the FMU, which reports the tension at the communication point
        end = self.end_tension = tension(q, v, acc(q, v, u), p)
        return tuple(q) + tuple(v), min(t_min, end)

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

    def hover_thrust(self):
        return self.M * self.g
