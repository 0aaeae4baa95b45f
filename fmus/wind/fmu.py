"""pythonfmu adapter of the wind field: mean wind plus Dryden turbulence."""
from pythonfmu.enums import Fmi2Status

from ..fmi_slave import ComponentSlave, Port
from . import model

PORTS = (
    Port("mean_speed", "parameter", 0.0, "m/s", "mean wind speed", min=0.0),
    Port("mean_direction", "parameter", 0.0, "rad",
         "direction the mean wind blows toward, from +x in the horizontal plane (pi: toward -x)"),
    Port("airspeed", "parameter", 5.0, "m/s",
         "speed V of the vehicle through the frozen turbulence (relative to the mean wind): omega = V Omega",
         min=0.0),
    Port("turbulence_level", "parameter", 0, None, "0 none, 1 light, 2 moderate, 3 severe (MIL-F-8785C low altitude)",
         type="Integer", min=0),
    Port("altitude", "parameter", 10.0, "m", "altitude of the low-altitude Dryden scales and intensities, 3.048 to 304.8 m",
         min=0.0),
    Port("custom_turbulence", "parameter", False, None,
         "true: use sigma_u, sigma_v, sigma_w, L_u, L_v, L_w as given instead of altitude and level", type="Boolean"),
    Port("sigma_u", "parameter", 0.0, "m/s", "custom: longitudinal (along the mean wind) turbulence intensity", min=0.0),
    Port("sigma_v", "parameter", 0.0, "m/s", "custom: lateral turbulence intensity", min=0.0),
    Port("sigma_w", "parameter", 0.0, "m/s", "custom: vertical turbulence intensity", min=0.0),
    Port("L_u", "parameter", 200.0, "m", "custom: longitudinal scale length", min=0.0),
    Port("L_v", "parameter", 200.0, "m", "custom: lateral scale length", min=0.0),
    Port("L_w", "parameter", 50.0, "m", "custom: vertical scale length", min=0.0),
    Port("noise_seed", "parameter", 0, None, "seed of the turbulence's white noise", type="Integer", min=0),
    Port("wind_x", "output", 0.0, "m/s", "wind velocity along x", depends_on=()),
    Port("wind_y", "output", 0.0, "m/s", "wind velocity along y", depends_on=()),
    Port("wind_z", "output", 0.0, "m/s", "wind velocity along z (up)", depends_on=()),
)


class WindField(ComponentSlave):
    description = "Wind: mean wind plus Dryden turbulence (MIL-F-8785C), exactly discretized, seeded"
    PORTS = PORTS

    def start(self):
        self.field = model.WindField(
            mean_speed=self.mean_speed, mean_direction=self.mean_direction, airspeed=self.airspeed,
            turbulence_level=self.turbulence_level, altitude=self.altitude,
            custom_turbulence=bool(self.custom_turbulence), sigma_u=self.sigma_u, sigma_v=self.sigma_v,
            sigma_w=self.sigma_w, L_u=self.L_u, L_v=self.L_v, L_w=self.L_w, noise_seed=self.noise_seed)
        (s_u, s_v, s_w), (L_u, L_v, L_w) = self.field.intensities, self.field.scale_lengths
        self.log(f"Dryden turbulence: sigma_u, sigma_v, sigma_w = {s_u:.4g}, {s_v:.4g}, {s_w:.4g} m/s; "
                 f"L_u, L_v, L_w = {L_u:.4g}, {L_v:.4g}, {L_w:.4g} m", Fmi2Status.ok)
        self.wind_x, self.wind_y, self.wind_z = self.field.start()

    def step(self, t, dt):
        self.wind_x, self.wind_y, self.wind_z = self.field.advance(dt)
