"""The swing-angle CDKF as a component (:mod:`fmus.component`)."""
from .. import swing_kalman
from ..component import FilterComponent
from ..ports import Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in
          swing_kalman.outputs("swing acceleration of the filter model, -(g/l) phi_l_hat"))


class CableAngleCDKF(FilterComponent):
    description = "Continuous-discrete Kalman filter of the payload swing angle and rate"
    PORTS = PORTS
    MODEL = model.CableAngleCDKF
    FILTER_INPUTS = ("phi_l_meas",)
    output_values = staticmethod(swing_kalman.output_values)
