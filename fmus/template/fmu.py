"""The template of a thin pythonfmu adapter (see ``fmus/fmi_slave.py``).

An adapter only maps FMI variables to the pure model:

- ``PORTS``: the parameters (from the model's ``PARAMETERS``), then the
  inputs and outputs as :class:`~fmus.fmi_slave.Port` (name, causality,
  start, SI unit, meaning; outputs ``depends_on=()`` because they change only
  in a step, never when an input is set).
- ``start()``: build the model from the parameters and publish the initial
  outputs.  ``step(t, dt)``: advance the model and publish.  Neither catches
  :class:`~fmus.checks.ModelInputError`: ``ComponentSlave`` turns it into an
  fmi2Error with the message in the log.

Registering a component with the build is one line in ``build_fmus.py``'s
``COMPONENTS`` (folder -> model identifier, package name); a system uses it by
naming its FMU file in ``cosim/system.py`` (an instance, or a variant of one).
"""
from ..fmi_slave import ComponentSlave, Port, parameter_ports
from . import model

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("u", "input", 0.0, "m", "input of the lag (a position, say: every Real carries an SI unit)"),
    Port("y", "output", 0.0, "m", "output of the lag", depends_on=()),
)


class FirstOrderLag(ComponentSlave):
    description = "First-order lag: the template of a component"
    PORTS = PORTS

    def start(self):
        self.model = model.FirstOrderLag(**{p.name: getattr(self, p.name) for p in model.PARAMETERS})
        self.y = self.model.start(self.start_time, self.u)

    def step(self, t, dt):
        self.y = self.model.step(t, dt, self.u)
