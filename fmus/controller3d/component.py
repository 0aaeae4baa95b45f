"""The spatial payload controller as a component (:mod:`fmus.component`)."""
from ..cable import hover_thrust
from ..component import Component
from ..ports import Port, parameter_ports
from .. import controls
from . import model
from .model import DEFAULTS, INPUT_NAMES
from ..fmu_state import Bool, Float, Floats, Maybe
from ..trajectories import COMMAND_SIGNALS_3D

_INPUTS = dict(
    x_Q=("m", "quad position along x"),
    y_Q=("m", "quad position along y"),
    z_Q=("m", "quad altitude (z up)"),
    vx_Q=("m/s", "quad velocity along x"),
    vy_Q=("m/s", "quad velocity along y"),
    vz_Q=("m/s", "quad vertical velocity"),
    phi=("rad", "quad roll (Z-Y-X Euler angles)"),
    theta=("rad", "quad pitch"),
    psi=("rad", "quad yaw"),
    phi_dot=("rad/s", "roll-angle rate"),
    theta_dot=("rad/s", "pitch-angle rate"),
    psi_dot=("rad/s", "yaw-angle rate"),
    phi_l=("rad", "longitudinal swing angle, about y (estimated or true)"),
    phi_l_dot=("rad/s", "longitudinal swing rate (estimated or true)"),
    theta_l=("rad", "lateral swing angle, about x (estimated or true)"),
    theta_l_dot=("rad/s", "lateral swing rate (estimated or true)"),
)

#: the commanded trajectory's inputs, in the order the control law takes them (fmus/trajectory3d/)
REFERENCE_INPUTS = COMMAND_SIGNALS_3D
REFERENCE_NAMES = tuple(name for name, _, _ in REFERENCE_INPUTS)
#: the commanded trajectory's parameters are the trajectory component's, not the controller FMU's
_TRAJECTORY_PARAMETERS = {p.name for p in controls.TRAJECTORY} | {"y_ref", "psi_ref"}

PORTS = parameter_ports([p for p in model.PARAMETERS if p.name not in _TRAJECTORY_PARAMETERS]) + tuple(
    Port(name, "input", 0.0, *_INPUTS[name]) for name in INPUT_NAMES
) + tuple(Port(name, "input", 0.0, unit, meaning) for name, unit, meaning in REFERENCE_INPUTS) + (
    Port("u1", "output", hover_thrust(DEFAULTS["m_Q"], DEFAULTS["m_l"], DEFAULTS["g"]), "N", "total thrust command",
         depends_on=()),
    Port("tau_x", "output", 0.0, "N.m", "roll torque command, body frame", depends_on=()),
    Port("tau_y", "output", 0.0, "N.m", "pitch torque command, body frame", depends_on=()),
    Port("tau_z", "output", 0.0, "N.m", "yaw torque command, body frame", depends_on=()),
    Port("theta_d", "output", 0.0, "rad", "desired pitch (tilt bounded by theta_max)", depends_on=()),
    Port("phi_d", "output", 0.0, "rad", "desired roll (tilt bounded by theta_max)", depends_on=()),
)


class PayloadController3D(Component):
    description = "Passivity-based 3D position and swing control with backstepping roll, pitch and yaw loops"
    PORTS = PORTS
    #: the control law (a prototype of another law with its interface can take its place)
    MODEL = model.PayloadController3D
    #: The FMU state (fmus/fmu_state.py): the reference set at the start, the
    #: attitude command filters, the estimates of mass, disturbance and
    #: trail, and what the last control computed.
    STATE = (Floats("controller.reference.start", 3), Floats("controller.reference.delta", 3),
             Float("controller.reference.t0", time=True), Maybe(Float("controller.t", time=True)),
             Floats("controller.eta_c", 3, list), Floats("controller.eta_c_dot", 3, list),
             Floats("controller.eta_d", 3, list), *(Floats(f"controller.{n}", 3) for n in ("u", "F", "eta_ddot_des",
                                                                                          "_swing", "_b3")),
             *(Float(f"controller.{n}") for n in ("_u1", "_b3z", "_swing_z", "_M")), Bool("controller._saturated"),
             Float("controller.mass.M_hat"), Maybe(Float("controller.mass._vz")),
             Maybe(Float("controller.mass._dt")), Maybe(Float("controller.mass._gain")),
             Floats("controller.disturbance.d_hat", 3, list), Maybe(Floats("controller.disturbance._v", 3)),
             Maybe(Float("controller.disturbance._dt")), Maybe(Float("controller.disturbance._gain")),
             Floats("controller.trail.value", 4, list), Maybe(Float("controller.trail._dt")),
             Maybe(Float("controller.trail._gain")))

    def __init__(self, **parameters):
        self.controller = self.MODEL(**parameters)

    def start(self, t, inputs):
        return self._outputs(self.controller.start(t, tuple(inputs[name] for name in INPUT_NAMES),
                                                   tuple(inputs[name] for name in REFERENCE_NAMES)))

    def step(self, t, dt, inputs):
        return self._outputs(self.controller.control(t + dt, tuple(inputs[name] for name in INPUT_NAMES),
                                                     tuple(inputs[name] for name in REFERENCE_NAMES)))

    @staticmethod
    def _outputs(commands):
        u1, tau_x, tau_y, tau_z, theta_d, phi_d = commands
        return {"u1": u1, "tau_x": tau_x, "tau_y": tau_y, "tau_z": tau_z, "theta_d": theta_d, "phi_d": phi_d}
