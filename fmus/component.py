"""The one contract every component keeps (its template: ``fmus/template/``).

A component is a plain Python class, importable and testable without FMI,
that is the *whole* component: everything its FMU does (sensor noise, drag,
the rotor mixer, the cable's events, command filters, estimates) and nothing
of FMI.  It declares

- ``PORTS``: its FMI variables (:class:`~fmus.ports.Port`): the parameters
  first (what the constructor takes, by name), then the inputs and outputs;
- ``description``: one line, the FMU's description;

and implements

- ``__init__(**parameters)``: every parameter port's value, by name; bad
  values raise :class:`~fmus.checks.ModelInputError` naming the value;
- ``start(t, inputs) -> outputs``: at the end of initialization, with the
  inputs' values at the start time ``t``; returns every output by name;
- ``step(t, dt, inputs) -> outputs``: from ``t`` to ``t + dt`` with the
  inputs held over the step (zero-order hold, as every master here holds
  them); returns every output at ``t + dt``.

``inputs`` and ``outputs`` are dicts keyed by port name.  Messages for the
user (a cable event, a saturation) go through :meth:`Component.note` and
:meth:`Component.warn_on_onset`; whoever runs the component (the FMU
adapter, ``cosim/runner.py``) collects them with :meth:`Component.messages`
when the attribute ``_messages`` is true (it holds the messages not yet
collected, and is an empty tuple when there are none: a test that costs one
attribute read a step).  ``REAL_INPUTS``, a class attribute made from
``PORTS``, names the Real inputs, the ones whose values are checked finite
(:func:`check_input_values`).

The FMU is built from this class by one generic adapter
(``fmus/fmi_slave.py``); the systems run over these classes without FMI by
one runner (``cosim/runner.py``).
"""
import math

from .checks import ModelInputError

INFO, WARNING = "info", "warning"

#: The communication step every component is discretized for (s).
STEP_SIZE = 0.01


class Component:
    PORTS = ()
    description = ""
    #: The FMU state (fmus/fmu_state.py): every value that stepping changes
    #: and that construction from the parameters and ``start`` do not make.
    STATE = ()
    #: The names of the Real inputs, in declaration order (from PORTS, per class).
    REAL_INPUTS = ()
    #: The messages noted and not yet collected; an instance attribute only
    #: while there are some (cosim/runner.py tests ``"_messages" in __dict__``).
    _messages = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.REAL_INPUTS = tuple(p.name for p in cls.PORTS if p.causality == "input" and p.type == "Real")

    # -- what a component implements ---------------------------------------------
    def start(self, t, inputs):
        raise NotImplementedError

    def step(self, t, dt, inputs):
        raise NotImplementedError

    # -- messages ------------------------------------------------------------------
    def note(self, text, level=INFO):
        """Keep ``text`` (at ``level``, INFO or WARNING) for :meth:`messages`."""
        if not self._messages:
            self._messages = []
        self._messages.append((level, text))

    def warn_on_onset(self, key, active, text):
        """Warn with ``text`` when condition ``key`` becomes true, once per
        episode (a slack rod, saturated rotors)."""
        episodes = self.__dict__.setdefault("_episodes", set())
        if active and key not in episodes:
            self.note(text, WARNING)
        (episodes.add if active else episodes.discard)(key)

    def messages(self):
        """The messages noted since the last call, oldest first, as
        ``(level, text)`` pairs."""
        pending = self._messages
        if pending:
            del self._messages  # the class's empty tuple again
        return pending

    # -- the interface as data --------------------------------------------------------
    @classmethod
    def ports(cls, causality):
        """The ports of one causality, in declaration order (computed once per class:
        the runner and the adapter ask for them every step)."""
        cache = cls.__dict__.get("_ports_by_causality")
        if cache is None:
            cache = {}
            for port in cls.PORTS:
                cache.setdefault(port.causality, []).append(port)
            cache = {k: tuple(v) for k, v in cache.items()}
            cache["real input names"] = cls.REAL_INPUTS  # how cosim/runner.py asks for REAL_INPUTS
            cls._ports_by_causality = cache
        return cache.get(causality, ())

    @classmethod
    def defaults(cls):
        """Every parameter port's start value, by name."""
        return {p.name: p.start for p in cls.ports("parameter")}

    @classmethod
    def start_inputs(cls):
        return {p.name: p.start for p in cls.ports("input")}


class FilterComponent(Component):
    """A component that is one filter or observer object (``MODEL``): built
    from every parameter, started with ``start(t, *inputs)`` and advanced
    with ``advance(t, dt, *inputs)`` (the inputs in ``FILTER_INPUTS``
    order); its outputs are ``output_values(filter)``, in output order."""
    MODEL = None
    FILTER_INPUTS = ()
    #: The output ports' names, in ``output_values`` order (from PORTS, per class).
    OUTPUT_NAMES = ()

    def __init__(self, **parameters):
        self.filter = self.MODEL(**parameters)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.OUTPUT_NAMES = tuple(p.name for p in cls.PORTS if p.causality == "output")

    def start(self, t, inputs):
        f = self.filter
        f.start(t, *[inputs[name] for name in self.FILTER_INPUTS])
        return dict(zip(self.OUTPUT_NAMES, self.output_values(f)))

    def step(self, t, dt, inputs):
        f = self.filter
        f.advance(t, dt, *[inputs[name] for name in self.FILTER_INPUTS])
        return dict(zip(self.OUTPUT_NAMES, self.output_values(f)))

    @staticmethod
    def output_values(f):
        raise NotImplementedError


def check_parameter_values(component, values):
    """Every Real parameter finite (the model checks its own bounds)."""
    for port in component.ports("parameter"):
        value = values[port.name]
        if port.type == "Real" and not math.isfinite(value):
            raise ModelInputError(f"invalid parameter: {port.name} must be finite, got {value!r}")


def check_input_values(component, inputs, t):
    """Every Real input finite, with the time of the step in the message."""
    isfinite = math.isfinite
    for name in component.REAL_INPUTS:
        value = inputs[name]
        if not isfinite(value):
            raise ModelInputError(f"input {name} must be finite, got {value!r} (step from t = {t:.6g} s)")
