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
import ctypes
import math
import traceback

from pythonfmu3 import Boolean, Fmi3Slave, Float64, Int32
from pythonfmu3.default_experiment import DefaultExperiment
from pythonfmu3.enums import Fmi3Causality, Fmi3Status, Fmi3Variability
from pythonfmu3.fmi3slave import Fmi3StepResult

from . import io_blocks
from .checks import ModelInputError
from .component import STEP_SIZE, check_input_values
from .slave_common import SlaveCommon, bound_text, drop_duplicate_path_entry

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


class ComponentSlave3(SlaveCommon, Fmi3Slave):
    """The pythonfmu3 slave of a component.  A component's FMI 3.0 FMU class
    is ``slave3_of(ComponentClass)``; nothing here knows any physics.  What it
    shares with the FMI 2.0 adapter is in :class:`fmus.slave_common.SlaveCommon`."""

    COMPONENT = None
    PORTS = ()
    author = "quadpayload-fmi contributors"
    license = "MIT"
    _PREFIX, _STATE_WORD = "fmi3", "FMUState"
    _OK, _WARNING, _ERROR = Fmi3Status.ok, Fmi3Status.warning, Fmi3Status.error
    _TIME = "time"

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
        self._index_ports(TYPES.values())  # value reference -> attribute, per FMI type (fmus/native/contract3.c)
        self._exchange = None

    # -- FMI calls ----------------------------------------------------------------
    # No exception may leave these methods (see the top of this file).

    def enter_initialization_mode(self):
        self._error = None

    def exit_initialization_mode(self):
        # pythonfmu3 does not pass fmi3EnterInitializationMode's startTime on;
        # the contract layer sets it as the value of `time` (contract3.c).
        self._initialize(self.time)

    def _attach(self):
        """From here on the inputs and outputs live in the contract layer's
        exchange (fmus/io_blocks.py), if there is one."""
        try:
            self._exchange = io_blocks.attach(self.resources, type(self).__name__, [
                (v.name, type(v).__name__, v.causality.name, vr) for vr, v in self.vars.items()], fmi_version=3)
            if self._exchange is not None:
                self._exchange.store(self.__dict__)
        except Exception as error:
            self._exchange = None
            self.log(f"internal error attaching to the contract layer: {error!r}", Fmi3Status.error)

    def do_step(self, current_time, step_size):
        if self._error is not None:
            self.log(f"cannot step: {self._error}", Fmi3Status.error)
            return _FAILED
        model = self.model
        if model is None:
            self.log("cannot step: the instance was not initialized", Fmi3Status.error)
            return _FAILED
        shared = self._exchange
        if shared is not None and shared.flag.value:
            inputs, reals = shared.inputs()
        else:
            shared, inputs = None, self._inputs_now()
            reals = [inputs[name] for name in self.COMPONENT.ports("real input names")]
        if not all(map(math.isfinite, reals)):  # the check's message only where it fails: it costs a step's time
            try:
                check_input_values(self.COMPONENT, inputs, current_time)
            except ModelInputError as error:
                self.log(str(error), Fmi3Status.error)
                return _FAILED
        try:
            outputs = model.step(current_time, step_size, inputs)
            if shared is None:
                self._publish(outputs)
            else:
                shared.publish(outputs)
            self.time = current_time + step_size
        except ModelInputError as error:
            self._fail(f"{error} (step from t = {current_time:.6g} s)")
            return _FAILED
        except Exception as error:
            self._fail(f"internal error in the step from t = {current_time:.6g} s: {error!r}\n"
                       f"{traceback.format_exc()}")
            return _FAILED
        finally:
            if "_messages" in model.__dict__:
                self._pass_on_messages()
        return _OK

    def terminate(self):
        pass

    # -- values and FMU state (the accessors, _get_fmu_state and _set_fmu_state: SlaveCommon) --
    # pythonfmu3 reads exactly nValues items from what a getter returns
    # (PyList_GetItem, unchecked): a getter always returns one per reference.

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

    # -- modelDescription -----------------------------------------------------------
    def to_xml(self, model_options=dict()):
        """pythonfmu3's XML plus what the ports say (units, minima, every
        digit of the start values, the outputs' dependencies) and the
        capabilities the contract layer and the FMU state give."""
        root = super().to_xml(model_options)
        co_simulation = root.find("CoSimulation")
        self._add_capabilities(co_simulation)
        co_simulation.set("needsExecutionTool", "true")  # a Python with numpy (as the FMI 2.0 FMUs)
        self._add_units(root)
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
                variable.set("min", bound_text(port, port.min))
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
    if resources:
        drop_duplicate_path_entry(resources)


def slave3_of(component):
    """The FMI 3.0 FMU class of a component, named as its model identifier."""
    return type(component.__name__, (ComponentSlave3,), {
        "COMPONENT": component, "PORTS": component.PORTS, "description": component.description,
        "__module__": component.__module__.rsplit(".", 1)[0] + ".fmu3",
        "__doc__": f"The pythonfmu3 slave of :class:`{component.__module__}.{component.__name__}`.",
    })
