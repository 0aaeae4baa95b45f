"""pythonfmu adapter of the payload controller."""
from ..fmi_slave import ComponentSlave, Port
from . import model
from .model import DEFAULTS, INPUT_NAMES

_PARAMETERS = (
    ("m_Q", "kg", "quadcopter mass assumed by the controller"),
    ("m_l", "kg", "payload mass assumed by the controller"),
    ("l", "m", "cable length assumed by the controller"),
    ("g", "m/s2", "gravitational acceleration"),
    ("I_yy", "kg.m2", "pitch inertia assumed by the controller"),
    ("I_l", "kg.m2", "payload inertia assumed by the controller"),
    ("kp_x", "1/s2", "position gain along x"),
    ("kd_x", "1/s", "velocity gain along x"),
    ("kp_z", "1/s2", "altitude gain"),
    ("kd_z", "1/s", "vertical velocity gain"),
    ("k_swing", "m", "swing-damping gain (0 gives the paper's literal PD law)"),
    ("lambda_theta", "1/s", "decay rate of the pitch error"),
    ("lambda_omega", "1/s", "decay rate of the pitch-rate error"),
    ("omega_cmd", "rad/s", "bandwidth of the pitch command filter"),
    ("theta_max", "rad", "bound on the desired pitch"),
    ("x_ref", "m", "commanded hover position along x (start of the cruise)"),
    ("z_ref", "m", "commanded altitude"),
    ("vx_cruise", "m/s", "cruise speed along x from t = 0 until t_hover (0: hover)"),
    ("t_hover", "s", "time at which the cruise ends and the quad is commanded to hover"),
    ("omega_ref", "rad/s", "bandwidth of the third-order shaping of the commanded trajectory"),
)
_POSITIVE = {"m_Q", "m_l", "l", "g", "I_yy", "I_l", "kp_x", "kd_x", "kp_z", "kd_z", "k_swing",
             "lambda_theta", "lambda_omega", "omega_cmd", "theta_max", "t_hover", "omega_ref"}
_INPUT_UNITS = ("m", "m", "m/s", "m/s", "rad", "rad/s", "rad", "rad/s")
_INPUT_MEANING = ("quad position along x", "quad altitude", "quad velocity along x",
                  "quad vertical velocity", "quad pitch", "quad pitch rate",
                  "swing angle (estimated or true)", "swing rate (estimated or true)")

PORTS = tuple(
    Port(name, "parameter", float(DEFAULTS[name]), unit, meaning, min=0.0 if name in _POSITIVE else None)
    for name, unit, meaning in _PARAMETERS
) + tuple(
    Port(name, "input", 0.0, unit, meaning) for name, unit, meaning in zip(INPUT_NAMES, _INPUT_UNITS, _INPUT_MEANING)
) + (
    Port("u1", "output", (DEFAULTS["m_Q"] + DEFAULTS["m_l"]) * DEFAULTS["g"], "N", "total thrust command", depends_on=()),
    Port("tau_y", "output", 0.0, "N.m", "pitch torque command", depends_on=()),
    Port("theta_d", "output", 0.0, "rad", "desired pitch (bounded by theta_max)", depends_on=()),
    Port("x_d", "output", 0.0, "m", "shaped commanded position along x", depends_on=()),
    Port("z_d", "output", 0.0, "m", "shaped commanded altitude", depends_on=()),
)


class PayloadController(ComponentSlave):
    description = "Passivity-based position and swing control with a backstepping pitch loop"
    PORTS = PORTS

    def start(self):
        self.controller = model.PayloadController(**{name: getattr(self, name) for name, _, _ in _PARAMETERS})
        self._publish(self.controller.start(self.start_time, self._measurements()), self.start_time)

    def step(self, t, dt):
        t_end = t + dt
        self._publish(self.controller.control(t_end, self._measurements()), t_end)

    def _measurements(self):
        return (self.x_Q, self.z_Q, self.vx_Q, self.vz_Q, self.theta, self.omega_y, self.phi_l, self.phi_l_dot)

    def _publish(self, outputs, t):
        self.u1, self.tau_y, self.theta_d = outputs
        reference = self.controller.reference_now  # evaluated at t by the control law
        self.x_d, self.z_d = reference[0], reference[3]
