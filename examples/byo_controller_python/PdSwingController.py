"""A controller for the planar quadcopter with a cable-suspended payload,
written with plain pythonfmu: PD position control with swing damping and a PD
pitch loop, following a commanded trajectory.

Build it with ``pythonfmu build -f PdSwingController.py`` and swap it in with
``python cosim/run.py case1 --swap controller=PdSwingController.fmu``.

The law (z up, ``phi_l > 0`` when the payload trails towards -x)::

    a_x     = ax_d + kp_x (x_d - x_Q) + kd_x (vx_d - vx_Q) - k_swing phi_l_dot
    a_z     = az_d + kp_z (z_d - z_Q) + kd_z (vz_d - vz_Q)
    theta_d = atan2(a_x, g + a_z)
    u1      = (m_Q + m_l) sqrt(a_x^2 + (g + a_z)^2)
    tau_y   = I_yy (k_theta (theta_d - theta) - k_omega omega_y)

The quad and its payload are one mass ``m_Q + m_l`` for the position loop;
the swing term accelerates the quad towards where the payload swings, which
damps the swing (the linearized pendulum ``phi_l_ddot = (m_Q + m_l) g
(theta - phi_l) / (m_Q l)`` gets the damping term ``k_swing (m_Q + m_l) /
(m_Q l) phi_l_dot``).  The swing rate comes from the estimator: with the
project's CDKF in the loop a larger ``k_swing`` (2) lets the swing grow, as the
estimate lags the truth; fed the true swing (``--estimator truth``) it damps
faster.  Unconnected, the trajectory inputs keep their start
values 0: the controller then holds hover at the origin.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

#: name, start value, meaning
PARAMETERS = (
    ("m_Q", 1.0, "quadcopter mass (kg)"),
    ("m_l", 0.5, "payload mass (kg)"),
    ("g", 9.81, "gravitational acceleration (m/s2)"),
    ("I_yy", 0.02, "quad pitch inertia (kg m2)"),
    ("kp_x", 1.0, "position gain along x (1/s2)"),
    ("kd_x", 3.0, "velocity gain along x (1/s)"),
    ("kp_z", 4.0, "altitude gain (1/s2)"),
    ("kd_z", 4.0, "vertical velocity gain (1/s)"),
    ("k_swing", 0.5, "swing-rate gain (m/s2 per rad/s)"),
    ("k_theta", 100.0, "pitch gain (1/s2)"),
    ("k_omega", 20.0, "pitch-rate gain (1/s)"),
)
MEASUREMENTS = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot")
TRAJECTORY = ("x_d", "z_d", "vx_d", "vz_d", "ax_d", "az_d")


class PdSwingController(Fmi2Slave):
    author = "quadpayload-fmi examples"
    description = "PD position control with swing damping and a PD pitch loop (plain pythonfmu)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, start, meaning in PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        start=start, description=meaning))
        for name in MEASUREMENTS + TRAJECTORY:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0))
        self.u1, self.tau_y = (self.m_Q + self.m_l) * self.g, 0.0
        self.register_variable(Real("u1", causality=Fmi2Causality.output, description="total thrust command (N)"))
        self.register_variable(Real("tau_y", causality=Fmi2Causality.output, description="pitch torque command (N m)"))

    def exit_initialization_mode(self):
        for name, rule, ok in (("m_Q", "> 0", self.m_Q > 0), ("m_l", ">= 0", self.m_l >= 0), ("g", "> 0", self.g > 0),
                               ("I_yy", "> 0", self.I_yy > 0)):
            if not (ok and math.isfinite(getattr(self, name))):
                self.refuse(f"parameter {name} must be {rule}, got {getattr(self, name)!r}")
        self.control()

    def do_step(self, current_time, step_size):
        self.control()
        return True

    def control(self):
        """The commands from the inputs at the end of the step (held by the plant over the next)."""
        for name in MEASUREMENTS + TRAJECTORY:
            if not math.isfinite(getattr(self, name)):
                self.refuse(f"input {name} must be finite, got {getattr(self, name)!r}")
        a_x = (self.ax_d + self.kp_x * (self.x_d - self.x_Q) + self.kd_x * (self.vx_d - self.vx_Q)
               - self.k_swing * self.phi_l_dot)
        a_z = self.az_d + self.kp_z * (self.z_d - self.z_Q) + self.kd_z * (self.vz_d - self.vz_Q)
        theta_d = math.atan2(a_x, self.g + a_z)
        self.u1 = (self.m_Q + self.m_l) * math.hypot(a_x, self.g + a_z)
        self.tau_y = self.I_yy * (self.k_theta * (theta_d - self.theta) - self.k_omega * self.omega_y)

    def refuse(self, message):
        """Log ``message`` as an error and raise it: the host shows the log, and
        pythonfmu turns the exception into the call's error status."""
        self.log(message, Fmi2Status.error)
        raise ValueError(message)
