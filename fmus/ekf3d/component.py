"""The spatial swing EKF as a component (:mod:`fmus.component`): both angles from both
measurements, the thrust and the attitude."""
from .. import swing_kalman
from ..cable import MASS_PARAMETERS, hover_thrust
from ..component import FilterComponent
from ..ports import Port, parameter_ports
from . import model
from ..fmu_state import Float, Floats, Maybe

#: the thrust held before the first command: the plant's hover at its default masses
_HOVER_THRUST = hover_thrust(*(p.default for p in MASS_PARAMETERS if p.name in ("m_Q", "m_l", "g")))

_INPUTS = (("phi_l_meas", "rad", "measured longitudinal swing angle"),
           ("theta_l_meas", "rad", "measured lateral swing angle"),
           ("u1", "N", "thrust command held over the step (from the controller)"),
           ("phi", "rad", "quad roll"), ("theta", "rad", "quad pitch"), ("psi", "rad", "quad yaw"))
_AXES = tuple(swing_kalman.axis_outputs(angle, swing) for angle, swing in model.SWING_AXES)
#: both axes' estimates, then their variances, then their accelerations
_OUTPUTS = tuple(axis[kind] for kinds in (("angle", "rate"), ("variance", "rate_variance"), ("acceleration",))
                 for axis in _AXES for kind in kinds)

PORTS = parameter_ports(model.PARAMETERS) + tuple(
    Port(name, "input", _HOVER_THRUST if name == "u1" else 0.0, unit, meaning) for name, unit, meaning in _INPUTS
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in _OUTPUTS)


class CableAngleEKF3D(FilterComponent):
    description = "Extended Kalman filter of both payload swing angles, driven by the thrust and the attitude"
    PORTS = PORTS
    MODEL = model.CableAngleEKF3D
    #: The FMU state (fmus/fmu_state.py): the estimate, its covariance, the
    #: held inputs and the noise cached for the last step size.
    STATE = (Floats("filter.x", 4, list), Floats("filter.P", (4, 4), list), Floats("filter.attitude", 3),
             Float("filter.u1"), Float("filter.k"), Maybe(Float("filter._dt")), Maybe(Floats("filter._Q", (4, 4), list)))
    FILTER_INPUTS = model.INPUT_NAMES

    @staticmethod
    def output_values(f):
        return f.estimates + f.variances + f.accelerations
