"""The paper's controller, with the changes that make it meet its goal.

Outer loop (position and swing).  From the paper's eqs. (24)-(25), the thrust
vector that gives the quad the accelerations ``(u_x, u_z)`` is::

    F = M (u_x + lambda f2,  g + u_z + lambda f1),   lambda = m_l l / M
    f1 = cos(phi) phi_dot^2 + sin(phi) phi_ddot
    f2 = sin(phi) phi_dot^2 - cos(phi) phi_ddot

(the paper's 'remedied' hover form, extended to non-zero ``u_x, u_z``, and with
the factor ``M`` that its expression for ``u1`` drops).  The desired pitch is
``theta_d = atan2(F_x, F_z)``, clipped to ``+-theta_max``, and the thrust is the
projection of ``F`` on the actual body axis, ``u1 = F . (sin theta, cos theta)``.
``phi_ddot`` comes from the swing equation at the commanded accelerations,
``J phi_ddot = m_l l (u_x cos(phi) - (g + u_z) sin(phi))``, so that with a
perfect pitch loop the cancellation is exact; the paper's linear pendulum
``phi_ddot = -(g/l) phi`` is its special case ``u_x = u_z = 0``, small phi.

The accelerations are a PD law with a swing-damping term (derivation in
``fmus/controller/README.md``): with ``e_x = x_Q - x_d`` and
``xi = e_x + k_swing sin(phi)``,

    u_x = x_d_ddot - kp_x xi - kd_x xi_dot,   xi_dot = e_x_dot + k_swing cos(phi) phi_dot
    u_z = z_d_ddot - kp_z e_z - kd_z e_z_dot

makes ``V = e_x_dot^2/2 + k_swing E_swing + kp_x xi^2/2`` non-increasing, so the
swing decays while the quad returns to its commanded position; the paper's
literal PD (``k_swing = 0``) leaves the pendulum undamped.

An external force (drag, a wind) is estimated and cancelled when
``tau_d > 0``: ``F`` above less the estimate ``d_hat`` of
:class:`fmus.controls.DisturbanceEstimate`, which reads the momentum balance
of the last step (derivation and the choice over integral action in
``fmus/controller/README.md``).  With ``tau_trail > 0`` the swing is damped
about its slow mean, the trailing angle in a wind: ``sin(phi)`` and
``cos(phi) phi_dot`` in ``xi``, ``xi_dot`` less their first-order lags
(:class:`fmus.controls.SlowMean`), which also removes a biased rate
estimate's offset.

Inner loop (pitch): the paper's nested backstepping,
``e_theta = theta - theta_c``, ``omega_yd = -lambda_theta e_theta + theta_c_dot``,
``e_omega = omega_y - omega_yd``, ``tau_y = I_yy (-lambda_omega e_omega + omega_yd_dot)``,
where ``theta_c`` and its two derivatives come from a critically damped
second-order command filter on ``theta_d`` (command-filtered backstepping),
instead of differentiating ``theta_d`` analytically.

The commanded trajectory ``(x_d, x_d_dot, x_d_ddot, z_d, z_d_dot, z_d_ddot)``
is an argument of :meth:`PayloadController.start` and
:meth:`PayloadController.control`: in the FMU it comes from the trajectory
component (``fmus/trajectory/``) through the inputs ``x_d, vx_d, ax_d, z_d,
vz_d, az_d``.  Without it the model makes its own from its parameters
``x_ref, z_ref, vx_cruise, t_hover, omega_ref`` (the same shaped step and
cruise, :mod:`fmus.trajectories`), so that the model runs on its own in tests.
"""
import math

from .. import controls
from ..cable import INERTIA_RANGE
from ..checks import ModelInputError, Parameter, check_parameters, require_finite
from ..trajectories import ShapedReference

INPUT_NAMES = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot")


class Reference(ShapedReference):
    """Commanded position ``(x_d, z_d)`` and derivatives (see
    :mod:`fmus.trajectories`): ``(x, x_dot, x_ddot, z, z_dot, z_ddot)``."""

    def __init__(self, x_start, z_start, x_ref, z_ref, vx_cruise, t_hover, omega_ref, t0=0.0):
        super().__init__((x_start, z_start), (x_ref, z_ref), vx_cruise, t_hover, omega_ref, t0)


#: The controller's parameters, declared once for the model and its FMU.
PARAMETERS = controls.MODEL + (
    # model knowledge beyond controls.MODEL (the paper's values; I_yy is ours)
    Parameter("I_yy", 0.02, "kg.m2", "pitch inertia assumed by the controller", "> 0", range=INERTIA_RANGE),
    Parameter("I_l", 0.0, "kg.m2", "payload inertia assumed by the controller", ">= 0",
              range=(0.0, INERTIA_RANGE[1])),
    # outer loop
    Parameter("kp_x", 1.0, "1/s2", "position gain along x", "> 0"),
    Parameter("kd_x", 2.0, "1/s", "velocity gain along x", "> 0"),
    Parameter("kp_z", 4.0, "1/s2", "altitude gain", "> 0"),
    Parameter("kd_z", 4.0, "1/s", "vertical velocity gain", "> 0"),
    Parameter("k_swing", 0.5, "m", "swing-damping gain (0 gives the paper's literal PD law)", ">= 0"),
    # inner loop
    Parameter("lambda_theta", 10.0, "1/s", "decay rate of the pitch error", "> 0"),
    Parameter("lambda_omega", 20.0, "1/s", "decay rate of the pitch-rate error", "> 0"),
    Parameter("omega_cmd", 20.0, "rad/s", "bandwidth of the pitch command filter", "> 0"),
    Parameter("theta_max", math.radians(30.0), "rad", "bound on the desired pitch", "> 0", below=0.5 * math.pi),
) + controls.TRAJECTORY + controls.PARAMETERS

DEFAULTS = {p.name: p.default for p in PARAMETERS}


class PayloadController:
    """Discrete-time controller: call :meth:`start` once, then :meth:`control`
    at every sample with the measurements of that instant."""

    def __init__(self, **params):
        p = check_parameters(PARAMETERS, params, "controller parameter")
        if p["m_l"] == 0.0 and p["I_l"] == 0.0:
            raise ModelInputError("m_l and I_l are both 0: the payload has no inertia")
        self.__dict__.update(p)
        self.M = self.m_Q + self.m_l
        self.lam = self.m_l * self.l / self.M
        self.swing_gain = self.m_l * self.l / (self.m_l * self.l * self.l + self.I_l)
        self.mass = controls.MassEstimate(self.M, self.tau_M, self.g)
        # a mass error and a vertical force look alike: with tau_M on, the vertical axis is the mass estimate's
        self.disturbance = controls.DisturbanceEstimate(self.M, self.tau_d, self.g, 2, vertical=not self.mass.active)
        # slow means of sin(phi_l) and its rate cos(phi_l) phi_l_dot
        self.trail = controls.SlowMean(self.tau_trail, 2)
        # command filter state: theta_c, theta_c_dot, and the held theta_d
        self.theta_c = self.theta_c_dot = self.theta_d = 0.0
        self.t = None
        self.reference = None
        #: the external force on the payload (x, z) if known, for the swing equation; only a
        #: reference loop knows it (``TrueForce`` in benchmarks/pure_models.py), the estimate lumps it into d_hat
        self.payload_force = None
        # the last command, for the mass estimate: thrust, pitch, swing term, saturated?
        self._u1 = self._cos_theta = self._swing_z = 0.0
        self._saturated = False
        # ... and for the force estimate: sin(theta), the mass used, the swing term (x, z)
        self._sin_theta, self._M, self._swing = 0.0, self.M, (0.0, 0.0)

    def start(self, t, meas, reference=None):
        """Initialize at time ``t`` from the first measurements; ``reference``:
        the commanded trajectory at ``t`` (default: the model's own)."""
        x, z, _, vz, theta, _, _, _ = meas
        self.reference = Reference(x, z, self.x_ref, self.z_ref, self.vx_cruise,
                                   self.t_hover, self.omega_ref, t0=t)
        self.theta_c, self.theta_c_dot = theta, 0.0
        self.mass.start(vz)
        self.disturbance.start((meas[2], vz))
        self.t = t
        return self._compute(t, meas, reference)

    def control(self, t, meas, reference=None):
        """Advance the command filter (and the mass estimate) to ``t`` and compute the control there;
        ``reference``: the commanded trajectory at ``t`` (default: the model's own)."""
        if self.t is None:
            raise ModelInputError("control() called before start()")
        if t < self.t:
            raise ModelInputError(f"time went backwards: {t!r} s after {self.t!r} s")
        if not all(map(math.isfinite, meas)):  # then name the first that is not
            for name, value in zip(INPUT_NAMES, meas):
                require_finite(name, value)
        dt = t - self.t
        if dt > 0.0:
            self.theta_c, self.theta_c_dot = controls.advance_command_filter(
                self.theta_c, self.theta_c_dot, self.theta_d, self.omega_cmd, dt)
            if self.mass.active:
                cos_theta = math.cos(meas[4])
                self.mass.update(dt, meas[3], self._u1 * 0.5 * (self._cos_theta + cos_theta),
                                 self._swing_z, self._saturated)
            if self.disturbance.active:
                self._update_disturbance(dt, meas)
            if self.trail.active:
                self.trail.update(dt, (math.sin(meas[6]), math.cos(meas[6]) * meas[7]))
        self.t = t
        return self._compute(t, meas, reference)

    def _update_disturbance(self, dt, meas):
        """The force estimate's sample: the thrust held over the step on the
        thrust axis averaged over it, as the mass estimate takes it."""
        u1, theta = self._u1, meas[4]
        force = (u1 * 0.5 * (self._sin_theta + math.sin(theta)), u1 * 0.5 * (self._cos_theta + math.cos(theta)))
        self.disturbance.update(dt, (meas[2], meas[3]), self._M, force, self._swing, self._saturated)

    def _compute(self, t, meas, reference=None):
        x, z, vx, vz, theta, omega_y, phi, phi_dot = meas
        if reference is None:
            reference = self.reference(t)
        self.reference_now = reference
        xd, xd_dot, xd_ddot, zd, zd_dot, zd_ddot = reference
        s, c = math.sin(phi), math.cos(phi)
        ks = self.k_swing
        if self.trail.active:
            # about the swing's slow means: the trailing angle in a wind, and the swing-rate estimate's bias
            s_bar, rate_bar = self.trail.value
            xi = x - xd + ks * (s - s_bar)
            xi_dot = vx - xd_dot + ks * (c * phi_dot - rate_bar)
        else:
            xi = x - xd + ks * s
            xi_dot = vx - xd_dot + ks * c * phi_dot
        u_x = xd_ddot - self.kp_x * xi - self.kd_x * xi_dot
        u_z = zd_ddot - self.kp_z * (z - zd) - self.kd_z * (vz - zd_dot)
        phi_ddot = self.swing_gain * (u_x * c - (self.g + u_z) * s)
        if self.payload_force is not None:  # its generalized force l (sin(phi) F_lz - cos(phi) F_lx)
            F_lx, F_lz = self.payload_force
            phi_ddot += self.swing_gain * (s * F_lz - c * F_lx) / self.m_l
        pd2 = phi_dot * phi_dot
        f1 = c * pd2 + s * phi_ddot
        f2 = s * pd2 - c * phi_ddot
        M = self.mass.M_hat
        lam = self.lam if M == self.M else self.m_l * self.l / M
        Fx = M * (u_x + lam * f2)
        Fz = M * (self.g + u_z + lam * f1)
        if self.disturbance.active:
            self._M, self._swing = M, (M * lam * f2, M * lam * f1)
            d_x, d_z = self.disturbance.d_hat
            Fx, Fz = Fx - d_x, Fz - d_z
        theta_d = math.atan2(Fx, Fz)
        tm = self.theta_max
        saturated = not -tm <= theta_d <= tm
        theta_d = tm if theta_d > tm else (-tm if theta_d < -tm else theta_d)
        self.theta_d = theta_d
        u1, saturated = controls.clip_thrust(Fx * math.sin(theta) + Fz * math.cos(theta), self.u1_max, saturated)
        self._u1, self._cos_theta, self._saturated = u1, math.cos(theta), saturated
        if self.disturbance.active:
            self._sin_theta = math.sin(theta)
        self._swing_z = M * lam * f1
        # inner loop: nested backstepping on the command-filtered theta_d
        tau_y = self.I_yy * controls.backstepping_axis(theta, omega_y, self.theta_c, self.theta_c_dot, theta_d,
                                                       self.omega_cmd, self.lambda_theta, self.lambda_omega)
        return u1, tau_y, theta_d
