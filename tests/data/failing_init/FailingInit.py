"""An estimator-shaped FMU whose constructor fails: fmi2Instantiate returns
NULL after logging why (a missing calibration file, say)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class FailingInit(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.phi_l_meas = self.phi_l_hat = self.phi_l_dot_hat = 0.0
        for name in ("phi_l_meas",):
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0))
        for name in ("phi_l_hat", "phi_l_dot_hat"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        if kwargs.get("instance_name") != "dummyInstance":  # pythonfmu's build makes a "dummyInstance"
            raise RuntimeError("calibration file swing.cal not found in the FMU's resources")

    def do_step(self, current_time, step_size):
        return True
