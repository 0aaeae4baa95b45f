"""The one generic FMI 2.0 adapter: ``slave_of(Component)`` is the pythonfmu
slave of any component of :mod:`fmus.component` (the template: ``fmus/template/``).

It registers the component's ports as FMI variables, builds the component
from the parameters at the end of initialization and calls its ``start`` and
``step`` with the inputs by name, writes the parts of the modelDescription
that pythonfmu leaves out (units, ``min``, ``InitialUnknowns``, the FMU state
capabilities), saves and restores the component's declared state as the FMU state
(fmus/fmu_state.py, through :class:`fmus.slave_common.SlaveCommon`), and
turns a :class:`~fmus.checks.ModelInputError` into a logged FMI error.

How errors reach the importer: pythonfmu maps a Python exception to
fmi2Fatal (and then frees the Python instance twice, see below) and a
``do_step`` that returns False to fmi2Discard; it has no way to return
fmi2Error.  So the slave never raises: it logs the error with status error,
returns normally (``do_step``: False) and refuses further steps, and the
contract layer the build puts in front of pythonfmu's library
(fmus/native/contract.c), which always sees the slave's log, returns fmi2Error
for any call during which the model logged an error.  The message names the
variable and its value, and the master stops with it.
"""
import ctypes
import math
import traceback
import threading
from typing import Tuple
from xml.etree.ElementTree import SubElement

from pythonfmu import Boolean, Fmi2Slave, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from .checks import ModelInputError
from . import io_blocks
from .component import STEP_SIZE, check_input_values
from .ports import Port
from .slave_common import SlaveCommon, bound_text, drop_duplicate_path_entry


_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}


def pythonfmu_entry(namespace, local_namespace, slave_class):
    """What the FMU's entry script does (see ENTRY_SCRIPT in fmus/build.py).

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
    # The instance's constructor has just put the resources folder in front of sys.path.
    drop_duplicate_path_entry()


#: not empty on a thread whose Python thread state is kept (see _keep_thread_state):
#: per thread, not per thread id, which a new thread may reuse
_THREAD = threading.local()


def _keep_thread_state():
    """Keep the calling thread's Python thread state for the next calls.

    pythonfmu enters Python with PyGILState_Ensure and leaves with
    PyGILState_Release.  On a host's thread that has no thread state of its
    own (libcosim steps the FMUs from its worker threads) each call makes one
    and deletes it again, with its frame stack: a new 16 KiB mapping, its
    page faults and its unmapping at every fmi2DoStep.  That made libcosim
    run case 2 at half the speed (benchmarks/bench_cosim.py, (c)).  One more
    PyGILState_Ensure on the thread, never released, keeps its state: later
    calls only count up and down.  A Python thread (the fmpy master's, a
    Dask worker's) has a state of its own, which this leaves as it is but for
    the count.  What stays is one thread state per host thread that ever
    stepped an FMU (libcosim's default runs each in a child process)."""
    _THREAD.kept = True
    try:
        ctypes.pythonapi.PyGILState_Ensure()
    except AttributeError:  # libpython's symbols not visible to ctypes: calls stay as they were
        pass


class ComponentSlave(SlaveCommon, Fmi2Slave):
    """The one generic adapter: the pythonfmu slave of a component
    (:mod:`fmus.component`).  A component's FMU class is
    ``slave_of(ComponentClass)``; nothing here knows any physics.  What it
    shares with the FMI 3.0 adapter is in :class:`fmus.slave_common.SlaveCommon`."""

    COMPONENT = None  # the fmus.component.Component subclass this slave runs
    PORTS: Tuple[Port, ...] = ()
    author = "quadpayload-fmi contributors"
    license = "MIT"
    _PREFIX, _STATE_WORD = "fmi2", "FMUstate"
    _OK, _WARNING, _ERROR = Fmi2Status.ok, Fmi2Status.warning, Fmi2Status.error
    _TIME = "start_time"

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
        self._index_ports(_TYPES.items())  # value reference -> attribute, per type (fmus/native/contract.c)
        self._exchange = None

    # -- FMI calls ----------------------------------------------------------------
    # No exception may leave these methods: pythonfmu turns one into fmi2Fatal
    # and releases the Python instance twice (once when it handles the
    # exception, again in fmi2FreeInstance), which corrupts the interpreter's
    # heap and crashes a later garbage collection.  Errors are logged instead.

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = start_time

    def exit_initialization_mode(self):
        self._initialize(self.start_time)

    def _attach(self):
        """From here on the inputs and outputs live in the contract layer's
        exchange (fmus/io_blocks.py), if there is one."""
        try:
            self._exchange = io_blocks.attach(self.resources, type(self).__name__, [
                (v.name, type(v).__name__, v.causality.name, vr) for vr, v in self.vars.items()])
            if self._exchange is not None:
                self._exchange.store(self.__dict__)
        except Exception as error:
            self._exchange = None
            self.log(f"internal error attaching to the contract layer: {error!r}", Fmi2Status.error)

    def do_step(self, current_time, step_size):
        if not _THREAD.__dict__:
            _keep_thread_state()
        if self._error is not None:
            self.log(f"cannot step: {self._error}", Fmi2Status.error)
            return False
        shared = self._exchange
        if shared is not None and shared.flag.value:
            inputs, reals = shared.inputs()
        else:
            shared, inputs = None, self._inputs_now()
            reals = [inputs[name] for name in self.COMPONENT.REAL_INPUTS]
        if not all(map(math.isfinite, reals)):
            try:
                check_input_values(self.COMPONENT, inputs, current_time)
            except ModelInputError as error:
                self.log(str(error), Fmi2Status.error)
                return False
        model = self.model
        try:
            outputs = model.step(current_time, step_size, inputs)
            if shared is None:
                self._publish(outputs)
            else:
                shared.publish(outputs)
        except ModelInputError as error:
            self._fail(f"{error} (step from t = {current_time:.6g} s)")
            return False
        except Exception as error:
            self._fail(f"internal error in the step from t = {current_time:.6g} s: {error!r}\n"
                       f"{traceback.format_exc()}")
            return False
        finally:
            if model is not None and model._messages:
                self._pass_on_messages()
        return True

    # -- values and FMU state (the accessors, _get_fmu_state and _set_fmu_state: SlaveCommon) --
    # pythonfmu turns an exception they raise into fmi2Fatal (see above).

    def get_real(self, vrs):
        return self._get("Real", vrs, float, math.nan)

    def get_integer(self, vrs):
        return self._get("Integer", vrs, int, 0)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs, bool, False)

    def get_string(self, vrs):
        return self._guarded("fmi2GetString", lambda: super(ComponentSlave, self).get_string(vrs), [""] * len(vrs))

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._guarded("fmi2SetString", lambda: super(ComponentSlave, self).set_string(vrs, values), None)

    # -- modelDescription ---------------------------------------------------------
    def to_xml(self, model_options=dict()):
        """pythonfmu's XML plus units, ``min``, ``max`` and ``InitialUnknowns``."""
        root = super().to_xml(model_options)
        self._add_capabilities(root.find("CoSimulation"))
        ports = {p.name: p for p in self.PORTS}
        self._add_units(root)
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
                    typed.set(attribute, bound_text(port, bound))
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


def slave_of(component):
    """The FMU class of a component: the generic adapter bound to it, named
    as the FMU's model identifier (the component class's name)."""
    return type(component.__name__, (ComponentSlave,), {
        "COMPONENT": component, "PORTS": component.PORTS, "description": component.description,
        "__module__": component.__module__.rsplit(".", 1)[0] + ".fmu",
        "__doc__": f"The pythonfmu slave of :class:`{component.__module__}.{component.__name__}`.",
    })
