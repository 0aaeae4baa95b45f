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
adapter, ``cosim/runner.py``) collects them with :meth:`Component.messages`.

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

    # -- what a component implements ---------------------------------------------
    def start(self, t, inputs):
        raise NotImplementedError

    def step(self, t, dt, inputs):
        raise NotImplementedError

    # -- messages ------------------------------------------------------------------
    def note(self, text, level=INFO):
        self.__dict__.setdefault("_messages", []).append((level, text))

    def warn_on_onset(self, key, active, text):
        """Warn with ``text`` when condition ``key`` becomes true, once per
        episode (a slack rod, saturated rotors)."""
        episodes = self.__dict__.setdefault("_episodes", set())
        if active and key not in episodes:
            self.note(text, WARNING)
        (episodes.add if active else episodes.discard)(key)

    def messages(self):
        """The messages noted since the last call, oldest first."""
        d = self.__dict__
        return d.pop("_messages") if "_messages" in d else ()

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
            cache["real input names"] = tuple(p.name for p in cache.get("input", ()) if p.type == "Real")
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

    def __init__(self, **parameters):
        self.filter = self.MODEL(**parameters)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.MODEL is None:
            return
        # written for this class's ports, unless it (or a class between) wrote its own
        for name, method in zip(("start", "step"), _filter_methods(cls)):
            inherited = getattr(cls, name)
            if name not in cls.__dict__ and (inherited is getattr(FilterComponent, name) or
                                             getattr(inherited, "generated", False)):
                setattr(cls, name, method)

    # What the generated start/step do, for a subclass's super() call.
    def start(self, t, inputs):
        f = self.filter
        f.start(t, *(inputs[name] for name in self.FILTER_INPUTS))
        return dict(zip((p.name for p in self.ports("output")), self.output_values(f)))

    def step(self, t, dt, inputs):
        f = self.filter
        f.advance(t, dt, *(inputs[name] for name in self.FILTER_INPUTS))
        return dict(zip((p.name for p in self.ports("output")), self.output_values(f)))

    @staticmethod
    def output_values(f):
        raise NotImplementedError


def _filter_methods(cls):
    """A filter component's ``start`` and ``step``, written for its ports:
    the inputs read by name into the filter's call, the outputs a dict
    literal.  A swing filter's own arithmetic is small, and the generic
    version of these two (an ``itemgetter``, a starred call, ``dict(zip())``)
    cost half as many instructions again as the filter (callgrind, case 2)."""
    inputs = ", ".join(f"inputs[{name!r}]" for name in cls.FILTER_INPUTS)
    names = [p.name for p in cls.ports("output")]
    values = ", ".join(f"v{i}" for i in range(len(names)))
    literal = "{" + ", ".join(f"{name!r}: v{i}" for i, name in enumerate(names)) + "}"
    unpack = f"{values}, = " if names else ""
    source = "".join(f"def {name}(self, {arguments}inputs):\n    f = self.filter\n    f.{call}({head}{inputs})\n"
                     f"    {unpack}self.output_values(f)\n    return {literal}\n"
                     for name, arguments, call, head in (("start", "t, ", "start", "t, "),
                                                         ("step", "t, dt, ", "advance", "t, dt, ")))
    space = {}
    exec(compile(source, f"<{cls.__name__} methods>", "exec"), space)  # our own template over declared names
    for name in ("start", "step"):
        space[name].generated = True
    return space["start"], space["step"]


def check_parameter_values(component, values):
    """Every Real parameter finite (the model checks its own bounds)."""
    for port in component.ports("parameter"):
        value = values[port.name]
        if port.type == "Real" and not math.isfinite(value):
            raise ModelInputError(f"invalid parameter: {port.name} must be finite, got {value!r}")


def check_input_values(component, inputs, t):
    """Every Real input finite, with the time of the step in the message."""
    isfinite = math.isfinite
    for name in component.ports("real input names"):
        value = inputs[name]
        if not isfinite(value):
            raise ModelInputError(f"input {name} must be finite, got {value!r} (step from t = {t:.6g} s)")
