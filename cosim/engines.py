"""Run an SSP archive (see ``cosim/ssp.py``) in libcosim or in ecos.

Usage::

    columns, data = run_libcosim("case1.ssp", stop_time=30.0)
    columns, data = run_ecos("all.ssp", stop_time=30.0, parameter_set="case1")

Both return what our master records: ``columns`` is "time" followed by
"instance.variable" for every output of every FMU (instances in the SSD's
order, outputs in modelDescription order: the naming of our CSVs) and
``data`` a float array with one row per communication point t_0 = 0, t_1 =
h, ..., t_N = stop_time, the t = 0 row included (booleans as 0.0/1.0).  A
row holds the outputs the FMUs report after the step that ends at its time
point, i.e. before the engine feeds them to the inputs of the next step;
the t = 0 row holds the outputs after ``fmi2ExitInitializationMode``.

How both engines step (read from the sources of libcosim 0.11.2 and ecos
0.7.2, and confirmed by running them): every FMU steps from t_k on the
outputs of t_k, like our master's Jacobi mode.  They initialize differently
from our master, though: each enters initialization mode in every FMU,
applies the parameter set, copies outputs to inputs N times (N = number of
FMUs) while all FMUs are still *in* initialization mode, and only then exits
initialization mode in all of them, and copies the outputs once more before
the first step.  Our FMUs compute their outputs in
``fmi2ExitInitializationMode``, so what the copies made in initialization
mode carry are the outputs' start values (the plant's states as 0, not its
initial state), not the other FMUs' initial outputs: the estimator's first
update sees phi_l_meas = 0 and the controller's first command is computed
from a plant at rest.

Where the recorded values come from:

* libcosim: a time-series observer records every Real and Integer output
  at ``simulation_initialized`` (t = 0, after exit initialization mode and
  the transfer that follows it) and after each step.  It cannot observe
  booleans, so those are read from a last-value observer after each step;
  at t = 0, where no observer can be read before libcosim's first step
  (libcosimc initializes inside it), they are NaN.  The time column is
  libcosim's integer-nanosecond time point / 1e9.  libcosim passes t_k =
  (k h_ns)/1e9 and the step size t_{k+1} - t_k (in doubles) to fmi2DoStep.
* ecos: every output is read with ``get_real``/``get_integer``/``get_bool``
  after ``init()`` (t = 0) and after each ``step()``; the time column is
  ``get_time()`` (ecos adds the step size in floating point, so t_k can
  differ from k h in the last bits).

Why each run is in a child process by default (``isolated=True``): neither
engine survives an FMU that fails in initialization.  libcosim throws from a
worker thread, which calls std::terminate (SIGABRT), and ecos ignores every
fmi2Status, so it steps the failed FMU and crashes (SIGSEGV).  In a child
the crash becomes an :class:`EngineError` with the FMU's message where the
engine logged one.  ``isolated=False`` runs in this process (faster to
start, nothing to pickle; a failing FMU then takes the process with it).

Errors raise :class:`EngineError` (:class:`LibcosimError`,
:class:`EcosError`) with a message naming the engine, the time and the
cause; the rows completed before a failure are on the exception
(``columns``, ``data``).
"""
import ctypes
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from cosim import validate
from cosim.ssp import fmu_model_descriptions, parameter_set_names, read_connections
from cosim.system import ROOT, STEP_SIZE


class EngineError(RuntimeError):
    """An engine could not load or run the SSP; ``data`` holds the rows it completed."""

    def __init__(self, message, columns=None, data=None):
        super().__init__(message)
        self.columns = columns
        self.data = data


class LibcosimError(EngineError):
    pass


class EcosError(EngineError):
    pass


_ERRORS = {"libcosim": LibcosimError, "ecos": EcosError}


def _steps(stop_time, step_size, error):
    try:
        return validate.number_of_steps(0.0, stop_time, step_size)
    except ValueError as failure:
        raise error(str(failure)) from None


def _nanoseconds(step_size):
    """libcosim's clock counts integer nanoseconds."""
    step_ns = int(round(step_size * 1e9))
    if step_ns <= 0 or abs(step_ns - step_size * 1e9) > 1e-3:
        raise LibcosimError(f"step size {step_size!r} s is not a whole number of nanoseconds (libcosim's clock)")
    return step_ns


def _existing(ssp_path, error):
    path = Path(ssp_path)
    if not path.is_file():
        raise error(f"no such SSP file: {path}")
    return path.resolve()


def _check_finite(engine, error, columns, data, row, unrecorded=()):
    """Raise if an output of ``row`` is not finite, except the columns
    ``unrecorded`` (libcosim's booleans at t = 0, which are NaN by design)."""
    bad = ~np.isfinite(data[row, 1:])
    for column in unrecorded:
        bad[column - 1] = False
    if bad.any():
        names = [columns[1 + i] for i in np.flatnonzero(bad)]
        raise error(f"{engine}: non-finite output at t = {data[row, 0]:.6g} s: {', '.join(names[:6])}"
                    + (" ..." if len(names) > 6 else ""), columns, data[:row + 1].copy())


# -- the public functions: check the arguments here, run in a child -----------------------

def run_libcosim(ssp_path, stop_time, step_size=STEP_SIZE, *, isolated=True, timeout=None):
    """Run the SSP in libcosim's fixed-step algorithm from t = 0 to ``stop_time``.

    libcosim applies the *first* parameter set of each component (libcosimc
    has no way to choose one by name): write an archive with the case alone
    (``write_ssp(..., case_names=[name])``).  See the module doc for what is
    recorded when, and for ``isolated``; ``timeout`` (s) bounds an isolated run.
    """
    path = _existing(ssp_path, LibcosimError)
    _steps(stop_time, step_size, LibcosimError)
    _nanoseconds(step_size)
    if not isolated:
        return _run_libcosim_here(path, stop_time, step_size)
    return _run_in_child("libcosim", dict(ssp_path=str(path), stop_time=stop_time, step_size=step_size), timeout)


def run_ecos(ssp_path, stop_time, parameter_set, step_size=STEP_SIZE, *, isolated=True, timeout=None):
    """Run the SSP in ecos's fixed-step algorithm with the named parameter
    set (``None``: no set, the FMUs' start values) from t = 0 to ``stop_time``.

    ecos 0.7.2 ignores the fmi2Status of every FMI call (a failed
    ``fmi2DoStep`` goes unnoticed) and treats an unknown parameter-set name
    as no set at all, so both are checked here: the name must be a set of
    the SSD, and every output must stay finite.  See the module doc for
    what is recorded when, and for ``isolated``.
    """
    path = _existing(ssp_path, EcosError)
    _steps(stop_time, step_size, EcosError)
    if parameter_set is not None:
        known = sorted({name for names in parameter_set_names(path).values() for name in names})
        if parameter_set not in known:
            raise EcosError(f"{path} has no parameter set named {parameter_set!r}; "
                            f"it has {', '.join(known) if known else 'none'}")
    if not isolated:
        return _run_ecos_here(path, stop_time, parameter_set, step_size)
    return _run_in_child("ecos", dict(ssp_path=str(path), stop_time=stop_time,
                                      parameter_set=parameter_set, step_size=step_size), timeout)


# libcosim logs an FMU's messages as "[error]   [FMI status=error, category=...] text".
_LOGGED_ERROR = re.compile(r"\[(?:error|fatal)\]\s+(?:\[FMI status=\w+, category=[^\]]*\]\s*)?(.*)")


def _crash_message(engine, returncode, log):
    try:
        how = f"signal {signal.Signals(-returncode).name}" if returncode < 0 else f"exit status {returncode}"
    except ValueError:
        how = f"signal {-returncode}"
    logged = [m.group(1).strip() for m in map(_LOGGED_ERROR.search, log.splitlines()) if m]
    # pythonfmu adds a generic line after the model's own message; the model's explains.
    own = [m for m in logged if m and not m.startswith("Fatal py exception")]
    message = f"{engine} crashed the process running it ({how})"
    if own:
        return f"{message}; the FMU logged: {'; '.join(own[:3])}"
    if engine == "ecos":
        return (f"{message}.  ecos 0.7.2 does not check fmi2Status and does not pass the FMUs' log on, so an FMU "
                "that failed (a bad parameter in fmi2ExitInitializationMode, for one) is stepped anyway; run the "
                "SSP with run_libcosim or cosim.master to see the FMU's own message")
    tail = [line for line in log.splitlines() if line.strip()][-3:]
    return f"{message}: {' | '.join(tail) if tail else 'nothing logged'}"


def _run_in_child(engine, kwargs, timeout):
    """Run one engine in a fresh interpreter; return (columns, data) or raise
    the engine's error, whatever the child died of."""
    error = _ERRORS[engine]
    with tempfile.TemporaryDirectory(prefix=f"cosim_{engine}_") as workdir:
        out = Path(workdir) / "result.npz"
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
        command = [sys.executable, "-m", "cosim.engines", engine, json.dumps(kwargs), str(out)]
        try:
            child = subprocess.run(command, cwd=workdir, env=env, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise error(f"{engine}: no result after {timeout} s; the run was stopped") from None
        # Pass the engine's log on (libcosim writes it, FMU warnings included,
        # to stdout), as an in-process run would show it.
        sys.stdout.write(child.stdout)
        sys.stderr.write(child.stderr)
        if not out.exists():
            raise error(_crash_message(engine, child.returncode, child.stdout + "\n" + child.stderr))
        with np.load(out, allow_pickle=False) as result:
            columns = [str(c) for c in result["columns"]]
            data = result["data"]
            message = str(result["error"]) if "error" in result.files else None
    if message is not None:
        raise error(message, columns or None, data if columns else None)
    return columns, data


def _main(argv):
    """The child: ``python -m cosim.engines ENGINE JSON_KWARGS OUT.npz``."""
    engine, kwargs, out = argv[0], json.loads(argv[1]), argv[2]
    run = {"libcosim": _run_libcosim_here, "ecos": _run_ecos_here}[engine]
    try:
        columns, data = run(**kwargs)
        np.savez(out, columns=np.array(columns), data=data)
    except EngineError as exc:
        columns = exc.columns or []
        data = exc.data if exc.data is not None else np.empty((0, len(columns)))
        np.savez(out, columns=np.array(columns, dtype=str), data=data, error=np.array(str(exc)))
    return 0


# -- libcosim ------------------------------------------------------------------------

def _libcosim():
    try:
        from libcosimpy import CosimExecution, CosimLogging, CosimObserver
        from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
        from libcosimpy._internal import get_last_error_message, libcosimc, wrap_function
    except ImportError as error:
        raise LibcosimError(f"libcosim is not available: {error} (pip install libcosimpy)") from None
    return (CosimExecution.CosimExecution, CosimObserver.CosimObserver, CosimLogging,
            CosimVariableCausality, CosimVariableType, get_last_error_message, libcosimc, wrap_function)


def _run_libcosim_here(ssp_path, stop_time, step_size):
    """run_libcosim in this process (see there; it checks the arguments)."""
    (CosimExecution, CosimObserver, CosimLogging, Causality, VariableType,
     last_error, libcosimc, wrap_function) = _libcosim()
    path = Path(ssp_path)
    n = _steps(stop_time, step_size, LibcosimError)
    step_ns = _nanoseconds(step_size)
    # libcosim logs every SSP parameter that cannot be applied as a warning;
    # keep those, drop the per-FMU info messages.
    CosimLogging.log_output_level(CosimLogging.CosimLogLevel.WARNING)
    _, components = read_connections(path, validate=False)

    try:
        execution = CosimExecution.from_ssp_file(str(path), step_size=step_ns)
    except AssertionError:  # libcosimpy asserts on a NULL execution, without libcosim's reason
        raise LibcosimError(f"libcosim cannot load {path}: {last_error()}") from None
    if not getattr(execution, "_CosimExecution__ptr", True):  # the same under python -O
        raise LibcosimError(f"libcosim cannot load {path}: {last_error()}")

    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    if sorted(index) != sorted(components):
        raise LibcosimError(f"libcosim loaded the instances {sorted(index)}, the SSD has {sorted(components)}")
    columns, observed, booleans = ["time"], [], []
    for instance in components:
        for v in execution.slave_variables(index[instance]):
            if Causality(v.causality) is not Causality.OUTPUT:
                continue
            kind = VariableType(v.type)
            column = len(columns)
            columns.append(f"{instance}.{v.name.decode()}")
            if kind in (VariableType.REAL, VariableType.INTEGER):
                observed.append((column, index[instance], v.reference, kind))
            elif kind is VariableType.BOOLEAN:
                booleans.append((column, index[instance], v.reference))
            else:
                raise LibcosimError(f"{columns[-1]}: cannot record a {kind.name} output")

    # The default time-series buffer is 10 000 samples: size it for the run.
    series = CosimObserver.create_time_series(buffer_size=n + 1)
    last = CosimObserver.create_last_value()
    if not (execution.add_observer(series) and execution.add_observer(last)):
        raise LibcosimError(f"libcosim: cannot add observers: {last_error()}")
    for column, slave, reference, kind in observed:
        if not series.start_time_series(slave, reference, kind):
            raise LibcosimError(f"libcosim: cannot observe {columns[column]}: {last_error()}")

    data = np.full((n + 1, len(columns)), np.nan)
    by_slave = {}
    for column, slave, reference in booleans:
        by_slave.setdefault(slave, ([], []))
        by_slave[slave][0].append(column)
        by_slave[slave][1].append(reference)

    def samples(row_count):
        # libcosimpy's time_series_real_samples drops one sample when step 0
        # is among them (it counts step number 0 as "no sample"), so call
        # libcosimc directly.
        times = (ctypes.c_int64 * row_count)()
        steps = (ctypes.c_int64 * row_count)()
        for column, slave, reference, kind in observed:
            c_type = ctypes.c_double if kind is VariableType.REAL else ctypes.c_int
            suffix = "real" if kind is VariableType.REAL else "integer"
            values = (c_type * row_count)()
            get = wrap_function(lib=libcosimc(), funcname=f"cosim_observer_slave_get_{suffix}_samples",
                                argtypes=[ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32, ctypes.c_int64,
                                          ctypes.c_size_t, c_type * row_count, ctypes.c_int64 * row_count,
                                          ctypes.c_int64 * row_count],
                                restype=ctypes.c_int64)
            got = get(ctypes.cast(series.ptr(), ctypes.c_void_p), slave, reference, 0, row_count,
                      values, steps, times)
            if got != row_count or list(steps) != list(range(row_count)):
                raise LibcosimError(f"libcosim: the time series of {columns[column]} has {got} of the "
                                    f"{row_count} samples expected")
            data[:row_count, column] = values[:]
        data[:row_count, 0] = np.array(times[:], dtype=float) / 1e9

    k = 0
    try:
        for k in range(n):
            if not execution.step(1):
                raise LibcosimError(f"libcosim failed in the step from t = {k * step_size:.6g} s: {last_error()}")
            for slave, (cols, refs) in by_slave.items():
                data[k + 1, cols] = np.array(last.last_boolean_values(slave, refs), dtype=float)
        samples(n + 1)
        boolean_columns = [column for column, _, _ in booleans]
        for row in range(n + 1):
            _check_finite("libcosim", LibcosimError, columns, data, row, boolean_columns if row == 0 else ())
    except LibcosimError as error:
        if error.data is None:
            completed = k + 1  # rows t_0 .. t_k
            try:
                samples(completed)
                error.columns, error.data = columns, data[:completed].copy()
            except LibcosimError:
                pass
        raise
    finally:
        del execution  # frees the FMU instances now, not whenever the collector runs
    return columns, data


# -- ecos ----------------------------------------------------------------------------

def load_tbb():
    """Load the ``libtbb.so.12`` of PyPI's ``tbb`` wheel (installed into the
    environment's ``lib/``, which the loader does not search) with global
    symbols, so that ecospy's native library finds it without Debian's
    libtbb12.  Does nothing when the wheel is not installed (a system
    libtbb then serves); returns the path loaded, or None."""
    from importlib import metadata

    try:
        files = metadata.distribution("tbb").files or []
    except metadata.PackageNotFoundError:
        return None
    for file in files:
        if file.name == "libtbb.so.12":
            path = Path(file.locate()).resolve()
            if path.is_file():
                ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
                return path
    return None


def import_ecospy():
    """ecospy's ``EcosLib`` and ``EcosSimulation``, libtbb loaded first
    (:func:`load_tbb`); import ecospy only through this."""
    load_tbb()
    try:
        from ecospy import EcosLib, EcosSimulation
    except ImportError as error:
        raise EcosError(f"ecos is not available: {error} (pip install ecospy tbb)") from None
    except OSError as error:  # libecosc.so links libtbb.so.12
        raise EcosError(f"ecos cannot load its library: {error} (pip install tbb)") from None
    return EcosLib, EcosSimulation


def _run_ecos_here(ssp_path, stop_time, parameter_set, step_size):
    """run_ecos in this process (see there; it checks the arguments)."""
    EcosLib, EcosSimulation = import_ecospy()
    path = Path(ssp_path)
    n = _steps(stop_time, step_size, EcosError)
    # ecospy lists no variables: take the outputs from the modelDescriptions in the archive.
    columns, readers = ["time"], []
    for instance, md in fmu_model_descriptions(path).items():
        for v in md.modelVariables:
            if v.causality != "output":
                continue
            columns.append(f"{instance}.{v.name}")
            if v.type not in ("Real", "Integer", "Boolean"):
                raise EcosError(f"{columns[-1]}: cannot record a {v.type} output")
            readers.append((v.type, f"{instance}::{v.name}"))  # ecos names a variable instance::variable

    EcosLib.set_log_level("warn")
    try:
        simulation = EcosSimulation(step_size=float(step_size), ssp_path=str(path))
    except Exception as error:  # ecospy raises a bare Exception with ecos's message
        raise EcosError(f"ecos cannot load {path}: {error}") from None
    data = np.full((n + 1, len(columns)), np.nan)
    getters = {"Real": simulation.get_real, "Integer": simulation.get_integer, "Boolean": simulation.get_bool}
    rows = 0

    def record(row):
        data[row, 0] = simulation.get_time()
        for i, (kind, identifier) in enumerate(readers, start=1):
            data[row, i] = float(getters[kind](identifier))
        _check_finite("ecos", EcosError, columns, data, row)

    try:
        if not simulation.init(start_time=0.0, parameter_set=parameter_set):
            raise EcosError(f"ecos failed to initialize {path}: {EcosLib.get_last_error()}")
        record(0)
        rows = 1
        for k in range(n):
            t = simulation.step(1)
            expected = (k + 1) * step_size
            if not abs(t - expected) <= 1e-9 * max(1.0, expected):
                raise EcosError(f"ecos: the step from t = {k * step_size:.6g} s ended at t = {t!r}")
            record(k + 1)
            rows = k + 2
        simulation.terminate()
    except Exception as error:
        # ecospy raises bare Exceptions carrying ecos's last error message.
        message = str(error) if isinstance(error, EcosError) else f"ecos: {error}"
        raise EcosError(message, columns, data[:rows].copy()) from None
    finally:
        simulation.free()
    return columns, data


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
