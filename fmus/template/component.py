"""The template of a component (:mod:`fmus.component`): the lag of ``model.py`` over named ports.

- ``PORTS``: the parameters (from the model's ``PARAMETERS``), then the
  inputs and outputs as :class:`~fmus.ports.Port` (name, causality, start,
  SI unit, meaning; outputs ``depends_on=()`` because they change only in a
  step, never when an input is set).
- ``__init__(**parameters)``: build the model; ``start(t, inputs)`` and
  ``step(t, dt, inputs)`` return every output by name.  None of them catches
  :class:`~fmus.checks.ModelInputError`: whoever runs the component (the FMU
  adapter, the runner) reports it with its message.
- ``STATE``: the FMU state (:mod:`fmus.fmu_state`): every value that stepping
  changes and that building from the parameters and ``start`` do not make.
"""
from ..component import Component
from ..fmu_state import Float
from ..ports import Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("u", "input", 0.0, "m", "input of the lag (a position, say: every Real carries an SI unit)"),
    Port("y", "output", 0.0, "m", "output of the lag", depends_on=()),
)


class FirstOrderLag(Component):
    description = "First-order lag: the template of a component"
    PORTS = PORTS
    STATE = (Float("model.y"),)

    def __init__(self, **parameters):
        self.model = model.FirstOrderLag(**parameters)

    def start(self, t, inputs):
        return {"y": self.model.start(t, inputs["u"])}

    def step(self, t, dt, inputs):
        return {"y": self.model.step(t, dt, inputs["u"])}
