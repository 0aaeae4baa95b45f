"""The payload controller as a component (:mod:`fmus.component`)."""
import operator

from ..cable import hover_thrust
from ..component import Component
from ..ports import Port, parameter_ports
from .. import controls
from . import model
from .model import DEFAULTS, INPUT_NAMES
from ..fmu_state import Bool, Float, Floats, Maybe
from ..trajectories import COMMAND_SIGNALS

_INPUT_UNITS = ("m", "m", "m/s", "m/s", "rad", "rad/s", "rad", "rad/s")
_INPUT_MEANING = ("quad position along x", "quad altitude", "quad velocity along x",
                  "quad vertical velocity", "quad pitch", "quad pitch rate",
                  "swing angle (estimated or true)", "swing rate (estimated or true)")

#: the commanded trajectory's inputs, in the order the control law takes them (fmus/trajectory/)
REFERENCE_INPUTS = COMMAND_SIGNALS
REFERENCE_NAMES = tuple(name for name, _, _ in REFERENCE_INPUTS)
#: the commanded trajectory's parameters are the trajectory component's, not the controller FMU's
_TRAJECTORY_PARAMETERS = {p.name for p in controls.TRAJECTORY}

PORTS = parameter_ports([p for p in model.PARAMETERS if p.name not in _TRAJECTORY_PARAMETERS]) + tuple(
    Port(name, "input", 0.0, unit, meaning) for name, unit, meaning in zip(INPUT_NAMES, _INPUT_UNITS, _INPUT_MEANING)
) + tuple(Port(name, "input", 0.0, unit, meaning) for name, unit, meaning in REFERENCE_INPUTS) + (
    Port("u1", "output", hover_thrust(DEFAULTS["m_Q"], DEFAULTS["m_l"], DEFAULTS["g"]), "N", "total thrust command", depends_on=()),
    Port("tau_y", "output", 0.0, "N.m", "pitch torque command", depends_on=()),
    Port("theta_d", "output", 0.0, "rad", "desired pitch (bounded by theta_max)", depends_on=()),
)


#: the control law's measurement tuple and commanded trajectory from the inputs by name
_measurements = operator.itemgetter(*INPUT_NAMES)
_reference = operator.itemgetter(*REFERENCE_NAMES)


class PayloadController(Component):
    description = "Passivity-based position and swing control with a backstepping pitch loop"
    PORTS = PORTS
    #: the control law (a prototype of another law with its interface can take its place)
    MODEL = model.PayloadController
    #: The FMU state (fmus/fmu_state.py): the reference set at the start, the
    #: pitch command filter, the estimates of mass, disturbance and trail,
    #: and what the last control computed.
    STATE = (Floats("controller.reference.start", 2), Floats("controller.reference.delta", 2),
             Float("controller.reference.t0", time=True), Maybe(Float("controller.t", time=True)),
             Float("controller.theta_c"), Float("controller.theta_c_dot"),
             *(Float(f"controller.{n}") for n in ("theta_d", "_u1", "_cos_theta", "_sin_theta", "_swing_z", "_M")),
             Bool("controller._saturated"), Floats("controller._swing", 2), Floats("controller.reference_now", 6),
             Float("controller.mass.M_hat"), Maybe(Float("controller.mass._vz")),
             Maybe(Float("controller.mass._dt")), Maybe(Float("controller.mass._gain")),
             Floats("controller.disturbance.d_hat", 2, list), Maybe(Floats("controller.disturbance._v", 2)),
             Maybe(Float("controller.disturbance._dt")), Maybe(Float("controller.disturbance._gain")),
             Floats("controller.trail.value", 2, list), Maybe(Float("controller.trail._dt")),
             Maybe(Float("controller.trail._gain")))

    def __init__(self, **parameters):
        self.controller = self.MODEL(**parameters)

    def start(self, t, inputs):
        return self._outputs(self.controller.start(t, _measurements(inputs), _reference(inputs)))

    def step(self, t, dt, inputs):
        return self._outputs(self.controller.control(t + dt, _measurements(inputs), _reference(inputs)))

    @staticmethod
    def _outputs(commands):
        u1, tau_y, theta_d = commands
        return {"u1": u1, "tau_y": tau_y, "theta_d": theta_d}
