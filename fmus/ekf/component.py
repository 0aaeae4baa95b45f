"""The thrust-driven swing EKF as a component (:mod:`fmus.component`): the CDKF's ports plus theta and u1."""
from .. import swing_kalman
from ..cable import MASS_PARAMETERS, hover_thrust
from ..component import FilterComponent
from ..ports import Port, parameter_ports
from . import model
from ..fmu_state import Float, Floats, Maybe

#: the thrust held before the first command: the plant's hover at its default masses
_HOVER_THRUST = hover_thrust(*(p.default for p in MASS_PARAMETERS if p.name in ("m_Q", "m_l", "g")))

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
    Port("theta", "input", 0.0, "rad", "quad pitch (from the plant)"),
    Port("u1", "input", _HOVER_THRUST, "N", "thrust command held over the step (from the controller)"),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in
          swing_kalman.outputs("swing acceleration of the filter model, -k u1 sin(phi_l_hat - theta)"))


class CableAngleEKF(FilterComponent):
    description = "Extended Kalman filter of the payload swing, driven by the thrust and the pitch"
    PORTS = PORTS
    MODEL = model.CableAngleEKF
    #: The FMU state (fmus/fmu_state.py): the estimate (swing and stiffness),
    #: its covariance, the held inputs and the noise cached for the last step size.
    STATE = (*(Float(f"filter.{n}") for n in ("m0", "m1", "kappa", "k", "P00", "P01", "P11", "P02", "P12", "P22",
                                               "innovation", "S", "theta", "u1")),
             Maybe(Float("filter._dt")), Maybe(Floats("filter._Q", 3)))
    FILTER_INPUTS = ("phi_l_meas", "theta", "u1")
    output_values = staticmethod(swing_kalman.output_values)

    # FilterComponent's start and step, written out for these ports (see fmus/estimator/component.py)
    def start(self, t, inputs):
        f = self.filter
        f.start(t, inputs["phi_l_meas"], inputs["theta"], inputs["u1"])
        return swing_kalman.output_dict(f)

    def step(self, t, dt, inputs):
        f = self.filter
        f.advance(t, dt, inputs["phi_l_meas"], inputs["theta"], inputs["u1"])
        return swing_kalman.output_dict(f)
