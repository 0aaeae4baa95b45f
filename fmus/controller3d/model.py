"""The planar payload controller extended to 3D by the same design.

Conventions are the spatial plant's (:mod:`fmus.plant3d.model`): z up;
payload at ``X_Q + l q`` with the unit cable vector

    q = (-cos(theta_l) sin(phi_l),  sin(theta_l),  -cos(theta_l) cos(phi_l));

Z-Y-X Euler angles ``eta = (phi, theta, psi)``, ``R = R_z(psi) R_y(theta) R_x(phi)``,
thrust ``u1 R e_z``, body rates ``w = J_2(phi, theta) eta_dot``, body torques
``tau``.  Derivations and every choice: ``fmus/controller3d/README.md``.

Outer loop.  Position errors ``e = X_Q - X_d``; the swing-damping coordinates
come from the pendulum's energy (passive from the quad's acceleration ``u`` to
``-q_dot``)::

    xi_x = e_x + k_swing cos(theta_l) sin(phi_l)      (the planar e_x + k_swing sin(phi_l) at theta_l = 0)
    xi_y = e_y - k_swing sin(theta_l)
    u_x = x_d_ddot - kp_x xi_x - kd_x xi_x_dot,  u_y = y_d_ddot - kp_y xi_y - kd_y xi_y_dot
    u_z = z_d_ddot - kp_z e_z - kd_z e_z_dot

The thrust vector that gives the quad exactly ``a_Q = u`` (the swing
equations solved for the swing accelerations at ``a_Q = u``)::

    b = u + g e_z,   h = q_ddot at zero swing accelerations,   r = b + l h
    e1 = dq/dtheta_l,   e2 = (dq/dphi_l) / cos(theta_l) = (-cos phi_l, 0, sin phi_l)   (orthonormal, tangent)
    F = M b + m_l l h - m_l (rho1 (r.e1) e1 + rho2 (r.e2) e2)
    rho1 = m_l l^2 / (m_l l^2 + I_l),   rho2 = m_l l^2 cos^2(theta_l) / (m_l l^2 cos^2(theta_l) + I_l)

which for ``I_l = 0`` (``rho1 = rho2 = 1``) is ``F = m_Q b - T q`` with the
cable tension ``T = m_l (b.(-q) + l |q_dot|^2)``.  Desired attitude: ``b3_d``
along ``F`` with the tilt (angle from vertical) bounded by ``theta_max``, yaw
``psi_ref``; ``u1 = F . b3`` on the current attitude, ``u1 >= 0``.

With ``tau_d > 0`` the estimate ``d_hat`` of the external force
(:class:`fmus.controls.DisturbanceEstimate`, from the momentum balance of the
last step, all three axes) is subtracted from ``F`` before the attitude and
the thrust are taken from it (``fmus/controller/README.md``).

Inner loop.  Per Euler angle ``a`` the planar command-filtered backstepping
(command ``a_c`` from a critically damped filter of bandwidth ``omega_cmd``
on ``a_d``) gives a desired angular acceleration::

    a_ddot_des = -lambda_r (a_dot - a_rate_d) + a_rate_d_dot,
    a_rate_d = -lambda_a (a - a_c) + a_c_dot,  a_rate_d_dot = -lambda_a (a_dot - a_c_dot) + a_c_ddot

with ``(lambda_a, lambda_r) = (lambda_theta, lambda_omega)`` for roll and
pitch and ``(lambda_psi, lambda_psi_dot)`` for yaw.  The torque inverts the
attitude dynamics exactly (the attitude block of the plant is decoupled from
translation and swing)::

    tau = J_Q (J_2 eta_ddot_des + J_2_dot eta_dot) + w x (J_Q w),   w = J_2 eta_dot

which equals ``J_2^-T (M_att eta_ddot_des + C_att eta_dot)`` with
``M_att = J_2^T J_Q J_2``, without inverting ``J_2``.

Only the standard library is needed (the FMU imports nothing else from here).
"""
import math

from .. import controls
from ..cable import INERTIA_RANGE
from ..checks import ModelInputError, Parameter, check_parameters, require_finite
from ..trajectories import ShapedReference

INPUT_NAMES = ("x_Q", "y_Q", "z_Q", "vx_Q", "vy_Q", "vz_Q", "phi", "theta", "psi",
               "phi_dot", "theta_dot", "psi_dot", "phi_l", "phi_l_dot", "theta_l", "theta_l_dot")
OUTPUT_NAMES = ("u1", "tau_x", "tau_y", "tau_z", "theta_d", "phi_d")


# -- the commanded trajectory (the planar controller's, plus y) -------------------------
class Reference3D(ShapedReference):
    """Commanded position ``(x_d, y_d, z_d)`` and derivatives (see
    :mod:`fmus.trajectories`): ``(x, x_dot, x_ddot, y, y_dot, y_ddot, z, z_dot, z_ddot)``."""


# -- the two exact inversions, as functions (the tests check them on the plant) ----------
def thrust_vector(a, swing, swing_dot, m_Q, m_l, l, g, I_l, payload_force=None):
    """The thrust vector ``F`` (inertial frame) that gives the quad the
    acceleration ``a = (a_x, a_y, a_z)`` when the cable has the angles
    ``swing = (theta_l, phi_l)`` and rates ``swing_dot``: the swing equations
    are solved for the swing accelerations at ``a_Q = a`` and the quad's
    equation ``F = M (a + g e_z) + m_l l q_ddot`` is evaluated with them.
    Exact for any ``I_l`` (see the module docstring).  ``payload_force``: an
    external force on the payload, if known, in its swing equations (the
    payload's ``m_l (a + l q_ddot) = -T q - m_l g e_z + F_l`` along the
    tangents: ``r`` less ``F_l / m_l``); the force itself is not in ``F``."""
    th, ph = swing
    thd, phd = swing_dot
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
    M = m_Q + m_l
    bx, by, bz = a[0], a[1], g + a[2]
    # h: q_ddot with zero swing accelerations
    w2 = thd * thd + phd * phd
    cross = 2.0 * st * thd * phd
    hx = ct * sp * w2 + cross * cp
    hy = -st * thd * thd
    hz = ct * cp * w2 - cross * sp
    rx, ry, rz = bx + l * hx, by + l * hy, bz + l * hz
    if payload_force is not None:
        rx, ry, rz = rx - payload_force[0] / m_l, ry - payload_force[1] / m_l, rz - payload_force[2] / m_l
    # orthonormal tangent basis of the cable direction
    e1x, e1y, e1z = st * sp, ct, st * cp
    e2x, e2z = -cp, sp
    ml2 = m_l * l * l
    if I_l == 0.0:
        rho1 = rho2 = 1.0
    else:
        rho1 = ml2 / (ml2 + I_l)
        mc = ml2 * ct * ct
        rho2 = mc / (mc + I_l)
    k1 = m_l * rho1 * (rx * e1x + ry * e1y + rz * e1z)
    k2 = m_l * rho2 * (rx * e2x + rz * e2z)
    ml = m_l * l
    return (M * bx + ml * hx - k1 * e1x - k2 * e2x,
            M * by + ml * hy - k1 * e1y,
            M * bz + ml * hz - k1 * e1z - k2 * e2z)


def attitude_torques(eta, eta_dot, eta_ddot, I_xx, I_yy, I_zz):
    """Body torques that give the Euler angles ``eta = (phi, theta, psi)`` the
    acceleration ``eta_ddot``: ``tau = J_Q w_dot + w x J_Q w`` with
    ``w = J_2 eta_dot``, ``w_dot = J_2 eta_ddot + J_2_dot eta_dot``; the
    attitude block ``J_2^T tau = M_att eta_ddot + C_att eta_dot`` solved for
    ``tau`` without inverting ``J_2``."""
    phi, theta, _ = eta
    pd, td, sd = eta_dot
    pdd, tdd, sdd = eta_ddot
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    wx = pd - st * sd
    wy = cf * td + sf * ct * sd
    wz = -sf * td + cf * ct * sd
    ax = pdd - st * sdd - ct * td * sd
    ay = cf * tdd + sf * ct * sdd - sf * pd * td + (cf * ct * pd - sf * st * td) * sd
    az = -sf * tdd + cf * ct * sdd - cf * pd * td - (sf * ct * pd + cf * st * td) * sd
    hx, hy, hz = I_xx * wx, I_yy * wy, I_zz * wz
    return (I_xx * ax + (wy * hz - wz * hy),
            I_yy * ay + (wz * hx - wx * hz),
            I_zz * az + (wx * hy - wy * hx))


def swing_coordinates(phi_l, phi_l_dot, theta_l, theta_l_dot):
    """The swing-damping coordinates ``(cos(theta_l) sin(phi_l), its rate,
    sin(theta_l), its rate)`` (the outer loop's ``xi`` less the position errors)."""
    sp, cp, st, ct = math.sin(phi_l), math.cos(phi_l), math.sin(theta_l), math.cos(theta_l)
    return ct * sp, ct * cp * phi_l_dot - st * sp * theta_l_dot, st, ct * theta_l_dot


def body_z_axis(phi, theta, psi):
    """The thrust axis ``R e_z`` of the Z-Y-X Euler angles, in the inertial frame."""
    sf, cf, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    ss, cs = math.sin(psi), math.cos(psi)
    return cs * sth * cf + ss * sf, ss * sth * cf - cs * sf, cth * cf


def desired_attitude(F, psi_d, theta_max):
    """``(phi_d, theta_d)``: body z axis along ``F`` at yaw ``psi_d``, the tilt
    (angle of the body z axis from vertical) bounded by ``theta_max``, the
    horizontal direction kept.  With yaw ``psi_d`` the body z axis is
    ``R_z(psi_d) (sin(theta) cos(phi), -sin(phi), cos(theta) cos(phi))``."""
    c, s = math.cos(psi_d), math.sin(psi_d)
    fx, fy, fz = c * F[0] + s * F[1], -s * F[0] + c * F[1], F[2]  # F in the yaw frame
    horizontal = math.hypot(fx, fy)
    if math.atan2(horizontal, fz) > theta_max:  # beyond the cone (also: F pointing down)
        if horizontal == 0.0:  # straight down: no horizontal direction to keep; stay level
            fx, fy, fz = 0.0, 0.0, 1.0
        else:
            k = math.sin(theta_max) / horizontal
            fx, fy, fz = k * fx, k * fy, math.cos(theta_max)
    return math.atan2(-fy, math.hypot(fx, fz)), math.atan2(fx, fz)


#: The controller's parameters, declared once for the model and its FMU.
PARAMETERS = controls.MODEL + (
    # model knowledge (the planar controller's; I_xx, I_zz the spatial plant's)
    Parameter("I_xx", 0.01, "kg.m2", "roll inertia assumed by the controller", "> 0", range=INERTIA_RANGE),
    Parameter("I_yy", 0.02, "kg.m2", "pitch inertia assumed by the controller", "> 0", range=INERTIA_RANGE),
    Parameter("I_zz", 0.03, "kg.m2", "yaw inertia assumed by the controller", "> 0", range=INERTIA_RANGE),
    Parameter("I_l", 0.0, "kg.m2", "payload inertia assumed by the controller", ">= 0",
              range=(0.0, INERTIA_RANGE[1])),
    # outer loop (y: the x gains)
    Parameter("kp_x", 1.0, "1/s2", "position gain along x", "> 0"),
    Parameter("kd_x", 2.0, "1/s", "velocity gain along x", "> 0"),
    Parameter("kp_y", 1.0, "1/s2", "position gain along y", "> 0"),
    Parameter("kd_y", 2.0, "1/s", "velocity gain along y", "> 0"),
    Parameter("kp_z", 4.0, "1/s2", "altitude gain", "> 0"),
    Parameter("kd_z", 4.0, "1/s", "vertical velocity gain", "> 0"),
    Parameter("k_swing", 0.5, "m", "swing-damping gain, both swing angles (0 gives the paper's literal PD law)",
              ">= 0"),
    # inner loop: roll and pitch share lambda_theta, lambda_omega; yaw its own
    Parameter("lambda_theta", 10.0, "1/s", "decay rate of the roll and pitch errors", "> 0"),
    Parameter("lambda_omega", 20.0, "1/s", "decay rate of the roll-rate and pitch-rate errors", "> 0"),
    Parameter("lambda_psi", 5.0, "1/s", "decay rate of the yaw error", "> 0"),
    Parameter("lambda_psi_dot", 10.0, "1/s", "decay rate of the yaw-rate error", "> 0"),
    Parameter("omega_cmd", 20.0, "rad/s", "bandwidth of the roll, pitch and yaw command filters", "> 0"),
    Parameter("theta_max", math.radians(30.0), "rad",
              "bound on the desired tilt (angle of the thrust axis from vertical)", "> 0", below=0.5 * math.pi),
    # commanded trajectory beyond controls.TRAJECTORY
    Parameter("y_ref", 0.0, "m", "commanded position along y"),
    Parameter("psi_ref", 0.0, "rad", "commanded yaw"),
) + controls.TRAJECTORY + controls.PARAMETERS

DEFAULTS = {p.name: p.default for p in PARAMETERS}


class PayloadController3D:
    """Discrete-time controller: call :meth:`start` once, then :meth:`control`
    at every sample with the 16 measurements of that instant
    (:data:`INPUT_NAMES`); both return :data:`OUTPUT_NAMES`."""

    def __init__(self, **params):
        p = check_parameters(PARAMETERS, params, "controller parameter")
        if p["m_l"] == 0.0 and p["I_l"] == 0.0:
            raise ModelInputError("m_l and I_l are both 0: the payload has no inertia")
        self.__dict__.update(p)
        self.mass = controls.MassEstimate(self.m_Q + self.m_l, self.tau_M, self.g)
        # with tau_M on, the vertical axis is the mass estimate's (a mass error is a vertical force at hover)
        self.disturbance = controls.DisturbanceEstimate(self.m_Q + self.m_l, self.tau_d, self.g, 3,
                                                        vertical=not self.mass.active)
        # slow means of the swing coordinates and their rates (the trailing angles in a wind, rate biases)
        self.trail = controls.SlowMean(self.tau_trail, 4)
        # the last command, for the force estimate: thrust axis, mass used, swing term
        self._b3, self._M, self._swing = (0.0, 0.0, 1.0), self.m_Q + self.m_l, (0.0, 0.0, 0.0)
        # the last command, for the mass estimate: thrust, thrust axis's vertical, swing term, saturated?
        self._u1 = self._b3z = self._swing_z = 0.0
        self._saturated = False
        # command filters of (phi, theta, psi): value, rate, and the held target
        self.eta_c = [0.0, 0.0, 0.0]
        self.eta_c_dot = [0.0, 0.0, 0.0]
        self.eta_d = [0.0, 0.0, self.psi_ref]
        self.t = None
        self.reference = None
        #: the last commanded quad acceleration (u_x, u_y, u_z), thrust vector F
        #: and Euler-angle acceleration, for diagnostics and tests
        self.u = self.F = self.eta_ddot_des = None
        #: the external force on the payload if known, for the swing equations: only a reference
        #: loop knows it (``TrueForce`` in benchmarks/pure_models.py); the estimate lumps it into d_hat
        self.payload_force = None

    def start(self, t, meas, reference=None):
        """Initialize at time ``t`` from the first measurements; ``reference``:
        the commanded trajectory at ``t``, ``(x_d, x_d_dot, x_d_ddot, y_d, ...,
        z_d_ddot, psi_d)`` (default: the model's own, from its parameters)."""
        self._check(meas)
        x, y, z = meas[0], meas[1], meas[2]
        self.reference = Reference3D((x, y, z), (self.x_ref, self.y_ref, self.z_ref),
                                     self.vx_cruise, self.t_hover, self.omega_ref, t0=t)
        self.eta_c = [meas[6], meas[7], meas[8]]
        self.eta_c_dot = [0.0, 0.0, 0.0]
        self.mass.start(meas[5])
        self.disturbance.start(meas[3:6])
        self.t = t
        return self._compute(t, meas, reference)

    def control(self, t, meas, reference=None):
        """Advance the command filters to ``t`` and compute the control there;
        ``reference`` as in :meth:`start`."""
        if self.t is None:
            raise ModelInputError("control() called before start()")
        if t < self.t:
            raise ModelInputError(f"time went backwards: {t!r} s after {self.t!r} s")
        self._check(meas)
        dt = t - self.t
        if dt > 0.0:
            for i in range(3):
                self.eta_c[i], self.eta_c_dot[i] = controls.advance_command_filter(
                    self.eta_c[i], self.eta_c_dot[i], self.eta_d[i], self.omega_cmd, dt)
            if self.mass.active:
                b3z = math.cos(meas[7]) * math.cos(meas[6])
                self.mass.update(dt, meas[5], self._u1 * 0.5 * (self._b3z + b3z), self._swing_z, self._saturated)
            if self.disturbance.active:
                b3_then, b3_now = self._b3, body_z_axis(meas[6], meas[7], meas[8])
                force = tuple(self._u1 * 0.5 * (b3_then[i] + b3_now[i]) for i in range(3))
                self.disturbance.update(dt, meas[3:6], self._M, force, self._swing, self._saturated)
            if self.trail.active:
                self.trail.update(dt, swing_coordinates(meas[12], meas[13], meas[14], meas[15]))
        self.t = t
        return self._compute(t, meas, reference)

    @staticmethod
    def _check(meas):
        if len(meas) != len(INPUT_NAMES):
            raise ModelInputError(f"the measurements are {INPUT_NAMES}, got {len(meas)} values")
        if not all(map(math.isfinite, meas)):  # then name the first that is not
            for name, value in zip(INPUT_NAMES, meas):
                require_finite(name, value)

    def _compute(self, t, meas, reference=None):
        (x, y, z, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot,
         phi_l, phi_l_dot, theta_l, theta_l_dot) = meas
        if reference is None:
            reference = self.reference(t) + (self.psi_ref,)
        xd, xd_dot, xd_ddot, yd, yd_dot, yd_ddot, zd, zd_dot, zd_ddot, psi_d = reference
        # -- outer loop: PD on the swing-augmented position errors ------------------
        sp, cp = math.sin(phi_l), math.cos(phi_l)
        st, ct = math.sin(theta_l), math.cos(theta_l)
        ks = self.k_swing
        if self.trail.active:
            # about the slow means: the trailing angles in a wind, the rate estimates' biases
            sx, sx_dot, sy, sy_dot = swing_coordinates(phi_l, phi_l_dot, theta_l, theta_l_dot)
            bx, bx_dot, by, by_dot = self.trail.value
            xi_x = x - xd + ks * (sx - bx)
            xi_x_dot = vx - xd_dot + ks * (sx_dot - bx_dot)
            xi_y = y - yd - ks * (sy - by)
            xi_y_dot = vy - yd_dot - ks * (sy_dot - by_dot)
        else:
            xi_x = x - xd + ks * (ct * sp)
            xi_x_dot = vx - xd_dot + ks * (ct * cp * phi_l_dot - st * sp * theta_l_dot)
            xi_y = y - yd - ks * st
            xi_y_dot = vy - yd_dot - ks * ct * theta_l_dot
        u_x = xd_ddot - self.kp_x * xi_x - self.kd_x * xi_x_dot
        u_y = yd_ddot - self.kp_y * xi_y - self.kd_y * xi_y_dot
        u_z = zd_ddot - self.kp_z * (z - zd) - self.kd_z * (vz - zd_dot)
        self.u = (u_x, u_y, u_z)
        M = self.mass.M_hat
        # The estimated total mass M_hat goes where the quad's mass does: M_hat - m_l plays m_Q.
        m_Q = self.m_Q if M == self.m_Q + self.m_l else M - self.m_l
        F = thrust_vector(self.u, (theta_l, phi_l), (theta_l_dot, phi_l_dot),
                          m_Q, self.m_l, self.l, self.g, self.I_l, self.payload_force)
        swing_z = F[2] - (m_Q + self.m_l) * (self.g + u_z)
        if self.disturbance.active:
            M_used = m_Q + self.m_l
            self._M = M_used
            self._swing = (F[0] - M_used * u_x, F[1] - M_used * u_y, F[2] - M_used * (self.g + u_z))
            d = self.disturbance.d_hat
            F = (F[0] - d[0], F[1] - d[1], F[2] - d[2])
        self.F = F
        phi_d, theta_d = desired_attitude(F, psi_d, self.theta_max)
        self.eta_d = [phi_d, theta_d, psi_d]
        # thrust: F on the current body z axis
        sf, cf, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        ss, cs = math.sin(psi), math.cos(psi)
        b3x = cs * sth * cf + ss * sf
        b3y = ss * sth * cf - cs * sf
        b3z = cth * cf
        saturated = math.atan2(math.hypot(F[0], F[1]), F[2]) > self.theta_max
        u1, saturated = controls.clip_thrust(F[0] * b3x + F[1] * b3y + F[2] * b3z, self.u1_max, saturated)
        self._u1, self._b3z, self._saturated = u1, b3z, saturated
        self._swing_z = swing_z
        if self.disturbance.active:
            self._b3 = (b3x, b3y, b3z)
        # -- inner loop: command-filtered backstepping per Euler angle --------------
        eta, eta_dot = (phi, theta, psi), (phi_dot, theta_dot, psi_dot)
        gains = ((self.lambda_theta, self.lambda_omega), (self.lambda_theta, self.lambda_omega),
                 (self.lambda_psi, self.lambda_psi_dot))
        self.eta_ddot_des = tuple(
            controls.backstepping_axis(eta[i], eta_dot[i], self.eta_c[i], self.eta_c_dot[i], self.eta_d[i],
                                       self.omega_cmd, *gains[i]) for i in range(3))
        tau_x, tau_y, tau_z = attitude_torques(eta, eta_dot, self.eta_ddot_des, self.I_xx, self.I_yy, self.I_zz)
        return u1, tau_x, tau_y, tau_z, theta_d, phi_d
