"""The thrust-driven swing EKF as a component (:mod:`fmus.component`): the CDKF's ports plus theta and u1."""
from .. import swing_kalman
from ..cable import MASS_PARAMETERS, hover_thrust
from ..component import Component
from ..ports import Port, parameter_ports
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


class CableAngleEKF(Component):
    description = "Extended Kalman filter of the payload swing, driven by the thrust and the pitch"
    PORTS = PORTS

    def __init__(self, **parameters):
        self.filter = model.CableAngleEKF(**parameters)

    def start(self, t, inputs):
        self.filter.start(t, inputs["phi_l_meas"], inputs["theta"], inputs["u1"])
        return self._outputs()

    def step(self, t, dt, inputs):
        self.filter.advance(t, dt, inputs["phi_l_meas"], inputs["theta"], inputs["u1"])
        return self._outputs()

    def _outputs(self):
        return dict(zip(OUTPUTS, swing_kalman.output_values(self.filter)))
