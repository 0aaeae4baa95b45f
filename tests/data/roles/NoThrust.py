"""A controller that does not fit the controller's role: its thrust output is
named ``thrust`` (not ``u1``) and it has no ``omega_y`` input.  Instantiating
it writes the file named by the environment variable ROLES_MARKER, so a test
can tell that a refused swap was never instantiated."""
import os

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

INPUTS = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "phi_l", "phi_l_dot")


class NoThrust(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        marker = os.environ.get("ROLES_MARKER")
        if marker:
            with open(marker, "w") as f:
                f.write("instantiated\n")
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.thrust, self.tau_y = 14.7, 0.0
        for name in ("thrust", "tau_y"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
