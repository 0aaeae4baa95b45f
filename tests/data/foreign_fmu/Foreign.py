"""A foreign pythonfmu FMU whose modules have common names (model, dynamics, utils).

It stands for any third-party Python FMU loaded in the same process as ours.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

import dynamics
import model
import utils


class Foreign(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mark = model.MARK
        self.rate = dynamics.RATE
        self.y = utils.START
        for name in ("mark", "rate", "y"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.mark, self.rate = model.MARK, dynamics.RATE
        self.y += self.rate * step_size
        return True
