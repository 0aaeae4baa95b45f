"""pythonfmu adapter of the swing-angle CDKF."""
from ..fmi_slave import ComponentSlave, Port
from . import model

PORTS = (
    Port("g", "parameter", 9.81, "m/s2", "gravitational acceleration of the filter model", min=0.0),
    Port("l", "parameter", 0.75, "m", "cable length of the filter model", min=0.0),
    Port("q_w", "parameter", 0.25, "rad2/s3", "spectral density of the process noise on the swing acceleration (rad^2/s^4 per Hz)", min=0.0),
    Port("r_v", "parameter", 0.01, "rad2", "variance of the swing-angle measurement noise", min=0.0),
    Port("update_period", "parameter", 0.01, "s", "time between measurement updates", min=0.0),
    Port("phi_l_hat_0", "parameter", 0.0, "rad", "prior mean of the swing angle"),
    Port("phi_l_dot_hat_0", "parameter", 0.0, "rad/s", "prior mean of the swing rate"),
    Port("P_phi_l_0", "parameter", 1.0, "rad2", "prior variance of the swing angle", min=0.0),
    Port("P_phi_l_dot_0", "parameter", 1.0, "rad2/s2", "prior variance of the swing rate", min=0.0),
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
    Port("phi_l_hat", "output", 0.0, "rad", "estimated swing angle", depends_on=()),
    Port("phi_l_dot_hat", "output", 0.0, "rad/s", "estimated swing rate", depends_on=()),
    Port("phi_l_ddot_hat", "output", 0.0, "rad/s2", "swing acceleration of the filter model, -(g/l) phi_l_hat", depends_on=()),
    Port("P_phi_l", "output", 0.0, "rad2", "posterior variance of the swing angle", depends_on=()),
    Port("P_phi_l_dot", "output", 0.0, "rad2/s2", "posterior variance of the swing rate", depends_on=()),
)


class CableAngleCDKF(ComponentSlave):
    description = "Continuous-discrete Kalman filter of the payload swing angle and rate"
    PORTS = PORTS

    def start(self):
        self.filter = model.CableAngleCDKF(
            g=self.g, l=self.l, q_w=self.q_w, r_v=self.r_v, update_period=self.update_period,
            phi_l_hat_0=self.phi_l_hat_0, phi_l_dot_hat_0=self.phi_l_dot_hat_0,
            P_phi_l_0=self.P_phi_l_0, P_phi_l_dot_0=self.P_phi_l_dot_0)
        self.filter.start(self.start_time, self.phi_l_meas)
        self._publish()

    def step(self, t, dt):
        self.filter.advance(t, dt, self.phi_l_meas)
        self._publish()

    def _publish(self):
        f = self.filter
        self.phi_l_hat, self.phi_l_dot_hat = f.m0, f.m1
        self.phi_l_ddot_hat = f.phi_l_ddot_hat
        self.P_phi_l, self.P_phi_l_dot = f.P00, f.P11
