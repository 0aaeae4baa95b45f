"""pythonfmu adapter of the payload controller."""
from ..cable import hover_thrust
from ..fmi_slave import ComponentSlave, Port, parameter_ports
from . import model
from .model import DEFAULTS, INPUT_NAMES

_INPUT_UNITS = ("m", "m", "m/s", "m/s", "rad", "rad/s", "rad", "rad/s")
_INPUT_MEANING = ("quad position along x", "quad altitude", "quad velocity along x",
                  "quad vertical velocity", "quad pitch", "quad pitch rate",
                  "swing angle (estimated or true)", "swing rate (estimated or true)")

PORTS = parameter_ports(model.PARAMETERS) + tuple(
    Port(name, "input", 0.0, unit, meaning) for name, unit, meaning in zip(INPUT_NAMES, _INPUT_UNITS, _INPUT_MEANING)
) + (
    Port("u1", "output", hover_thrust(DEFAULTS["m_Q"], DEFAULTS["m_l"], DEFAULTS["g"]), "N", "total thrust command", depends_on=()),
    Port("tau_y", "output", 0.0, "N.m", "pitch torque command", depends_on=()),
    Port("theta_d", "output", 0.0, "rad", "desired pitch (bounded by theta_max)", depends_on=()),
    Port("x_d", "output", 0.0, "m", "shaped commanded position along x", depends_on=()),
    Port("z_d", "output", 0.0, "m", "shaped commanded altitude", depends_on=()),
)


class PayloadController(ComponentSlave):
    description = "Passivity-based position and swing control with a backstepping pitch loop"
    PORTS = PORTS

    def start(self):
        self.controller = model.PayloadController(**{p.name: getattr(self, p.name) for p in model.PARAMETERS})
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
