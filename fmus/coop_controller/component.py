"""One vehicle's cooperative controller as a component (:mod:`fmus.component`):
:mod:`fmus.coop_controller.model` over named ports.  One FMU for every
vehicle: the cooperative system runs N instances of it, each wired to its
vehicle's outputs of the plant and the allocation's commands for it."""
from ..component import Component
from ..ports import Port, parameter_ports
from .model import INPUT_NAMES, OUTPUT_NAMES, PARAMETERS, CoopVehicleController

_INPUTS = (
    ("x_Q", "m", "quad position along x"), ("y_Q", "m", "quad position along y"), ("z_Q", "m", "quad altitude"),
    ("vx_Q", "m/s", "quad velocity along x"), ("vy_Q", "m/s", "quad velocity along y"),
    ("vz_Q", "m/s", "quad vertical velocity"),
    ("phi", "rad", "roll (Z-Y-X Euler angles)"), ("theta", "rad", "pitch"), ("psi", "rad", "yaw"),
    ("omega_x", "rad/s", "body roll rate"), ("omega_y", "rad/s", "body pitch rate"),
    ("omega_z", "rad/s", "body yaw rate"),
    ("x_d", "m", "commanded quad position along x (the allocation's)"), ("y_d", "m", "commanded quad position along y"),
    ("z_d", "m", "commanded quad altitude"),
    ("vx_d", "m/s", "commanded quad velocity along x"), ("vy_d", "m/s", "commanded quad velocity along y"),
    ("vz_d", "m/s", "commanded quad vertical velocity"),
    ("ax_d", "m/s2", "feedforward acceleration along x (the payload's commanded)"),
    ("ay_d", "m/s2", "feedforward acceleration along y"), ("az_d", "m/s2", "feedforward vertical acceleration"),
    ("mu_x", "N", "commanded force of the cable on the payload, x"), ("mu_y", "N", "commanded cable force, y"),
    ("mu_z", "N", "commanded cable force, z"),
)
assert tuple(name for name, _, _ in _INPUTS) == INPUT_NAMES
_OUTPUTS = (("u1", "N", "total thrust along the body z axis"), ("tau_x", "N.m", "roll torque, body frame"),
            ("tau_y", "N.m", "pitch torque, body frame"), ("tau_z", "N.m", "yaw torque, body frame"),
            *((f"f_{j}", "N", f"thrust of rotor {j} that gives u1 and the torques (+ configuration; not clipped)")
              for j in range(1, 5)))
assert tuple(name for name, _, _ in _OUTPUTS) == OUTPUT_NAMES

PORTS = parameter_ports(PARAMETERS) + tuple(Port(n, "input", 0.0, u, d) for n, u, d in _INPUTS) + tuple(
    Port(n, "output", 0.0, u, d, depends_on=()) for n, u, d in _OUTPUTS)


class CoopController(Component):
    description = "One vehicle's controller in cooperative transport: cable force, cable direction, geometric attitude"
    PORTS = PORTS
    #: The FMU state (fmus/fmu_state.py): none; the commands are a function
    #: of the parameters and the inputs alone.
    STATE = ()

    def __init__(self, **parameters):
        self.model = CoopVehicleController(**parameters)

    def start(self, t, inputs):
        return dict(zip(OUTPUT_NAMES, self.model.outputs(inputs)))

    def step(self, t, dt, inputs):
        return dict(zip(OUTPUT_NAMES, self.model.outputs(inputs)))
