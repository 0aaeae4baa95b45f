"""pythonfmu adapter of the swing-angle ESO (same ports as the CDKF's)."""
from ..fmi_slave import ComponentSlave, Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
    Port("phi_l_hat", "output", 0.0, "rad", "estimated swing angle", depends_on=()),
    Port("phi_l_dot_hat", "output", 0.0, "rad/s", "estimated swing rate", depends_on=()),
    Port("phi_l_ddot_hat", "output", 0.0, "rad/s2", "estimated swing acceleration, -(g/l) phi_l_hat + d_hat", depends_on=()),
    Port("d_hat", "output", 0.0, "rad/s2", "estimated total disturbance on the swing acceleration", depends_on=()),
)


class CableAngleESO(ComponentSlave):
    description = "Extended state observer of the payload swing angle, rate and disturbance"
    PORTS = PORTS

    def start(self):
        self.observer = model.CableAngleESO(**{p.name: getattr(self, p.name) for p in model.PARAMETERS})
        self.observer.start(self.start_time, self.phi_l_meas)
        self._publish()

    def step(self, t, dt):
        self.observer.advance(t, dt, self.phi_l_meas)
        self._publish()

    def _publish(self):
        o = self.observer
        self.phi_l_hat, self.phi_l_dot_hat, self.d_hat = o.x
        self.phi_l_ddot_hat = o.phi_l_ddot_hat
