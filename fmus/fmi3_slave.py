"""The generic FMI 3.0 adapter: the pythonfmu3 slave of any component
(:mod:`fmus.component`), beside the FMI 2.0 one (``fmi_slave.py``).

It binds the same component classes and the same port tables: the same
names, value references, units, descriptions, minima and start values; in
FMI 3.0's terms (Float64, Int32, Boolean; ``<Output>`` and
``<InitialUnknown>`` by value reference) and with the one variable FMI 3.0
requires that FMI 2.0 does not have, the independent variable ``time``.

How errors reach the importer: pythonfmu3 (0.3.4) maps a Python exception
to fmi3Fatal after releasing the Python class, instance and log queue it
holds (``cleanPyObject`` in PySlaveInstance.cpp), which its destructor
releases again at fmi3FreeInstance: the same double release as pythonfmu's,
which corrupts the interpreter's heap.  So no exception leaves this slave.
A step returns its status (pythonfmu3, unlike pythonfmu, passes a
``Fmi3StepResult.status`` through); anything else that fails logs an error
and returns normally, and the contract layer (fmus/native/contract3.c),
which always sees the slave's log, makes the call return fmi3Error.
"""
import copy
import ctypes
import math
import sys
import traceback
from xml.etree.ElementTree import Element, SubElement

from pythonfmu3 import Boolean, Fmi3Slave, Float64, Int32
from pythonfmu3.default_experiment import DefaultExperiment
from pythonfmu3.enums import Fmi3Causality, Fmi3Status, Fmi3Variability
from pythonfmu3.fmi3slave import Fmi3StepResult

from .checks import ModelInputError
from .component import STEP_SIZE, WARNING, check_input_values, check_parameter_values
from .fmu_state import state_from_bytes, state_to_bytes
from .ports import UNITS

#: What of a slave an FMU state must not carry: pythonfmu3's C++ holds
#: ``log_queue`` (the list it drains after each call), and the variables'
#: getters and setters close over the instance.
_NOT_STATE = frozenset({"vars", "log_queue"})
#: What of pythonfmu3 a slave's state holds (its default experiment, enums).
_LIBRARY_MODULES = ("pythonfmu3.default_experiment", "pythonfmu3.enums")

#: port type -> (FMI 3.0 type, pythonfmu3 class)
TYPES = {"Real": ("Float64", Float64), "Integer": ("Int32", Int32), "Boolean": ("Boolean", Boolean)}
_CAUSALITY = {"parameter": Fmi3Causality.parameter, "input": Fmi3Causality.input,
              "output": Fmi3Causality.output}
_VARIABILITY = {"fixed": Fmi3Variability.fixed, "continuous": Fmi3Variability.continuous,
                "discrete": Fmi3Variability.discrete}
#: The independent variable: FMI 3.0 requires one.  Its value reference
#: follows the ports', so that theirs are the FMI 2.0 FMU's.
TIME = "time"

_OK, _FAILED = Fmi3StepResult(Fmi3Status.ok), Fmi3StepResult(Fmi3Status.error)


def _format_start(port):
    if port.type == "Real":
        return repr(float(port.start))  # every digit (pythonfmu3 writes 16 significant ones)
    if port.type == "Boolean":
        return "true" if port.start else "false"
    return str(int(port.start))


class ComponentSlave3(Fmi3Slave):
    """The pythonfmu3 slave of a component.  A component's FMI 3.0 FMU class
    is ``slave3_of(ComponentClass)``; nothing here knows any physics."""

    COMPONENT = None
    PORTS = ()
    author = "quadpayload-fmi contributors"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _forget_duplicate_resources(kwargs.get("resources"))
        self.author, self.license = type(self).author, type(self).license
        self.description = type(self).description
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=STEP_SIZE)
        self.time = 0.0
        for port in self.PORTS:
            setattr(self, port.name, port.start)
            fmi_type = TYPES[port.type][1]
            extra = {"unit": port.unit} if port.type == "Real" and port.unit else {}
            self.register_variable(fmi_type(
                port.name, causality=_CAUSALITY[port.causality], variability=_VARIABILITY[port.variability],
                description=port.description, **extra))
        self.register_variable(Float64(TIME, causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description="simulation time"))
        self._parameter_names = tuple(p.name for p in self.PORTS if p.causality == "parameter")
        self._input_names = tuple(p.name for p in self.PORTS if p.causality == "input")
        # value reference -> attribute, per FMI type: the contract layer
        # (fmus/native/contract3.c) lets only known references of the right
        # type through, so one dict lookup per value is all a getter needs.
        self._names = {name: {vr: v.name for vr, v in self.vars.items() if type(v) is cls}
                       for name, cls in TYPES.values()}
        self._error = None
        self.model = None

    # -- FMI calls ----------------------------------------------------------------
    # No exception may leave these methods (see the top of this file).

    def enter_initialization_mode(self):
        self._error = None

    def exit_initialization_mode(self):
        # pythonfmu3 does not pass fmi3EnterInitializationMode's startTime on;
        # the contract layer sets it as the value of `time` (contract3.c).
        self._error = None
        component = self.COMPONENT
        try:
            values = {name: getattr(self, name) for name in self._parameter_names}
            check_parameter_values(component, values)
        except ModelInputError as error:
            return self._fail(str(error))
        try:
            self.model = component(**values)
            self._publish(self.model.start(self.time, self._inputs_now()))
        except ModelInputError as error:
            self._fail(f"invalid parameter or initial value: {error}")
        except Exception as error:  # a bug: say so rather than crash the host
            self._fail(f"internal error during initialization: {error!r}\n{traceback.format_exc()}")
        finally:
            self._pass_on_messages()

    def do_step(self, current_time, step_size):
        if self._error is not None:
            self.log(f"cannot step: {self._error}", Fmi3Status.error)
            return _FAILED
        if self.model is None:
            self.log("cannot step: the instance was not initialized", Fmi3Status.error)
            return _FAILED
        inputs = self._inputs_now()
        try:
            check_input_values(self.COMPONENT, inputs, current_time)
        except ModelInputError as error:
            self.log(str(error), Fmi3Status.error)
            return _FAILED
        try:
            self._publish(self.model.step(current_time, step_size, inputs))
            self.time = current_time + step_size
        except ModelInputError as error:
            self._fail(f"{error} (step from t = {current_time:.6g} s)")
            return _FAILED
        except Exception as error:
            self._fail(f"internal error in the step from t = {current_time:.6g} s: {error!r}\n"
                       f"{traceback.format_exc()}")
            return _FAILED
        finally:
            self._pass_on_messages()
        return _OK

    def terminate(self):
        pass

    def _inputs_now(self):
        return {name: getattr(self, name) for name in self._input_names}

    def _publish(self, outputs):
        self.__dict__.update(outputs)

    def _pass_on_messages(self):
        if self.model is not None:
            for level, text in self.model.messages():
                self.log(text, Fmi3Status.warning if level == WARNING else Fmi3Status.ok)

    def _fail(self, message):
        """Log an error and refuse to step from now on; the Real outputs
        become NaN, so that a host that ignores statuses still sees it."""
        self._error = message
        self.log(message, Fmi3Status.error)
        for port in self.PORTS:
            if port.causality == "output" and port.type == "Real":
                setattr(self, port.name, math.nan)

    # -- values and FMU state -----------------------------------------------------
    # pythonfmu3 reads exactly nValues items from what a getter returns
    # (PyList_GetItem, unchecked): a getter always returns one per reference.

    def _get(self, kind, vrs, convert, fallback):
        try:
            names, values = self._names[kind], self.__dict__
            return [convert(values[names[vr]]) for vr in vrs]
        except Exception as error:
            self.log(f"internal error in fmi3Get{kind}: {error!r}", Fmi3Status.error)
            return [fallback] * len(vrs)

    def _set(self, kind, vrs, values):
        try:
            names, attributes = self._names[kind], self.__dict__
            for vr, value in zip(vrs, values):
                attributes[names[vr]] = value
        except Exception as error:
            self.log(f"internal error in fmi3Set{kind}: {error!r}", Fmi3Status.error)

    def get_float64(self, vrs):
        return self._get("Float64", vrs, float, math.nan)

    def get_int32(self, vrs):
        return self._get("Int32", vrs, int, 0)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs, bool, False)

    def set_float64(self, vrs, values):
        self._set("Float64", vrs, values)

    def set_int32(self, vrs, values):
        self._set("Int32", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def _no_such_type(self, kind, vrs):
        self.log(f"fmi3Get{kind}/fmi3Set{kind}: this FMU has no {kind} variable", Fmi3Status.error)

    def get_int64(self, vrs):
        self._no_such_type("Int64", vrs)
        return [0] * len(vrs)

    def get_uint64(self, vrs):
        self._no_such_type("UInt64", vrs)
        return [ctypes.c_uint64(0)] * len(vrs)

    def get_string(self, vrs):
        self._no_such_type("String", vrs)
        return [""] * len(vrs)

    def set_int64(self, vrs, values):
        self._no_such_type("Int64", vrs)

    def set_uint64(self, vrs, values):
        self._no_such_type("UInt64", vrs)

    def set_string(self, vrs, values):
        self._no_such_type("String", vrs)

    def _get_fmu_state(self):
        """The whole state: every attribute of the slave and, through them,
        of its model, copied so that later steps do not change it."""
        try:
            return copy.deepcopy({k: v for k, v in self.__dict__.items() if k not in _NOT_STATE})
        except Exception as error:
            self.log(f"internal error in fmi3GetFMUState: {error!r}", Fmi3Status.error)
            return None

    def _set_fmu_state(self, state):
        try:
            if not isinstance(state, dict):
                raise ValueError("not an FMU state of this FMU")
            for name in [k for k in self.__dict__ if k not in _NOT_STATE and k not in state]:
                del self.__dict__[name]  # made after the state was saved (the model, at initialization)
            self.__dict__.update(copy.deepcopy(state))
        except Exception as error:
            self.log(f"internal error in fmi3SetFMUState: {error!r}", Fmi3Status.error)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return state_to_bytes(state)  # empty if it fails: the contract layer says so

    @staticmethod
    def _fmu_state_from_bytes(data):
        return state_from_bytes(data, _LIBRARY_MODULES)

    # -- modelDescription -----------------------------------------------------------
    def to_xml(self, model_options=dict()):
        """pythonfmu3's XML plus what the ports say (units, minima, every
        digit of the start values, the outputs' dependencies) and the
        capabilities the contract layer and the FMU state give."""
        root = super().to_xml(model_options)
        co_simulation = root.find("CoSimulation")
        co_simulation.set("canGetAndSetFMUState", "true")
        co_simulation.set("canSerializeFMUState", "true")
        co_simulation.set("canHandleVariableCommunicationStepSize", "true")
        co_simulation.set("needsExecutionTool", "true")  # a Python with numpy (as the FMI 2.0 FMUs)
        used = sorted({p.unit for p in self.PORTS if p.unit and p.type == "Real"})
        if used:
            units = Element("UnitDefinitions")
            for name in used:
                unit = SubElement(units, "Unit", name=name)
                SubElement(unit, "BaseUnit", UNITS[name])
            root.insert(list(root).index(co_simulation) + 1, units)
        ports = {p.name: p for p in self.PORTS}
        vr_of = {}
        for variable in root.find("ModelVariables"):
            name = variable.get("name")
            vr_of[name] = variable.get("valueReference")
            port = ports.get(name)
            if port is None:
                continue
            if "start" in variable.attrib:
                variable.set("start", _format_start(port))
            if port.min is not None:
                variable.set("min", str(int(port.min)) if port.type == "Integer" else repr(float(port.min)))
        for output in root.find("ModelStructure").iter("Output"):
            port = next(p for p in self.PORTS if vr_of[p.name] == output.get("valueReference"))
            if port.depends_on is not None:
                output.set("dependencies", " ".join(vr_of[d] for d in port.depends_on))
        return root


def _forget_duplicate_resources(resources):
    """pythonfmu3's instance constructor puts the resources folder in front
    of sys.path on every fmi3Instantiate*, as a new string it keeps a
    reference to: if the folder is there already, drop the new entry and
    that reference, so that nothing grows with the number of instances."""
    path = sys.path
    if (resources and len(path) > 1 and path[0] == resources and path[0] in path[1:]):
        inserted = path.pop(0)
        # Held by this frame, getrefcount's argument and pythonfmu3's leak only.
        if sys.getrefcount(inserted) == 3:
            ctypes.pythonapi.Py_DecRef(ctypes.py_object(inserted))


def slave3_of(component):
    """The FMI 3.0 FMU class of a component, named as its model identifier."""
    return type(component.__name__, (ComponentSlave3,), {
        "COMPONENT": component, "PORTS": component.PORTS, "description": component.description,
        "__module__": component.__module__.rsplit(".", 1)[0] + ".fmu3",
        "__doc__": f"The pythonfmu3 slave of :class:`{component.__module__}.{component.__name__}`.",
    })
