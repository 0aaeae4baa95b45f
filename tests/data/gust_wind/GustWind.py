"""A user's own wind model with the wind component's outputs: a steady 5 m/s
headwind and one discrete "1 - cos" gust of 3 m/s over 2 s from t = 1 s (the
MIL-F-8785C discrete gust's shape), to show that any wind FMU can take the
wind's place."""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class GustWind(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.wind_x, self.wind_y, self.wind_z = -5.0, 0.0, 0.0
        for name in ("wind_x", "wind_y", "wind_z"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        gust = 1.5 * (1.0 - math.cos(math.pi * (t - 1.0))) if 1.0 <= t <= 3.0 else 0.0
        self.wind_x = -5.0 - gust
        return True
