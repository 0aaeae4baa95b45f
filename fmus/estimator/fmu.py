"""pythonfmu adapter of the swing-angle CDKF."""
from .. import swing_kalman
from ..fmi_slave import ComponentSlave, Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in
          swing_kalman.outputs("swing acceleration of the filter model, -(g/l) phi_l_hat"))
OUTPUTS = tuple(p.name for p in PORTS if p.causality == "output")


class CableAngleCDKF(ComponentSlave):
    description = "Continuous-discrete Kalman filter of the payload swing angle and rate"
    PORTS = PORTS

    def start(self):
        self.filter = model.CableAngleCDKF(**{p.name: getattr(self, p.name) for p in model.PARAMETERS})
        self.filter.start(self.start_time, self.phi_l_meas)
        self._publish()

    def step(self, t, dt):
        self.filter.advance(t, dt, self.phi_l_meas)
        self._publish()

    def _publish(self):
        for name, value in zip(OUTPUTS, swing_kalman.output_values(self.filter)):
            setattr(self, name, value)
