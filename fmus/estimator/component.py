"""The swing-angle CDKF as a component (:mod:`fmus.component`)."""
from .. import swing_kalman
from ..component import FilterComponent
from ..ports import Port, parameter_ports
from . import model
from ..fmu_state import Float, Floats, Maybe

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in
          swing_kalman.outputs("swing acceleration of the filter model, -(g/l) phi_l_hat"))


class CableAngleCDKF(FilterComponent):
    description = "Continuous-discrete Kalman filter of the payload swing angle and rate"
    PORTS = PORTS
    MODEL = model.CableAngleCDKF
    #: The FMU state (fmus/fmu_state.py): the estimate, its covariance, the
    #: last update's time and the matrices cached for the last step size.
    STATE = (*(Float(f"filter.{n}") for n in ("m0", "m1", "P00", "P01", "P11", "innovation", "S")),
             Maybe(Float("filter._t_last_update", time=True)), Maybe(Float("filter._cached_dt")),
             Maybe(Floats("filter._Phi", (2, 2))), Maybe(Floats("filter._Qd", (2, 2))))
    FILTER_INPUTS = ("phi_l_meas",)
    output_values = staticmethod(swing_kalman.output_values)

    # FilterComponent's start and step written out for these ports: its starred call and dict(zip()) cost 3 %
    # of case 2's step over the models (callgrind)
    def start(self, t, inputs):
        f = self.filter
        f.start(t, inputs["phi_l_meas"])
        return swing_kalman.output_dict(f)

    def step(self, t, dt, inputs):
        f = self.filter
        f.advance(t, dt, inputs["phi_l_meas"])
        return swing_kalman.output_dict(f)
