"""libcosim (PyPI libcosimpy) running an SSP in this process."""
import ctypes
from pathlib import Path

import numpy as np

from cosim.ssp import read_connections

from .common import LibcosimError, _check_finite, _nanoseconds, _steps, _stop_if_interrupted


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
            _stop_if_interrupted(LibcosimError, k * step_size)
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
