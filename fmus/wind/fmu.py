"""pythonfmu adapter of the wind field: mean wind plus Dryden turbulence."""
from pythonfmu.enums import Fmi2Status

from ..fmi_slave import STEP_SIZE, ComponentSlave, Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("wind_x", "output", 0.0, "m/s", "wind velocity along x", depends_on=()),
    Port("wind_y", "output", 0.0, "m/s", "wind velocity along y", depends_on=()),
    Port("wind_z", "output", 0.0, "m/s", "wind velocity along z (up)", depends_on=()),
)


class WindField(ComponentSlave):
    description = "Wind: mean wind plus Dryden turbulence (MIL-F-8785C), exactly discretized, seeded"
    PORTS = PORTS

    def start(self):
        self.field = model.WindField(dt=STEP_SIZE, **{p.name: getattr(self, p.name) for p in model.PARAMETERS})
        (s_u, s_v, s_w), (L_u, L_v, L_w) = self.field.intensities, self.field.scale_lengths
        self.log(f"Dryden turbulence: sigma_u, sigma_v, sigma_w = {s_u:.4g}, {s_v:.4g}, {s_w:.4g} m/s; "
                 f"L_u, L_v, L_w = {L_u:.4g}, {L_v:.4g}, {L_w:.4g} m", Fmi2Status.ok)
        self.wind_x, self.wind_y, self.wind_z = self.field.start()

    def step(self, t, dt):
        self.wind_x, self.wind_y, self.wind_z = self.field.advance(dt)
