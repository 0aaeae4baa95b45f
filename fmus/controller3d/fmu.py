"""pythonfmu adapter of the spatial payload controller."""
from ..cable import hover_thrust
from ..fmi_slave import ComponentSlave, Port, parameter_ports
from . import model
from .model import DEFAULTS, INPUT_NAMES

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

PORTS = parameter_ports(model.PARAMETERS) + tuple(
    Port(name, "input", 0.0, *_INPUTS[name]) for name in INPUT_NAMES
) + (
    Port("u1", "output", hover_thrust(DEFAULTS["m_Q"], DEFAULTS["m_l"], DEFAULTS["g"]), "N", "total thrust command",
         depends_on=()),
    Port("tau_x", "output", 0.0, "N.m", "roll torque command, body frame", depends_on=()),
    Port("tau_y", "output", 0.0, "N.m", "pitch torque command, body frame", depends_on=()),
    Port("tau_z", "output", 0.0, "N.m", "yaw torque command, body frame", depends_on=()),
    Port("theta_d", "output", 0.0, "rad", "desired pitch (tilt bounded by theta_max)", depends_on=()),
    Port("phi_d", "output", 0.0, "rad", "desired roll (tilt bounded by theta_max)", depends_on=()),
    Port("x_d", "output", 0.0, "m", "shaped commanded position along x", depends_on=()),
    Port("y_d", "output", 0.0, "m", "shaped commanded position along y", depends_on=()),
    Port("z_d", "output", 0.0, "m", "shaped commanded altitude", depends_on=()),
)


class PayloadController3D(ComponentSlave):
    description = "Passivity-based 3D position and swing control with backstepping roll, pitch and yaw loops"
    PORTS = PORTS

    def start(self):
        self.controller = model.PayloadController3D(**{p.name: getattr(self, p.name) for p in model.PARAMETERS})
        self._publish(self.controller.start(self.start_time, self._measurements()), self.start_time)

    def step(self, t, dt):
        t_end = t + dt
        self._publish(self.controller.control(t_end, self._measurements()), t_end)

    def _measurements(self):
        return tuple(getattr(self, name) for name in INPUT_NAMES)

    def _publish(self, outputs, t):
        self.u1, self.tau_x, self.tau_y, self.tau_z, self.theta_d, self.phi_d = outputs
        reference = self.controller.reference(t)
        self.x_d, self.y_d, self.z_d = reference[0], reference[3], reference[6]
