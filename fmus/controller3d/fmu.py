"""pythonfmu adapter of the spatial payload controller."""
from ..fmi_slave import ComponentSlave, Port
from . import model
from .model import DEFAULTS, INPUT_NAMES

_PARAMETERS = (
    ("m_Q", "kg", "quadcopter mass assumed by the controller"),
    ("m_l", "kg", "payload mass assumed by the controller"),
    ("l", "m", "cable length assumed by the controller"),
    ("g", "m/s2", "gravitational acceleration"),
    ("I_xx", "kg.m2", "roll inertia assumed by the controller"),
    ("I_yy", "kg.m2", "pitch inertia assumed by the controller"),
    ("I_zz", "kg.m2", "yaw inertia assumed by the controller"),
    ("I_l", "kg.m2", "payload inertia assumed by the controller"),
    ("kp_x", "1/s2", "position gain along x"),
    ("kd_x", "1/s", "velocity gain along x"),
    ("kp_y", "1/s2", "position gain along y"),
    ("kd_y", "1/s", "velocity gain along y"),
    ("kp_z", "1/s2", "altitude gain"),
    ("kd_z", "1/s", "vertical velocity gain"),
    ("k_swing", "m", "swing-damping gain, both swing angles (0 gives the paper's literal PD law)"),
    ("lambda_theta", "1/s", "decay rate of the roll and pitch errors"),
    ("lambda_omega", "1/s", "decay rate of the roll-rate and pitch-rate errors"),
    ("lambda_psi", "1/s", "decay rate of the yaw error"),
    ("lambda_psi_dot", "1/s", "decay rate of the yaw-rate error"),
    ("omega_cmd", "rad/s", "bandwidth of the roll, pitch and yaw command filters"),
    ("theta_max", "rad", "bound on the desired tilt (angle of the thrust axis from vertical)"),
    ("x_ref", "m", "commanded hover position along x (start of the cruise)"),
    ("y_ref", "m", "commanded position along y"),
    ("z_ref", "m", "commanded altitude"),
    ("psi_ref", "rad", "commanded yaw"),
    ("vx_cruise", "m/s", "cruise speed along x from t = 0 until t_hover (0: hover)"),
    ("t_hover", "s", "time at which the cruise ends and the quad is commanded to hover"),
    ("omega_ref", "rad/s", "bandwidth of the third-order shaping of the commanded trajectory"),
)
_POSITIVE = {"m_Q", "m_l", "l", "g", "I_xx", "I_yy", "I_zz", "I_l", "kp_x", "kd_x", "kp_y", "kd_y",
             "kp_z", "kd_z", "k_swing", "lambda_theta", "lambda_omega", "lambda_psi", "lambda_psi_dot",
             "omega_cmd", "theta_max", "t_hover", "omega_ref"}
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

PORTS = tuple(
    Port(name, "parameter", float(DEFAULTS[name]), unit, meaning, min=0.0 if name in _POSITIVE else None)
    for name, unit, meaning in _PARAMETERS
) + tuple(
    Port(name, "input", 0.0, *_INPUTS[name]) for name in INPUT_NAMES
) + (
    Port("u1", "output", (DEFAULTS["m_Q"] + DEFAULTS["m_l"]) * DEFAULTS["g"], "N", "total thrust command",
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
        self.controller = model.PayloadController3D(**{name: getattr(self, name) for name, _, _ in _PARAMETERS})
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
