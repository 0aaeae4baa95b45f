"""A controller with the project's controller ports that fails at t >= 1 s:
it holds hover thrust, then outputs NaN, to test the failure path."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class NaNController(Fmi2Slave):
    INPUTS = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot",
              "x_d", "vx_d", "ax_d", "z_d", "vz_d", "az_d")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u1, self.tau_y, self.theta_d = 14.715, 0.0, 0.0
        for name in self.INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0))
        for name in ("u1", "tau_y", "theta_d"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time + step_size >= 1.0 - 1e-9:
            self.u1 = float("nan")
        return True
