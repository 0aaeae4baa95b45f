"""The planar commanded trajectory as a component (:mod:`fmus.component`)."""
from ..component import Component
from ..fmu_state import Float
from ..ports import Port, parameter_ports
from . import model
from ..trajectories import COMMAND_SIGNALS

#: (name, unit, meaning) of each output, in :data:`model.OUTPUT_NAMES` order
_OUTPUTS = COMMAND_SIGNALS

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("x_Q", "input", 0.0, "m", "quad position along x (read at the start only: where the command starts)"),
    Port("z_Q", "input", 0.0, "m", "quad altitude (read at the start only: where the command starts)"),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in _OUTPUTS)


class ReferenceTrajectory(Component):
    description = "Commanded trajectory: a shaped step and cruise (third-order critically damped filter)"
    PORTS = PORTS
    #: the start of the command (its time and the quad's position then): all it holds
    STATE = (Float("trajectory.t0", time=True), Float("trajectory.x_0"), Float("trajectory.z_0"))

    def __init__(self, **parameters):
        self.trajectory = model.ReferenceTrajectory(**parameters)

    def start(self, t, inputs):
        return dict(zip(model.OUTPUT_NAMES, self.trajectory.start(t, inputs["x_Q"], inputs["z_Q"])))

    def step(self, t, dt, inputs):
        return dict(zip(model.OUTPUT_NAMES, self.trajectory(t + dt)))
