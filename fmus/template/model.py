"""The template of a component's pure model: a first-order lag.

Copy this folder to start a new component.  The pure model is plain Python,
importable and testable without FMI (it must import nothing beyond numpy and
the standard library at FMU run time), and has three parts:

- ``PARAMETERS``: every parameter, declared once (name, default, unit, bound,
  meaning).  The model checks its arguments against it; the FMU adapter turns
  the same table into FMI variables, so a bound is written in one place.
- ``start(t, inputs)``: called once at the end of initialization, with the
  inputs' values at the start time; returns the outputs at that time.
- ``step(t, dt, inputs)``: advance from ``t`` to ``t + dt`` with the inputs
  held over the step (zero-order hold, as the master holds them); returns
  the outputs at ``t + dt``.  Bad values raise :class:`ModelInputError` with a
  message that names the quantity and its value.

The example: ``tau y_dot = u - y``, discretized exactly for a held input,
``y(t + dt) = u + (y(t) - u) exp(-dt / tau)``.
"""
import math

from ..checks import Parameter, check_parameters, require_finite

PARAMETERS = (
    Parameter("tau", 0.5, "s", "time constant of the lag", "> 0"),
    Parameter("y_0", 0.0, "m", "initial output"),
)


class FirstOrderLag:
    def __init__(self, **parameters):
        p = check_parameters(PARAMETERS, parameters)
        self.tau, self.y = p["tau"], float(p["y_0"])

    def start(self, t, u):
        require_finite("u", u)
        return self.y

    def step(self, t, dt, u):
        require_finite("u", u)
        self.y = u + (self.y - u) * math.exp(-dt / self.tau)
        return self.y
