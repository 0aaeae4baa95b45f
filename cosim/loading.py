"""Loading FMUs for the master: each file unpacked once per process, its
library never unloaded, one logger dispatcher for every instance, and the
instance's life (instantiate or fmi2Reset, set, free)."""
import atexit
import ctypes
import os
import shutil
import tempfile

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

from quadpayload_util.archives import check_archive
from quadpayload_util.errors import ConfigurationError, LoadError  # noqa: F401  (LoadError: part of the loading's API)
from cosim.exchange import FMI2, FMI3, Exchange, by_kind

#: fmpy's name of this machine's binaries folder (binaries/<platform>)
try:
    from fmpy import platform as _PLATFORM, platform_tuple as _PLATFORM_FMI3
except ImportError:  # pragma: no cover - every fmpy has them
    _PLATFORM, _PLATFORM_FMI3 = "linux64", "x86_64-linux"


_EXTRACTED = {}


def extracted(path):
    """The folder an FMU file is unpacked to, once per file and process.

    The master never unloads an FMU's library (``close`` frees the instance
    only): pythonfmu 0.7.0's library frees its global state twice when it is
    finalized (see fmus/native/python_loader.c), and when that happens while
    the interpreter lives on, a later garbage collection or the process exit
    crashes.  Unpacking each file once means that every later run of the same
    FMU reuses the library already loaded, so many runs in one process
    (tuning, Monte Carlo) do not pile up copies of it.
    """
    stat = os.stat(path)
    key = (os.path.realpath(path), stat.st_mtime_ns, stat.st_size)
    if key not in _EXTRACTED:
        check_archive(path)  # nothing unpacked that would land outside its folder
        if not _EXTRACTED:
            atexit.register(lambda: [shutil.rmtree(d, ignore_errors=True) for d in _EXTRACTED.values()])
        _EXTRACTED[key] = extract(path, unzipdir=tempfile.mkdtemp(prefix="cosim_fmu_"))
    return _EXTRACTED[key]


_FINALIZERS = set()


def _finalize_pythonfmu_early(dll):
    """Guard the process exit against a pythonfmu FMU without our shim.

    pythonfmu 0.7.0 frees its global state twice when its library is
    finalized at exit (see fmus/native/python_loader.c), which aborts the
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
    else:
        # an FMU of another host in this process (fmpy.simulate_fmu after a
        # run): the proxy hands us its messages too; fmpy would print them
        from fmpy.fmi2 import printLogMessage

        printLogMessage(env, instance, status, category, message)


_DISPATCH_LOG = fmi2CallbackLoggerTYPE(_dispatch_log)


class FMUInstance:
    """One loaded FMU: its model description, variables and slave."""

    def __init__(self, name, path):
        self.name, self.path = name, str(path)
        check_archive(self.path, f"{name}: {self.path}")
        try:
            self.md = read_model_description(self.path)
        except Exception as error:  # fmpy raises bare Exceptions for bad files
            raise ConfigurationError(f"{name}: cannot read {self.path}: {error}") from None
        if self.md.coSimulation is None:
            raise ConfigurationError(f"{name}: {self.path} is not a co-simulation FMU")
        #: FMI 3.0 (fmpy's FMU3Slave, fmi3* calls) or 2.0
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self._check_binary()
        self.variables = {v.name: v for v in self.md.modelVariables}
        # Arrays (FMI 3.0) are not wired or recorded: the systems connect scalars.
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output" and not _dimensions(v)]
        self.slave = None
        self.unzipdir = None
        #: the instance ended its last run terminated, so fmi2Reset may reuse it
        self.reusable = False

    def _check_binary(self):
        """Refuse, before anything runs, an FMU without a library for this machine."""
        import zipfile

        from fmpy import sharedLibraryExtension

        # FMI 3.0 names the platform folder by architecture and system (x86_64-linux)
        platform = _PLATFORM_FMI3 if self.fmi3 else _PLATFORM
        wanted = f"binaries/{platform}/{self.md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
        with zipfile.ZipFile(self.path) as archive:
            names = archive.namelist()
            # a pythonfmu FMU names its entry script in slavemodule.txt: without
            # the script its fmi2Instantiate can only refuse
            entry = (archive.read("resources/slavemodule.txt").decode("utf-8", "replace").strip()
                     if "resources/slavemodule.txt" in names else None)
        if wanted not in names:
            has = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
            raise ConfigurationError(f"{self.name}: {self.path} has no {wanted}, so it cannot run on this machine"
                                     f" ({'it has binaries for ' + ', '.join(has) if has else 'it has no binaries'})")
        if entry is not None and f"resources/{entry}.py" not in names:
            raise ConfigurationError(f"{self.name}: {self.path} has no resources/{entry}.py, the entry script its "
                                     f"resources/slavemodule.txt names: the archive is incomplete")

    def load(self, log):
        """Instantiate the FMU, or reset the instance a previous run left."""
        if self.slave is not None and self.reusable:
            self.reusable = False  # until this run ends well
            _LOGGERS[id(self)] = log
            self.slave.reset()
            return
        self.close()
        self.unzipdir = extracted(self.path)
        if self.fmi3:
            return self._load3(log)
        try:
            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                                   modelIdentifier=self.md.coSimulation.modelIdentifier,
                                   instanceName=self.name)
        except Exception as error:  # fmpy raises bare Exceptions: the library would not load
            raise LoadError(f"{self.name}: cannot load the library of {self.path}: {error}") from None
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
        try:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception:  # fmpy: "Failed to instantiate model"; the FMU's log says why
            self.slave = None
            raise LoadError(f"fmi2Instantiate of {self.path} returned NULL") from None

    def _load3(self, log):
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name)
        _finalize_pythonfmu_early(self.slave.dll)
        _LOGGERS[id(self)] = log
        # FMI 3.0's logger has no instance name, and fmpy instantiates with a
        # NULL instanceEnvironment: each instance gets a callback of its own.
        key, name = id(self), self.name.encode()

        def log_message(_env, status, category, message):
            _dispatch_log(key, name, status, category, message)
        try:
            self.slave.instantiate(loggingOn=True, logMessage=log_message)
        except Exception:  # fmpy: "Failed to instantiate FMU"; the FMU's log says why
            self.slave = None
            raise LoadError(f"fmi3InstantiateCoSimulation of {self.path} returned NULL") from None

    def enter_initialization(self, start_time, stop_time):
        if self.fmi3:
            self.slave.enterInitializationMode(startTime=start_time, stopTime=stop_time)
        else:
            self.slave.setupExperiment(startTime=start_time, stopTime=stop_time)
            self.slave.enterInitializationMode()

    def exit_initialization(self):
        self.slave.exitInitializationMode()

    def terminate(self):
        self.slave.terminate()

    def output_groups(self, outputs, fed=()):
        """``outputs`` as the master's array of current values holds them:
        grouped by the kind of their fmi2Get* call, so that each call reads
        straight into consecutive slots (``fed``: the outputs connected to an
        input, all alike here)."""
        return by_kind(outputs)

    def exchange(self, current, slots, groups, inputs, clock, h):
        """The instance's part of a communication step as prebuilt calls
        (:class:`cosim.exchange.Exchange`); ``inputs``: ``[(variable, slot), ...]``."""
        return Exchange(self.name, self.slave, current, slots, groups, by_kind(inputs, key=lambda vs: vs[0]),
                        clock, h, FMI3 if self.fmi3 else FMI2)

    def set(self, names_values):
        """Set variables by name; values are grouped by FMI type."""
        groups = {}
        for name, value in names_values:
            v = self.variables[name]
            groups.setdefault(v.type, ([], []))
            groups[v.type][0].append(v.valueReference)
            groups[v.type][1].append(value)
        for kind, (vrs, values) in groups.items():
            if kind == "Float64":
                self.slave.setFloat64(vrs, [float(x) for x in values])
            elif kind in ("Int32", "Int64"):
                getattr(self.slave, f"set{kind}")(vrs, [int(x) for x in values])
            elif kind == "Boolean" and self.fmi3:
                self.slave.setBoolean(vrs, [bool(x) for x in values])
            elif kind == "Real":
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
                # unload the library (see extracted).
                if self.fmi3:
                    self.slave.fmi3FreeInstance(self.slave.component)
                else:
                    self.slave.fmi2FreeInstance(self.slave.component)
            except Exception:
                pass
            self.slave = None
        self.unzipdir = None


def _dimensions(variable):
    return getattr(variable, "dimensions", None) or []


class FMUBackend:
    """The master's back-end of FMU files: each instance a :class:`FMUInstance`
    loaded through fmpy, its communication steps prebuilt ctypes calls
    (:mod:`cosim.exchange`), the current values one float array the FMUs'
    fmi2GetReal writes into."""
    #: what the master's messages call the instances
    noun = "FMUs"
    #: the exceptions of a failed instance (each carries ``instance`` when it knows whose call failed)
    errors = (FMICallException, LoadError)

    def instances(self, fmus):
        return {name: FMUInstance(name, path) for name, path in fmus.items()}

    def values(self, size):
        return np.zeros(size)

    def clock(self, start_time):
        """t_k, shared by every instance's fmi2DoStep of a step (a C double its calls pass by value)."""
        return ctypes.c_double(start_time)

    def recorder(self, data, current, keep):
        """``record(row)``: the recorded current values into ``data[row, 1:]``."""
        # a view made once; fancy indexing and one assignment cost a third of np.take(out=) per row
        rows, keep = data[:, 1:], np.array(keep, dtype=np.intp)

        def record(row):
            rows[row] = current[keep]
        return record


FMUS = FMUBackend()
