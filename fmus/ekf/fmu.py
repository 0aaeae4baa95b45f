"""pythonfmu adapter of the thrust-driven swing EKF (the CDKF's outputs, plus theta and u1 in)."""
from ..fmi_slave import ComponentSlave, Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
    Port("theta", "input", 0.0, "rad", "quad pitch (from the plant)"),
    Port("u1", "input", 14.715, "N", "thrust command held over the step (from the controller)"),
    Port("phi_l_hat", "output", 0.0, "rad", "estimated swing angle", depends_on=()),
    Port("phi_l_dot_hat", "output", 0.0, "rad/s", "estimated swing rate", depends_on=()),
    Port("phi_l_ddot_hat", "output", 0.0, "rad/s2",
         "swing acceleration of the filter model, -k u1 sin(phi_l_hat - theta)", depends_on=()),
    Port("P_phi_l", "output", 0.0, "rad2", "posterior variance of the swing angle", depends_on=()),
    Port("P_phi_l_dot", "output", 0.0, "rad2/s2", "posterior variance of the swing rate", depends_on=()),
)


class CableAngleEKF(ComponentSlave):
    description = "Extended Kalman filter of the payload swing, driven by the thrust and the pitch"
    PORTS = PORTS

    def start(self):
        self.filter = model.CableAngleEKF(**{p.name: getattr(self, p.name) for p in model.PARAMETERS})
        self.filter.start(self.start_time, self.phi_l_meas, self.theta, self.u1)
        self._publish()

    def step(self, t, dt):
        self.filter.advance(t, dt, self.phi_l_meas, self.theta, self.u1)
        self._publish()

    def _publish(self):
        f = self.filter
        self.phi_l_hat, self.phi_l_dot_hat = f.m0, f.m1
        self.phi_l_ddot_hat = f.phi_l_ddot_hat
        self.P_phi_l, self.P_phi_l_dot = f.P00, f.P11
