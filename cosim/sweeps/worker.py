"""One run, on a worker: what Dask imports by reference on the workers
(``run_batch``), so that nothing here may depend on the client's
``__main__``.  Each worker process keeps the FMU files the cluster sent and
one Master per configuration, its instances reset between runs."""
import atexit
import shutil
import tempfile
import threading
import time
from pathlib import Path
from typing import List, NamedTuple, Optional, Sequence

import numpy as np

from cosim.cases import GENERIC_METRICS, get_case
from cosim.master import Master
from quadpayload_util.errors import ConfigurationError
from cosim.system import STEP_SIZE


class RunConfig(NamedTuple):
    """What every run of a sweep shares, sent to the workers with each batch
    (so it holds only what pickles small: names, not the case's objects)."""
    #: the sweep's definition as JSON: runs with the same key share a Master
    key: str
    #: the system's wiring, as the master takes it
    connections: Sequence
    #: the instances in the order the master steps them
    order: Sequence[str]
    #: the master's algorithm (``--algorithm``)
    algorithm: str
    #: simulated seconds per run
    stop_time: float
    #: the case's name in cosim/cases.py, whose metrics a whole run is evaluated by
    case: str
    #: True when the run is the case's whole length (its own metrics), False
    #: with --stop-time (the generic metrics, which mean something for any length)
    whole: bool
    #: the outputs kept in series.h5, or None without save_series
    record: Optional[List[str]]
    #: the master's back-end: "fmpy" (the FMU files) or "python" (the pure
    #: components the files name: cosim.runner.Runner, the same rows to the bit)
    master: str = "fmpy"


class Row(NamedTuple):
    """One run's result, what the client turns into a line of runs.csv."""
    #: the run's index in the sweep
    index: int
    #: the run's wall time, seconds
    wall: float
    #: "" for a run that completed, else why it did not
    error: str
    #: the values of the configuration's metrics, in order, or None when
    #: the run recorded nothing to evaluate
    metrics: Optional[List[float]] = None
    #: ``time`` and the recorded outputs, one row per step (--save-series), or None
    series: Optional[np.ndarray] = None


_RUN_LOCK = threading.Lock()  # one run at a time per process: the FMUs share one interpreter
_FILES = {}  # SHA-256 -> the FMU file written from the bytes the cluster sent
_MASTERS = {}  # the configuration's key -> a Master whose instances are reset between runs
MASTERS = ("fmpy", "python")


_WORKER_FOLDER = []  # this worker process's private folder, made on first use


def _fmu_file(digest, data):
    if digest not in _FILES:
        if not _WORKER_FOLDER:
            # mkdtemp: a new folder of a name nobody can guess, mode 0700 (a
            # fixed name in the shared temporary folder could be a symlink
            # planted by another user); removed when the worker process ends.
            _WORKER_FOLDER.append(Path(tempfile.mkdtemp(prefix="cosim_sweep_")))
            atexit.register(shutil.rmtree, _WORKER_FOLDER[0], True)
        path = _WORKER_FOLDER[0] / f"{digest}.fmu"
        path.write_bytes(data)
        _FILES[digest] = path
    return _FILES[digest]


def run_batch(config: RunConfig, fmus, runs):
    """Runs ``[(index, parameters), ...]`` one after another on a worker: a list of Row."""
    return [run_one(config, fmus, index, parameters) for index, parameters in runs]


def _master(config, fmus):
    """The master of a configuration: over the FMU files the cluster sent, or
    over the pure components their names say (nothing written)."""
    if config.master == "python":
        from cosim.runner import Runner

        return Runner({name: file for name, (file, _, _) in fmus.items()}, config.connections, config.order,
                      STEP_SIZE, config.algorithm)
    if config.master != "fmpy":
        raise ConfigurationError(f"unknown master {config.master!r}; use one of {', '.join(MASTERS)}")
    paths = {name: _fmu_file(digest, data) for name, (_, digest, data) in fmus.items()}
    return Master(paths, config.connections, config.order, STEP_SIZE, config.algorithm, reuse_instances=True)


def run_one(config: RunConfig, fmus, index, parameters) -> Row:
    """One run on a worker: ``fmus`` is {instance: (file name, sha256, bytes)}.
    Returns the row's fields (and the recorded series, with --save-series)."""
    start = time.perf_counter()
    try:
        with _RUN_LOCK:
            key = (config.key, config.master, tuple(sorted((name, digest) for name, (_, digest, _) in fmus.items())))
            if key not in _MASTERS:
                _MASTERS[key] = _master(config, fmus)
            result = _MASTERS[key].run(config.stop_time, parameters)
    except Exception as error:  # not the FMUs' (they fail through result.error): still a row
        return Row(index, time.perf_counter() - start, f"{type(error).__name__}: {error}")
    if not len(result.data):
        return Row(index, result.wall_time, result.error or "")
    from cosim.cases import NotAvailable, evaluate

    metrics = get_case(config.case).metrics if config.whole else GENERIC_METRICS
    # one value per metric, in order: evaluate leaves out an optional metric the run's columns cannot give
    # (the table's columns are the metrics, so that one is NaN here)
    values = dict((metric, value) for metric, value, _ in evaluate(metrics, result.columns, result.data))
    values = [values.get(metric, NotAvailable(metric.label)) for metric in metrics]
    series = None
    if config.record is not None:
        keep = [result.columns.index(c) for c in ["time"] + config.record]
        series = np.ascontiguousarray(result.data[:, keep])
    return Row(index, result.wall_time, result.error or "", values, series)
