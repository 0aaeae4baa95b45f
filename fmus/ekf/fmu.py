"""pythonfmu adapter of the thrust-driven swing EKF (the CDKF's outputs, plus theta and u1 in)."""
from .. import swing_kalman
from ..cable import MASS_PARAMETERS, hover_thrust
from ..fmi_slave import ComponentSlave, Port, parameter_ports
from . import model

#: the thrust held before the first command: the plant's hover at its default masses
_HOVER_THRUST = hover_thrust(*(p.default for p in MASS_PARAMETERS if p.name in ("m_Q", "m_l", "g")))

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
    Port("theta", "input", 0.0, "rad", "quad pitch (from the plant)"),
    Port("u1", "input", _HOVER_THRUST, "N", "thrust command held over the step (from the controller)"),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in
          swing_kalman.outputs("swing acceleration of the filter model, -k u1 sin(phi_l_hat - theta)"))
OUTPUTS = tuple(p.name for p in PORTS if p.causality == "output")


class CableAngleEKF(ComponentSlave):
    description = "Extended Kalman filter of the payload swing, driven by the thrust and the pitch"
    PORTS = PORTS

    def start(self):
        self.filter = model.CableAngleEKF(**{p.name: getattr(self, p.name) for p in model.PARAMETERS})
        self.filter.start(self.start_time, self.phi_l_meas, self.theta, self.u1)
        self._publish()

    def step(self, t, dt):
        self.filter.advance(t, dt, self.phi_l_meas, self.theta, self.u1)
        self._publish()

    def _publish(self):
        for name, value in zip(OUTPUTS, swing_kalman.output_values(self.filter)):
            setattr(self, name, value)
