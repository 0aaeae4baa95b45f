"""A trajectory from another tool: it commands the origin at rest, always.
It has the trajectory role's outputs and none of its optional inputs (the
quad's start position)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

OUTPUTS = ("x_d", "vx_d", "ax_d", "z_d", "vz_d", "az_d")


class HoldOrigin(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
