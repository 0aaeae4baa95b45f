"""The spatial commanded trajectory as a component (:mod:`fmus.component`)."""
from ..component import Component
from ..fmu_state import Float
from ..ports import Port, parameter_ports
from . import model
from ..trajectories import COMMAND_SIGNALS_3D

#: (name, unit, meaning) of each output, in :data:`model.OUTPUT_NAMES` order
_OUTPUTS = COMMAND_SIGNALS_3D

PORTS = parameter_ports(model.PARAMETERS) + tuple(
    Port(name, "input", 0.0, "m", f"quad position along {axis} (read at the start only: where the command starts)")
    for name, axis in (("x_Q", "x"), ("y_Q", "y"), ("z_Q", "z"))
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in _OUTPUTS)


class ReferenceTrajectory3D(Component):
    description = "Commanded 3D trajectory and yaw: a shaped step and cruise (third-order critically damped filter)"
    PORTS = PORTS
    #: the start of the command (its time and the quad's position then): all it holds
    STATE = (Float("trajectory.t0", time=True), Float("trajectory.x_0"), Float("trajectory.y_0"), Float("trajectory.z_0"))

    def __init__(self, **parameters):
        self.trajectory = model.ReferenceTrajectory3D(**parameters)

    def start(self, t, inputs):
        values = self.trajectory.start(t, inputs["x_Q"], inputs["y_Q"], inputs["z_Q"])
        return dict(zip(model.OUTPUT_NAMES, values))

    def step(self, t, dt, inputs):
        return dict(zip(model.OUTPUT_NAMES, self.trajectory(t + dt)))
