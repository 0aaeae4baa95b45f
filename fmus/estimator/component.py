"""The swing-angle CDKF as a component (:mod:`fmus.component`)."""
from .. import swing_kalman
from ..component import Component
from ..ports import Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in
          swing_kalman.outputs("swing acceleration of the filter model, -(g/l) phi_l_hat"))
OUTPUTS = tuple(p.name for p in PORTS if p.causality == "output")


class CableAngleCDKF(Component):
    description = "Continuous-discrete Kalman filter of the payload swing angle and rate"
    PORTS = PORTS

    def __init__(self, **parameters):
        self.filter = model.CableAngleCDKF(**parameters)

    def start(self, t, inputs):
        self.filter.start(t, inputs["phi_l_meas"])
        return self._outputs()

    def step(self, t, dt, inputs):
        self.filter.advance(t, dt, inputs["phi_l_meas"])
        return self._outputs()

    def _outputs(self):
        return dict(zip(OUTPUTS, swing_kalman.output_values(self.filter)))
