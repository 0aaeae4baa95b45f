"""A controller with the project's controller ports that takes its process
down (os.abort) in its first step when its parameter ``doom`` is 31 or more,
and holds hover thrust otherwise: a run that kills its sweep worker every
time it runs."""
import os

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class AbortController(Fmi2Slave):
    INPUTS = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u1, self.tau_y, self.theta_d, self.doom = 14.715, 0.0, 0.0, 0.0
        for name in self.INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0))
        for name in ("u1", "tau_y", "theta_d"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self.register_variable(Real("doom", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        if self.doom >= 31:
            os.abort()
        return True
