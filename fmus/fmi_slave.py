"""The FMI plumbing every component's adapter shares (the template: ``fmus/template/``).

An adapter declares its variables as a table of :class:`Port` and implements
``start()`` (called at the end of initialization) and ``step(t, dt)``.  This
module registers the variables, writes the parts of the modelDescription that
pythonfmu leaves out (units, ``min``, ``InitialUnknowns``), and turns a
:class:`~fmus.checks.ModelInputError` into a logged FMI error.

How errors reach the importer: pythonfmu maps a Python exception to
fmi2Fatal (and then frees the Python instance twice, see below) and a
``do_step`` that returns False to fmi2Discard; it has no way to return
fmi2Error.  So the slave never raises: it logs the error with status error,
returns normally (``do_step``: False) and refuses further steps, and the
status shim the build puts in front of pythonfmu's library returns fmi2Error
for any call during which the model logged an error.  The message names the
variable and its value, and the master stops with it.
"""
import ctypes
import math
import sys
import traceback
from typing import NamedTuple, Optional, Tuple
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Slave, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from .cable import RIGID, SLACK
from .checks import ModelInputError

STEP_SIZE = 0.01

#: SI units used by the components, as FMI 2.0 BaseUnit exponents.
UNITS = {
    "m": dict(m="1"), "m/s": dict(m="1", s="-1"), "m/s2": dict(m="1", s="-2"),
    "rad": dict(rad="1"), "rad/s": dict(rad="1", s="-1"), "rad/s2": dict(rad="1", s="-2"),
    "rad2": dict(rad="2"), "rad2/s2": dict(rad="2", s="-2"), "rad2/s3": dict(rad="2", s="-3"),
    "N": dict(kg="1", m="1", s="-2"), "N.m": dict(kg="1", m="2", s="-2"),
    "kg": dict(kg="1"), "kg.m2": dict(kg="1", m="2"), "s": dict(s="1"), "J": dict(kg="1", m="2", s="-2"),
    "1/s": dict(s="-1"), "1/s2": dict(s="-2"), "1": dict(), "m2": dict(m="2"), "kg/m3": dict(kg="1", m="-3"),
}


class Port(NamedTuple):
    """One FMI variable: its name, causality, default, unit and meaning."""
    name: str
    causality: str  # "parameter" | "input" | "output"
    start: object
    unit: Optional[str]
    description: str
    type: str = "Real"  # "Real" | "Integer" | "Boolean"
    min: Optional[float] = None
    #: outputs: the inputs they depend on directly.  Ours change only in a
    #: step or at initialization, never when an input is set: ``()``.
    depends_on: Optional[Tuple[str, ...]] = None
    #: the largest value the model is valid for (FMI's inclusive ``max``)
    max: Optional[float] = None


def parameter_ports(declarations):
    """The FMI parameters of a component's :class:`~fmus.checks.Parameter`
    table: the same names, defaults, units, bounds and meanings the model checks."""
    return tuple(Port(p.name, "parameter", float(p.default) if p.type == "Real" else p.default, p.unit,
                      p.description, type=p.type, min=p.min, max=p.max) for p in declarations)


_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}


def pythonfmu_entry(namespace, local_namespace, slave_class):
    """What the FMU's entry script does (see ENTRY_SCRIPT in build_fmus.py).

    Imported as a module (pythonfmu's builder, the first fmi2Instantiate in a
    process): the slave class becomes the module's attribute, under its own
    name and under "", which pythonfmu's findClass looks up when the locals
    it searches hold no class.  Run again by findClass (``namespace`` is the
    module's dict, ``local_namespace`` a fresh dict): undo what pythonfmu
    0.7.0's instantiation leaves behind, so that nothing grows with the
    number of instances.
    """
    if namespace is local_namespace:
        namespace[slave_class.__name__] = namespace[""] = slave_class
        return
    # findClass releases one reference to the module's dict that it does not
    # own: take one without keeping anything (a list of references would grow).
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(namespace))
    # The instance's constructor has just put the resources folder in front of
    # sys.path, as a new string it keeps a reference to: if the folder is
    # there already, drop the new entry and that reference.
    path = sys.path
    if len(path) > 1 and isinstance(path[0], str) and path[0] in path[1:]:
        inserted = path.pop(0)
        # Held by this frame, getrefcount's argument and pythonfmu's leak only.
        if sys.getrefcount(inserted) == 3:
            ctypes.pythonapi.Py_DecRef(ctypes.py_object(inserted))


class ComponentSlave(Fmi2Slave):
    """Base of the project's pythonfmu slaves."""

    PORTS: Tuple[Port, ...] = ()
    author = "quadpayload-fmi contributors"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=STEP_SIZE)
        self.start_time = 0.0
        for port in self.PORTS:
            setattr(self, port.name, port.start)
            if port.causality == "parameter":
                variability = Fmi2Variability.fixed
            elif port.type == "Real":
                variability = Fmi2Variability.continuous
            else:
                variability = Fmi2Variability.discrete
            self.register_variable(_TYPES[port.type](
                port.name, causality=_CAUSALITY[port.causality],
                variability=variability, description=port.description))
        self._inputs = tuple(p.name for p in self.PORTS if p.causality == "input" and p.type == "Real")
        self._error = None

    # -- what an adapter implements -------------------------------------------
    def start(self):
        raise NotImplementedError

    def step(self, t, dt):
        raise NotImplementedError

    # -- FMI calls ----------------------------------------------------------------
    # No exception may leave these methods: pythonfmu turns one into fmi2Fatal
    # and releases the Python instance twice (once when it handles the
    # exception, again in fmi2FreeInstance), which corrupts the interpreter's
    # heap and crashes a later garbage collection.  Errors are logged instead.

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = start_time

    def exit_initialization_mode(self):
        self._error = None
        for port in self.PORTS:
            if port.causality == "parameter" and port.type == "Real":
                value = getattr(self, port.name)
                if not math.isfinite(value):
                    return self._fail(f"invalid parameter: {port.name} must be finite, got {value!r}")
        try:
            self.start()
        except ModelInputError as error:
            self._fail(f"invalid parameter or initial value: {error}")
        except Exception as error:  # a bug: say so rather than crash the host
            self._fail(f"internal error during initialization: {error!r}\n{traceback.format_exc()}")

    def do_step(self, current_time, step_size):
        if self._error is not None:
            self.log(f"cannot step: {self._error}", Fmi2Status.error)
            return False
        for name in self._inputs:
            value = getattr(self, name)
            if not math.isfinite(value):
                self.log(f"input {name} must be finite, got {value!r} (step from t = {current_time:.6g} s)",
                         Fmi2Status.error)
                return False
        try:
            self.step(current_time, step_size)
        except ModelInputError as error:
            self._fail(f"{error} (step from t = {current_time:.6g} s)")
            return False
        except Exception as error:
            self._fail(f"internal error in the step from t = {current_time:.6g} s: {error!r}\n"
                       f"{traceback.format_exc()}")
            return False
        return True

    def _fail(self, message):
        """Log an error and refuse to step from now on.  With the status shim
        (see fmus/native/status_shim.c) the FMI call returns fmi2Error.  The
        Real outputs become NaN, so that a host that ignores status codes
        (ecos 0.7.2 does) still sees that the results are not valid."""
        self._error = message
        self.log(message, Fmi2Status.error)
        for port in self.PORTS:
            if port.causality == "output" and port.type == "Real":
                setattr(self, port.name, math.nan)

    # -- modelDescription ---------------------------------------------------------
    def to_xml(self, model_options=dict()):
        """pythonfmu's XML plus units, ``min``, ``max`` and ``InitialUnknowns``."""
        root = super().to_xml(model_options)
        ports = {p.name: p for p in self.PORTS}
        used = sorted({p.unit for p in self.PORTS if p.unit})
        if used:
            units = Element("UnitDefinitions")
            for name in used:
                unit = SubElement(units, "Unit", name=name)
                SubElement(unit, "BaseUnit", UNITS[name])
            position = list(root).index(root.find("CoSimulation")) + 1
            root.insert(position, units)
        index_of = {}
        for index, variable in enumerate(root.find("ModelVariables"), start=1):
            port = ports[variable.get("name")]
            index_of[port.name] = index
            typed = variable[0]
            if port.unit:
                typed.set("unit", port.unit)
            for attribute in ("min", "max"):
                bound = getattr(port, attribute)
                if bound is not None:
                    typed.set(attribute, str(int(bound)) if port.type == "Integer" else repr(float(bound)))
        structure = root.find("ModelStructure")
        for unknown in structure.iter("Unknown"):
            self._set_dependencies(unknown, ports, index_of)
        outputs = [p for p in self.PORTS if p.causality == "output"]
        if outputs:
            initial = SubElement(structure, "InitialUnknowns")
            for port in outputs:
                # No dependencies attribute: at initialization an output may
                # depend on every parameter and start value.
                SubElement(initial, "Unknown", index=str(index_of[port.name]))
        return root

    def warn_on_onset(self, key, active, message):
        """Log ``message`` as a warning when condition ``key`` becomes true,
        once per episode (a slack rod, saturated rotors)."""
        episodes = self.__dict__.setdefault("_episodes", set())
        if active and key not in episodes:
            self.log(message, Fmi2Status.warning)
        (episodes.add if active else episodes.discard)(key)

    @staticmethod
    def _set_dependencies(unknown, ports, index_of):
        name = next(n for n, i in index_of.items() if i == int(unknown.get("index")))
        depends = ports[name].depends_on
        if depends is not None:
            unknown.set("dependencies", " ".join(str(index_of[d]) for d in depends))


class CablePlantSlave(ComponentSlave):
    """What both plants' adapters share: the cable's outputs and messages.

    ``report_cable`` takes what :meth:`fmus.cable.Motion.advance` returned
    and the events of the step, sets ``cable_tension``, ``cable_slack`` and
    ``cable_energy_lost``, logs each jerk, and warns once per episode when the
    rigid rod pushes (where a cable would have gone slack)."""

    def start_cable(self, state, sys):
        """At the start time: the cable's mode from the initial ``state``
        (slack if the taut tension would be negative), then publish."""
        events = []
        self.motion.settle(sys, self.start_time, events)
        tension = 0.0 if self.motion.mode == SLACK else sys.tension(state, sys.taut_f(state))
        self._publish(sys, (tension, self.motion.mode == SLACK or tension <= 0.0, tension), events, self.start_time)

    def report_cable(self, result, events, t):
        t_min, slack, tension = result
        self.cable_tension, self.cable_slack = tension, slack
        for event in events:
            if event.kind == "slack":
                self.log(f"t = {event.t:.9g} s: the cable went slack", Fmi2Status.ok)
            else:
                self.cable_energy_lost += event.energy_lost
                self.log(f"t = {event.t:.9g} s: the cable snapped taut ({event.kind}): impulse "
                         f"{event.impulse:.6g} N s, {event.energy_lost:.6g} J lost", Fmi2Status.ok)
        if self.model.cable_model == RIGID:
            self.warn_on_onset("slack", slack, f"t = {t:.6g} s: cable tension {t_min:.4g} N <= 0: the rigid rod "
                               "pushes here, where a cable would go slack (cable_model = 1 models that)")
