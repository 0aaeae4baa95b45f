"""The seed paper's controller, with the changes that make it meet its goal.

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

Inner loop (pitch): the paper's nested backstepping,
``e_theta = theta - theta_c``, ``omega_yd = -lambda_theta e_theta + theta_c_dot``,
``e_omega = omega_y - omega_yd``, ``tau_y = I_yy (-lambda_omega e_omega + omega_yd_dot)``,
where ``theta_c`` and its two derivatives come from a critically damped
second-order command filter on ``theta_d`` (command-filtered backstepping),
instead of differentiating ``theta_d`` analytically.

The commanded trajectory is a function of time alone: the raw command
(a step from the initial position to ``(x_ref, z_ref)``, plus a cruise at
``vx_cruise`` from t = 0 to ``t_hover``) passed through a critically damped
third-order filter of bandwidth ``omega_ref``, evaluated in closed form.
"""
import math

from ..checks import ModelInputError, require_finite, require_nonnegative, require_positive
from ..trajectories import ShapedReference, shaped_ramp, shaped_step  # noqa: F401 (shaped_*: public here too)

INPUT_NAMES = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot")


class Reference(ShapedReference):
    """Commanded position ``(x_d, z_d)`` and derivatives (see
    :mod:`fmus.trajectories`): ``(x, x_dot, x_ddot, z, z_dot, z_ddot)``."""

    def __init__(self, x_start, z_start, x_ref, z_ref, vx_cruise, t_hover, omega_ref, t0=0.0):
        super().__init__((x_start, z_start), (x_ref, z_ref), vx_cruise, t_hover, omega_ref, t0)


DEFAULTS = dict(
    # model knowledge (the paper's values; I_yy is ours)
    m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_yy=0.02, I_l=0.0,
    # outer loop
    kp_x=1.0, kd_x=2.0, kp_z=4.0, kd_z=4.0, k_swing=0.5,
    # inner loop
    lambda_theta=10.0, lambda_omega=20.0, omega_cmd=20.0, theta_max=math.radians(30.0),
    # commanded trajectory
    x_ref=0.0, z_ref=0.0, vx_cruise=0.0, t_hover=0.0, omega_ref=1.0,
)


class PayloadController:
    """Discrete-time controller: call :meth:`start` once, then :meth:`control`
    at every sample with the measurements of that instant."""

    def __init__(self, **params):
        unknown = set(params) - set(DEFAULTS)
        if unknown:
            raise ModelInputError(f"unknown controller parameter(s): {', '.join(sorted(unknown))}")
        p = dict(DEFAULTS, **params)
        for name in ("m_Q", "l", "g", "I_yy", "kp_x", "kd_x", "kp_z", "kd_z",
                     "lambda_theta", "lambda_omega", "omega_cmd", "omega_ref"):
            require_positive(name, p[name])
        for name in ("m_l", "I_l", "k_swing", "t_hover"):
            require_nonnegative(name, p[name])
        for name in ("x_ref", "z_ref", "vx_cruise"):
            require_finite(name, p[name])
        require_positive("theta_max", p["theta_max"])
        if p["theta_max"] >= 0.5 * math.pi:
            raise ModelInputError(f"theta_max must be < pi/2 rad, got {p['theta_max']!r}")
        if p["m_l"] == 0.0 and p["I_l"] == 0.0:
            raise ModelInputError("m_l and I_l are both 0: the payload has no inertia")
        self.p = p
        self.__dict__.update(p)
        self.M = self.m_Q + self.m_l
        self.lam = self.m_l * self.l / self.M
        self.swing_gain = self.m_l * self.l / (self.m_l * self.l * self.l + self.I_l)
        # command filter state: theta_c, theta_c_dot, and the held theta_d
        self.theta_c = self.theta_c_dot = self.theta_d = 0.0
        self.t = None
        self.reference = None

    def start(self, t, meas):
        """Initialize at time ``t`` from the first measurements."""
        x, z, _, _, theta, _, _, _ = meas
        self.reference = Reference(x, z, self.x_ref, self.z_ref, self.vx_cruise,
                                   self.t_hover, self.omega_ref, t0=t)
        self.theta_c, self.theta_c_dot = theta, 0.0
        self.t = t
        return self._compute(t, meas)

    def control(self, t, meas):
        """Advance the command filter to ``t`` and compute the control there."""
        if self.t is None:
            raise ModelInputError("control() called before start()")
        if t < self.t:
            raise ModelInputError(f"time went backwards: {t!r} s after {self.t!r} s")
        for name, value in zip(INPUT_NAMES, meas):
            require_finite(name, value)
        self._advance_filter(t - self.t)
        self.t = t
        return self._compute(t, meas)

    def _advance_filter(self, dt):
        # Critically damped filter with theta_d held: the error
        # e = theta_c - theta_d obeys e'' = -w^2 e - 2 w e', solved exactly:
        # expm(A dt) = exp(-w dt) (I + (A + w I) dt).
        if dt <= 0.0:
            return
        w = self.omega_cmd
        e, ed = self.theta_c - self.theta_d, self.theta_c_dot
        k = math.exp(-w * dt)
        e_new = k * (e * (1.0 + w * dt) + ed * dt)
        ed_new = k * (-w * w * dt * e + ed * (1.0 - w * dt))
        self.theta_c = self.theta_d + e_new
        self.theta_c_dot = ed_new

    def _compute(self, t, meas):
        x, z, vx, vz, theta, omega_y, phi, phi_dot = meas
        self.reference_now = reference = self.reference(t)
        xd, xd_dot, xd_ddot, zd, zd_dot, zd_ddot = reference
        s, c = math.sin(phi), math.cos(phi)
        ks = self.k_swing
        xi = x - xd + ks * s
        xi_dot = vx - xd_dot + ks * c * phi_dot
        u_x = xd_ddot - self.kp_x * xi - self.kd_x * xi_dot
        u_z = zd_ddot - self.kp_z * (z - zd) - self.kd_z * (vz - zd_dot)
        phi_ddot = self.swing_gain * (u_x * c - (self.g + u_z) * s)
        pd2 = phi_dot * phi_dot
        f1 = c * pd2 + s * phi_ddot
        f2 = s * pd2 - c * phi_ddot
        Fx = self.M * (u_x + self.lam * f2)
        Fz = self.M * (self.g + u_z + self.lam * f1)
        theta_d = math.atan2(Fx, Fz)
        tm = self.theta_max
        theta_d = tm if theta_d > tm else (-tm if theta_d < -tm else theta_d)
        self.theta_d = theta_d
        u1 = Fx * math.sin(theta) + Fz * math.cos(theta)
        if u1 < 0.0:
            u1 = 0.0
        # inner loop: nested backstepping on the command-filtered theta_d
        w = self.omega_cmd
        theta_c, theta_c_dot = self.theta_c, self.theta_c_dot
        theta_c_ddot = w * w * (theta_d - theta_c) - 2.0 * w * theta_c_dot
        e_theta = theta - theta_c
        omega_yd = -self.lambda_theta * e_theta + theta_c_dot
        omega_yd_dot = -self.lambda_theta * (omega_y - theta_c_dot) + theta_c_ddot
        e_omega = omega_y - omega_yd
        tau_y = self.I_yy * (-self.lambda_omega * e_omega + omega_yd_dot)
        return u1, tau_y, theta_d
