"""The FMI plumbing the three adapters share (the only module that knows pythonfmu).

An adapter declares its variables as a table of :class:`Port` and implements
``start()`` (called at the end of initialization) and ``step(t, dt)``.  This
module registers the variables, writes the parts of the modelDescription that
pythonfmu leaves out (units, ``min``, ``InitialUnknowns``), and turns a
:class:`~fmus.checks.ModelInputError` into a logged FMI error.

How errors reach the importer: pythonfmu's native layer maps a Python exception
to fmi2Fatal and ``do_step`` returning False to fmi2Discard; it has no way to
return fmi2Error.  So a bad parameter logs its message with status error and
raises (the call returns fmi2Fatal), and a bad input logs its message and makes
``do_step`` return False (fmi2Discard).  Either way the message names the
variable and its value, and the master stops with it.
"""
import math
from typing import NamedTuple, Optional, Tuple
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Slave, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from .checks import ModelInputError

STEP_SIZE = 0.01

#: SI units used by the components, as FMI 2.0 BaseUnit exponents.
UNITS = {
    "m": dict(m="1"), "m/s": dict(m="1", s="-1"), "m/s2": dict(m="1", s="-2"),
    "rad": dict(rad="1"), "rad/s": dict(rad="1", s="-1"), "rad/s2": dict(rad="1", s="-2"),
    "rad2": dict(rad="2"), "rad2/s2": dict(rad="2", s="-2"), "rad2/s3": dict(rad="2", s="-3"),
    "N": dict(kg="1", m="1", s="-2"), "N.m": dict(kg="1", m="2", s="-2"),
    "kg": dict(kg="1"), "kg.m2": dict(kg="1", m="2"), "s": dict(s="1"),
    "1/s": dict(s="-1"), "1/s2": dict(s="-2"),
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
    depends_on: Optional[Tuple[str, ...]] = None  # outputs: direct feedthrough inputs


_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}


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

    # -- what an adapter implements -------------------------------------------
    def start(self):
        raise NotImplementedError

    def step(self, t, dt):
        raise NotImplementedError

    # -- FMI calls ----------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = start_time

    def exit_initialization_mode(self):
        for port in self.PORTS:
            if port.causality == "parameter" and port.type == "Real":
                value = getattr(self, port.name)
                if not math.isfinite(value):
                    self._fail(f"parameter {port.name} must be finite, got {value!r}")
        try:
            self.start()
        except ModelInputError as error:
            self._fail(f"invalid parameter or initial value: {error}")

    def do_step(self, current_time, step_size):
        for name in self._inputs:
            value = getattr(self, name)
            if not math.isfinite(value):
                self.log(f"t = {current_time:.6g} s: input {name} must be finite, got {value!r}",
                         Fmi2Status.error)
                return False
        try:
            self.step(current_time, step_size)
        except ModelInputError as error:
            self.log(f"t = {current_time:.6g} s: {error}", Fmi2Status.error)
            return False
        return True

    def _fail(self, message):
        self.log(message, Fmi2Status.error)
        raise ModelInputError(message)

    # -- modelDescription ---------------------------------------------------------
    def to_xml(self, model_options=dict()):
        """pythonfmu's XML plus units, ``min`` and ``InitialUnknowns``."""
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
            if port.min is not None:
                typed.set("min", str(int(port.min)) if port.type == "Integer" else repr(float(port.min)))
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

    @staticmethod
    def _set_dependencies(unknown, ports, index_of):
        name = next(n for n, i in index_of.items() if i == int(unknown.get("index")))
        depends = ports[name].depends_on
        if depends is not None:
            unknown.set("dependencies", " ".join(str(index_of[d]) for d in depends))
