"""A fixed-step co-simulation master for FMI 2.0 co-simulation FMUs, on fmpy.

Usage::

    master = Master({"plant": "Plant.fmu", ...}, connections, order)
    result = master.run(stop_time, parameters={"plant": {"m_l": 0.3}})

The master knows nothing of the components but what their modelDescription
says: before anything is instantiated it checks every connection (the port
exists, is an output or input as it should be, and the two ends agree on type
and unit) and every parameter it is asked to set.  Results are kept in a
preallocated array, one column per output of every FMU, so a run that fails
still returns every communication point it completed.

fmpy loads and initializes the FMUs; the communication steps bypass its
convenience methods (which build new ctypes arrays and lists on every call):
each run prebuilds, per instance, the value-reference and value arrays of
every fmi2Set*/fmi2Get* call and calls the FMU's foreign functions with them
directly (see ``_Exchange``), checking each status as fmpy does.  A step
thus costs little more than the FMUs' own calls: see benchmarks/README.md.
"""
import atexit
import ctypes
import os
import shutil
import tempfile
import time
from typing import List, NamedTuple, Optional

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free

from cosim import validate

ALGORITHMS = ("gauss-seidel", "jacobi")
_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class CosimError(Exception):
    """A run that cannot go on; the message says why, in the user's terms."""


class ConfigurationError(CosimError):
    """The system does not fit together: unknown names, mismatched ports."""


class Result(NamedTuple):
    columns: List[str]
    data: np.ndarray  # one row per completed communication point
    error: Optional[str]
    wall_time: float
    messages: List[str]  # everything the FMUs logged, as "instance: status: text"

    @property
    def warnings(self):
        """The logged warnings (the errors are summed up in ``error``)."""
        return [m for m in self.messages if m.split(": ", 2)[1] == "warning"]

    def column(self, name):
        return self.data[:, self.columns.index(name)]


def number_of_steps(start_time, stop_time, step_size):
    """How many communication steps run from ``start_time`` to ``stop_time``."""
    try:
        return validate.number_of_steps(start_time, stop_time, step_size)
    except ValueError as error:
        raise ConfigurationError(str(error)) from None


def _split(port):
    try:
        return validate.split_port(port)
    except ValueError as error:
        raise ConfigurationError(str(error)) from None


_EXTRACTED = {}


def _extracted(path):
    """The folder an FMU file is unpacked to, once per file and process.

    The master never unloads an FMU's library (``close`` frees the instance
    only): pythonfmu 0.7.0's library frees its global state twice when it is
    finalized (see fmus/native/status_shim.c), and when that happens while
    the interpreter lives on, a later garbage collection or the process exit
    crashes.  Unpacking each file once means that every later run of the same
    FMU reuses the library already loaded, so many runs in one process
    (tuning, Monte Carlo) do not pile up copies of it.
    """
    stat = os.stat(path)
    key = (os.path.realpath(path), stat.st_mtime_ns, stat.st_size)
    if key not in _EXTRACTED:
        if not _EXTRACTED:
            atexit.register(lambda: [shutil.rmtree(d, ignore_errors=True) for d in _EXTRACTED.values()])
        _EXTRACTED[key] = extract(path, unzipdir=tempfile.mkdtemp(prefix="cosim_fmu_"))
    return _EXTRACTED[key]


_FINALIZERS = set()


def _finalize_pythonfmu_early(dll):
    """Guard the process exit against a pythonfmu FMU without our shim.

    pythonfmu 0.7.0 frees its global state twice when its library is
    finalized at exit (see fmus/native/status_shim.c), which aborts the
    process.  Calling its exported finalizePythonInterpreter() first, from an
    atexit handler (run while the interpreter still lives), makes both later
    releases no-ops.  Our own FMUs do this in their shim, whose handle does
    not export the function; a foreign pythonfmu FMU exports it directly.
    """
    finalize = getattr(dll, "finalizePythonInterpreter", None)
    if finalize is not None and dll._handle not in _FINALIZERS:
        _FINALIZERS.add(dll._handle)
        finalize.restype = None
        atexit.register(finalize)


#: componentEnvironment -> the logger of the instance's current run.  fmpy's
#: formatting proxy (addLoggerProxy) keeps one logger per process, the last
#: one given: every instance therefore gets this one dispatcher, and its
#: componentEnvironment says whose message it is.
_LOGGERS = {}


def _dispatch_log(env, instance, status, category, message):
    log = _LOGGERS.get(env)
    if log is not None:
        log(env, instance, status, category, message)


_DISPATCH_LOG = fmi2CallbackLoggerTYPE(_dispatch_log)


class _Component:
    """One loaded FMU: its model description, variables and slave."""

    def __init__(self, name, path):
        self.name, self.path = name, str(path)
        try:
            self.md = read_model_description(self.path)
        except Exception as error:  # fmpy raises bare Exceptions for bad files
            raise ConfigurationError(f"{name}: cannot read {self.path}: {error}") from None
        if self.md.coSimulation is None:
            raise ConfigurationError(f"{name}: {self.path} is not a co-simulation FMU")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.slave = None
        self.unzipdir = None
        #: the instance ended its last run terminated, so fmi2Reset may reuse it
        self.reusable = False

    def load(self, log):
        """Instantiate the FMU, or reset the instance a previous run left."""
        if self.slave is not None and self.reusable:
            self.reusable = False  # until this run ends well
            _LOGGERS[id(self)] = log
            self.slave.reset()
            return
        self.close()
        self.unzipdir = _extracted(self.path)
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=self.name)
        _finalize_pythonfmu_early(self.slave.dll)
        _LOGGERS[id(self)] = log
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _DISPATCH_LOG
        self._callbacks.componentEnvironment = id(self)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy  # formats the printf-style message
            addLoggerProxy(ctypes.byref(self._callbacks))
        except Exception:
            pass
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)

    def set(self, names_values):
        """Set variables by name; values are grouped by FMI type."""
        groups = {}
        for name, value in names_values:
            v = self.variables[name]
            groups.setdefault(v.type, ([], []))
            groups[v.type][0].append(v.valueReference)
            groups[v.type][1].append(value)
        for kind, (vrs, values) in groups.items():
            if kind == "Real":
                self.slave.setReal(vrs, [float(x) for x in values])
            elif kind in ("Integer", "Enumeration"):
                self.slave.setInteger(vrs, [int(x) for x in values])
            elif kind == "Boolean":
                self.slave.setBoolean(vrs, [bool(x) for x in values])
            else:
                raise ConfigurationError(f"{self.name}.{name}: cannot set a {kind} variable")

    def release(self, reuse):
        """After a run: keep a terminated instance for fmi2Reset, or free it."""
        if not reuse:
            self.close()

    def close(self):
        self.reusable = False
        _LOGGERS.pop(id(self), None)
        if self.slave is not None:
            try:
                # fmi2FreeInstance only: fmpy's freeInstance() would also
                # unload the library (see _extracted).
                self.slave.fmi2FreeInstance(self.slave.component)
            except Exception:
                pass
            self.slave = None
        self.unzipdir = None


# -- the prebuilt FMI calls of the hot path ---------------------------------------------

#: FMI 2.0's C types (fmi2TypesPlatform.h)
_VR, _REAL, _INT = ctypes.c_uint, ctypes.c_double, ctypes.c_int
_WARNING = 1  # fmi2Warning: a call that returns more has failed (fmpy's rule too)


def _kind(fmi_type):
    """How a value crosses the C interface: Real as double, Boolean as
    fmi2Boolean (int), anything else as fmi2Integer (as fmpy's getters do)."""
    return fmi_type if fmi_type in ("Real", "Boolean") else "Integer"


def _by_kind(items, key=lambda v: v):
    """``items`` grouped by the kind of their variable, in the order each
    kind first appears, the order of ``items`` kept within a group."""
    groups = {}
    for item in items:
        groups.setdefault(_kind(key(item).type), []).append(item)
    return list(groups.items())


def _c_function(dll, name):
    """A foreign function of its own, without argtypes: it is only ever
    called with ctypes objects, which cross without any conversion (fmpy's
    functions convert every argument on every call)."""
    function = dll[name]  # dll[name], unlike dll.name, makes a new object
    function.restype = ctypes.c_int
    return function


def _failed(instance, function, status):
    error = FMICallException(function=function, status=status)
    error.instance = instance
    return error


class _Exchange:
    """One instance's part of a communication step, built once per run.

    ``write()`` copies the instance's inputs from the master's array of
    current values into prebuilt ctypes arrays and calls fmi2Set*, ``step()``
    calls fmi2DoStep from the shared ``clock`` (t_k) over ``h``, ``read()``
    calls fmi2Get* (Real outputs land in the current-values array itself,
    through a ctypes view of it).  Nothing is allocated but the temporaries
    of a numpy copy and the status integer, nothing is looked up by name,
    nothing is logged.  A call that returns more than fmi2Warning raises
    fmpy's FMICallException, as fmpy's own methods do, naming the instance.
    """

    def __init__(self, name, slave, current, slots, outputs, inputs, clock, h):
        self.name = name
        component = ctypes.c_void_p(slave.component)
        self._reads, self._writes = [], []
        for kind, variables in outputs:
            n = len(variables)
            vrs = (_VR * n)(*(v.valueReference for v in variables))
            first = slots[f"{name}.{variables[0].name}"]
            if kind == "Real":
                values = (_REAL * n).from_buffer(current, first * current.itemsize)
                post = None
            else:
                values = (_INT * n)()
                post = _int_copier(np.frombuffer(values, dtype=np.intc), current[first:first + n])
            self._reads.append((_c_function(slave.dll, f"fmi2Get{kind}"), (component, vrs, ctypes.c_size_t(n), values),
                                f"fmi2Get{kind}", post))
        for kind, connected in inputs:
            n = len(connected)
            vrs = (_VR * n)(*(v.valueReference for v, _ in connected))
            sources = np.array([slot for _, slot in connected], dtype=np.intp)
            values = ((_REAL if kind == "Real" else _INT) * n)()
            fill = _filler(kind, values, sources)
            self._writes.append((_c_function(slave.dll, f"fmi2Set{kind}"), (component, vrs, ctypes.c_size_t(n), values),
                                 f"fmi2Set{kind}", fill))
        self._do_step = (_c_function(slave.dll, "fmi2DoStep"),
                         (component, clock, ctypes.c_double(h), ctypes.c_int(1)))  # noSetFMUStatePriorToCurrentPoint
        self.read, self.write, self.step = self._make_read(), self._make_write(current), self._make_step()

    def _make_read(self):
        name, calls = self.name, tuple(self._reads)

        def read():
            for function, args, function_name, post in calls:
                status = function(*args)
                if status > _WARNING:
                    raise _failed(name, function_name, status)
                if post is not None:
                    post()
        return read

    def _make_write(self, current):
        name, calls = self.name, tuple(self._writes)

        def write(source=current):
            for function, args, function_name, fill in calls:
                fill(source)
                status = function(*args)
                if status > _WARNING:
                    raise _failed(name, function_name, status)
        return write

    def _make_step(self):
        name, (function, args) = self.name, self._do_step

        def step():
            status = function(*args)
            if status > _WARNING:
                raise _failed(name, "fmi2DoStep", status)
        return step


def _int_copier(values, target):
    """After fmi2GetInteger/fmi2GetBoolean: the ints into the float array."""
    def post():
        target[:] = values
    return post


def _filler(kind, values, sources):
    """Before fmi2Set*: the connected current values into the call's array,
    converted as fmpy's setters convert them (float, bool, int)."""
    if kind == "Real":
        view = np.frombuffer(values)

        def fill(source):
            view[:] = source[sources]
    elif kind == "Boolean":
        view = np.frombuffer(values, dtype=np.intc)

        def fill(source):
            view[:] = source[sources] != 0.0  # bool(x): NaN is true
    else:
        pairs = tuple(enumerate(sources.tolist()))

        def fill(source):
            for i, j in pairs:
                values[i] = int(source[j])  # int(): truncates, refuses NaN and inf
    return fill


class Master:
    """Fixed-step master over named FMU instances."""

    def __init__(self, fmus, connections, order=None, step_size=0.01, algorithm="gauss-seidel",
                 reuse_instances=False):
        """``reuse_instances``: keep each instance after a run that ended well
        and start the next run with fmi2Reset instead of freeing it and
        instantiating again (the results are the same: tests/test_instances.py;
        call ``close()`` when done)."""
        if algorithm not in ALGORITHMS:
            raise ConfigurationError(f"unknown algorithm {algorithm!r}; use one of {', '.join(ALGORITHMS)}")
        if not step_size > 0:
            raise ConfigurationError(f"step size must be > 0, got {step_size!r}")
        self.step_size = float(step_size)
        self.algorithm = algorithm
        self.reuse_instances = bool(reuse_instances)
        self.order = list(order or fmus)
        if sorted(self.order) != sorted(fmus):
            raise ConfigurationError(f"the order {self.order} must name each instance of {sorted(fmus)} once")
        self.components = {name: _Component(name, path) for name, path in fmus.items()}
        self.connections = [tuple(c) for c in connections]
        self.check_connections()
        self.messages = []

    # -- checks done before anything runs ------------------------------------------
    def _tables(self):
        return ({name: c.variables for name, c in self.components.items()},
                {name: c.path for name, c in self.components.items()})

    def check_connections(self):
        problems = validate.connection_problems(*self._tables(), self.connections)
        if problems:
            raise ConfigurationError("the FMUs do not fit the system's connections:\n  " + "\n  ".join(problems))

    def check_parameters(self, parameters):
        problems = validate.parameter_problems(*self._tables(), parameters)
        if problems:
            raise ConfigurationError("cannot set:\n  " + "\n  ".join(problems))

    # -- the run --------------------------------------------------------------------
    def _log(self, _env, instance, status, _category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        who = instance.decode("utf-8", "replace") if isinstance(instance, bytes) else str(instance)
        self.messages.append((who, int(status), text))

    def run(self, stop_time, parameters=None, start_time=0.0, record=None):
        """Run from ``start_time`` to ``stop_time``; always returns a Result.

        ``record`` optionally limits the recorded outputs to a list of
        ``instance.variable`` names (default: every output of every FMU).
        Outputs that are neither recorded nor connected are then not read
        at all.
        """
        parameters = parameters or {}
        self.check_parameters(parameters)
        n_steps = number_of_steps(start_time, stop_time, self.step_size)
        self.messages = []
        wall_start = time.perf_counter()

        columns = ["time"] + [f"{name}.{v.name}" for name in self.order for v in self.components[name].outputs]
        if record is not None:
            known = set(columns[1:])
            missing = [r for r in record if r not in known]
            if missing:
                raise ConfigurationError(f"cannot record {', '.join(missing)}: not an output of any instance")
            columns = ["time"] + list(record)
        # The current value of every output that is connected or recorded, in
        # one array: each instance's outputs of one FMI type side by side, so
        # that fmi2GetReal writes its values straight into it.
        needed = set(columns[1:]) | {source for source, _ in self.connections}
        slots, layout = {}, {}
        for name in self.order:
            outputs = [v for v in self.components[name].outputs if f"{name}.{v.name}" in needed]
            layout[name] = _by_kind(outputs)
            for _, variables in layout[name]:
                for v in variables:
                    slots[f"{name}.{v.name}"] = len(slots)
        current = np.zeros(len(slots))
        keep = np.array([slots[c] for c in columns[1:]], dtype=np.intp)
        data = np.full((n_steps + 1, len(columns)), np.nan)

        inputs = {name: [] for name in self.order}
        for source, target in self.connections:
            t_inst, t_var = _split(target)
            inputs[t_inst].append((self.components[t_inst].variables[t_var], slots[source]))

        exchanges = {}

        def read(name):
            exchanges[name].read()

        def write(name, values):
            exchanges[name].write(values)

        rows = 0
        error = None
        phase, t = "loading", start_time
        self._who = None
        try:
            for name in self.order:
                self._who = name
                self.components[name].load(self._log)
            h = self.step_size
            clock = ctypes.c_double(start_time)  # the t_k every fmi2DoStep of a step gets
            for name in self.order:
                exchanges[name] = _Exchange(name, self.components[name].slave, current, slots,
                                            layout[name], _by_kind(inputs[name], key=lambda vs: vs[0]), clock, h)
            phase = "initialization"
            if self.algorithm == "jacobi":
                self._initialize_jacobi(parameters, start_time, stop_time, read, write, current)
            else:
                self._initialize_gauss_seidel(parameters, start_time, stop_time, read, slots, current)
            data[:, 0] = start_time + np.arange(n_steps + 1) * h
            data[0, 1:] = current[keep]
            rows = 1
            phase = "step"
            # The hot path: prebuilt calls only (see _Exchange).
            steps = [(x.write, x.step, x.read) for x in (exchanges[name] for name in self.order)]
            if self.algorithm == "jacobi":  # every input from the previous communication point
                for k in range(n_steps):
                    t = start_time + k * h
                    clock.value = t
                    for write_inputs, _, _ in steps:
                        write_inputs()
                    for _, do_step, _ in steps:
                        do_step()
                    for _, _, read_outputs in steps:
                        read_outputs()
                    rows = k + 2
                    np.take(current, keep, out=data[k + 1, 1:])
            else:
                for k in range(n_steps):
                    t = start_time + k * h
                    clock.value = t
                    for write_inputs, do_step, read_outputs in steps:
                        write_inputs()
                        do_step()
                        read_outputs()
                    rows = k + 2
                    np.take(current, keep, out=data[k + 1, 1:])
            phase = "termination"
            for name in self.order:
                self._who = name
                self.components[name].slave.terminate()
            for comp in self.components.values():
                comp.reusable = True
        except FMICallException as exc:
            who = getattr(exc, "instance", self._who)
            error = self._describe_failure(who, phase, t, exc)
        finally:
            for comp in self.components.values():
                comp.release(self.reuse_instances and comp.reusable)
        return Result(columns, data[:rows], error, time.perf_counter() - wall_start,
                      [f"{w}: {_STATUS[s]}: {m}" for w, s, m in self.messages])

    def _enter_initialization(self, name, parameters, start_time, stop_time):
        self._who = name
        comp = self.components[name]
        comp.slave.setupExperiment(startTime=start_time, stopTime=stop_time)
        comp.slave.enterInitializationMode()
        comp.set(parameters.get(name, {}).items())
        return comp

    def _initialize_gauss_seidel(self, parameters, start_time, stop_time, read, slots, current):
        """Each FMU leaves initialization in turn, with the inputs from the
        ones before it (the same order as the steps)."""
        initialized = set()
        for name in self.order:
            comp = self._enter_initialization(name, parameters, start_time, stop_time)
            ready = [(target, source) for source, target in self.connections
                     if _split(target)[0] == name and _split(source)[0] in initialized]
            if ready:
                comp.set((_split(target)[1], current[slots[source]]) for target, source in ready)
            comp.slave.exitInitializationMode()
            read(name)
            initialized.add(name)

    def _initialize_jacobi(self, parameters, start_time, stop_time, read, write, current):
        """As libcosim and ecos do: all FMUs enter initialization mode, the
        connected values are exchanged once while all are in it, then all
        leave it.  An FMU that computes its outputs on leaving initialization
        (ours do) thus passes its start values at t = 0."""
        for name in self.order:
            self._enter_initialization(name, parameters, start_time, stop_time)
        for name in self.order:
            self._who = name
            read(name)
        snapshot = current.copy()
        for name in self.order:
            self._who = name
            write(name, snapshot)
        for name in self.order:
            self._who = name
            self.components[name].slave.exitInitializationMode()
        for name in self.order:
            self._who = name
            read(name)

    def _describe_failure(self, who, phase, t, exc):
        # pythonfmu adds a generic 'Fatal py exception' line after the model's
        # own error message; the model's message is the one that explains.
        own = [m for w, s, m in self.messages if w == who and s >= 2 and not m.startswith("Fatal py exception")]
        when = f"at t = {t:.6g} s" if phase == "step" else f"during {phase}"
        detail = "; ".join(own) if own else str(exc)
        return f"{who} failed {when}: {detail}"

    def close(self):
        for comp in self.components.values():
            comp.close()
