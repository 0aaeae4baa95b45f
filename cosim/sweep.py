"""Monte Carlo and parameter sweeps over a case, on Dask distributed:
``python cosim/sweep.py case1 --runs 1000 --vary plant.m_l=uniform:0.3:0.7``.

Each run is the case through the project's master with some parameters
varied: ``--vary INSTANCE.NAME=SPEC`` with SPEC one of ``uniform:a:b``,
``normal:mean:std``, ``choice:v1,v2,...`` (random, drawn per run) and
``grid:a:b:n`` (grids combine as a full factorial; each grid point gets
``--runs`` random runs, default 1 with grids).  Unless varied explicitly,
every Integer parameter named ``noise_seed`` gets its own value per run,
derived from ``--seed`` and the run's index, so that the sweep is one
reproducible object.  ``--set``, ``--swap``, ``--estimator``, ``--plant``,
``--algorithm``, ``--stop-time`` and ``--fmus`` mean what they mean in run.py.

Writes into ``--out`` (default ``results/sweep-<case>/``): ``runs.csv`` (one
row per run, in index order: the varied values, the seeds, every metric of
the case, whether each bound holds, the wall time and the error of a failed
run), ``sweep.png``, ``sweep.json`` (the sweep's definition, for
``--resume``), ``journal.jsonl`` (each result as it arrived) and, with
``--save-series``, ``series.h5`` (each run's recorded outputs).  Prints the
share of runs that meet every bound and each bound, and the worst run of
each metric with the ``python cosim/run.py`` command that reproduces it.

Runs go to a local cluster of ``--workers`` processes (default: the CPUs) or
to an existing cluster (``--scheduler tcp://host:8786``).  The FMU files reach
the workers as bytes through the cluster, cached per worker process by their
SHA-256; each worker process loads each FMU once and resets its instances
between runs (the master's ``reuse_instances``).  Exit status: 0 when every
run was done (failed runs included), 1 when interrupted or when a file could
not be written (runs.csv and the journal then hold whole rows of the runs
done), 2 for a bad sweep specification or a folder this command may not use
(another sweep's, a sweep without --resume or --overwrite, a --resume that
is not the sweep's), before anything in the folder is touched.  See the
README's "Exit statuses".
"""
import argparse
import atexit
import collections
import csv
import hashlib
import io
import itertools
import json
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import NamedTuple, Tuple

import numpy as np

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim.cases import GENERIC_METRICS, get_case  # noqa: E402
from cosim.master import ConfigurationError, Master, number_of_steps  # noqa: E402
from cosim.files import WriteError, append_line, atomic_path, copy_file, write_text  # noqa: E402
from cosim.results import OutputError, output_folder  # noqa: E402
from cosim.run import (add_run_options, ensure_fmus, merge, parse_record, parse_set, parse_swap,  # noqa: E402
                       parse_value, system_connections)
from cosim.ssp import SSPError  # noqa: E402
from cosim.system import STEP_SIZE, get_system  # noqa: E402

SEED_PARAMETER = "noise_seed"
DISTRIBUTIONS = ("uniform", "normal", "choice", "grid")


# -- the sweep's definition ----------------------------------------------------------------

class Vary(NamedTuple):
    """One varied parameter: ``kind`` in DISTRIBUTIONS, ``args`` its numbers."""
    target: str  # "instance.name"
    kind: str
    args: Tuple

    @property
    def values(self):
        """A grid's points."""
        return [self.point(i) for i in range(self.size)]

    @property
    def size(self):
        """A grid's number of points."""
        return self.args[2]

    def point(self, i):
        """A grid's point ``i``, without the list of them all (a 10^7-point
        grid would cost seconds a run); the same arithmetic as ``values``."""
        a, b, n = self.args
        return a if n == 1 else a + (b - a) * i / (n - 1)


def parse_vary(item):
    """``"plant.m_l=uniform:0.3:0.7"`` -> Vary; ConfigurationError naming the problem."""
    target, eq, spec = item.partition("=")
    instance, dot, name = target.partition(".")
    if not eq or not dot or not instance or not name:
        raise ConfigurationError(f"--vary {item!r}: expected instance.name=distribution, e.g. plant.m_l=uniform:0.3:0.7")
    kind, _, rest = spec.partition(":")
    if kind not in DISTRIBUTIONS:
        raise ConfigurationError(f"--vary {item!r}: unknown distribution {kind!r}; use one of "
                                 "uniform:a:b, normal:mean:std, choice:v1,v2,..., grid:a:b:n")

    def numbers(texts, what):
        try:
            return [float(t) for t in texts]
        except ValueError:
            raise ConfigurationError(f"--vary {item!r}: {kind} needs {what}, got {rest!r}") from None

    if kind == "choice":
        texts = [t for t in rest.split(",")]
        if not rest or any(not t.strip() for t in texts):
            raise ConfigurationError(f"--vary {item!r}: choice needs values v1,v2,..., got {rest!r}")
        try:
            args = tuple(parse_value(t) for t in texts)
        except ValueError as bad:
            raise ConfigurationError(f"--vary {item!r}: choice value {bad.args[0]!r} is not a number or true/false") from None
        return Vary(target, kind, args)
    parts = rest.split(":") if rest else []
    if kind == "grid":
        if len(parts) != 3:
            raise ConfigurationError(f"--vary {item!r}: grid needs a:b:n, got {rest!r}")
        a, b = numbers(parts[:2], "numbers a:b:n")
        try:
            n = int(parts[2])
        except ValueError:
            raise ConfigurationError(f"--vary {item!r}: grid's n must be a whole number, got {parts[2]!r}") from None
        if n < 1:
            raise ConfigurationError(f"--vary {item!r}: grid's n must be at least 1, got {n}")
        return Vary(target, kind, (a, b, n))
    if len(parts) != 2:
        raise ConfigurationError(f"--vary {item!r}: {kind} needs two numbers "
                                 f"({'a:b' if kind == 'uniform' else 'mean:std'}), got {rest!r}")
    a, b = numbers(parts, "two numbers")
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ConfigurationError(f"--vary {item!r}: the numbers must be finite")
    if kind == "uniform" and not a < b:
        raise ConfigurationError(f"--vary {item!r}: uniform needs a < b, got {a:g} and {b:g}")
    if kind == "normal" and not b >= 0:
        raise ConfigurationError(f"--vary {item!r}: normal's std must be >= 0, got {b:g}")
    return Vary(target, kind, (a, b))


class Sweep:
    """What every run of the sweep is, computed from its index alone (so the
    client holds no list of runs, and any worker count gives the same runs)."""

    def __init__(self, varies, seed, runs, seed_targets):
        self.varies, self.seed = list(varies), int(seed)
        self.grids = [v for v in self.varies if v.kind == "grid"]
        self.random = [v for v in self.varies if v.kind != "grid"]
        self.seed_targets = list(seed_targets)  # "instance.noise_seed" not varied explicitly
        self.runs = runs if runs is not None else 1
        self.points = math.prod(v.size for v in self.grids)
        self.size = self.points * self.runs

    def values(self, index):
        """{"instance.name": value} of the run: its varied values, then its seeds."""
        point, _ = divmod(index, self.runs)
        out = {}
        for vary, value in zip(self.grids, _grid_point(self.grids, point)):
            out[vary.target] = value
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(index,))))
        for vary in self.random:
            if vary.kind == "uniform":
                out[vary.target] = float(rng.uniform(*vary.args))
            elif vary.kind == "normal":
                out[vary.target] = float(rng.normal(*vary.args))
            else:
                out[vary.target] = vary.args[int(rng.integers(len(vary.args)))]
        for k, target in enumerate(self.seed_targets):
            state = np.random.SeedSequence(self.seed, spawn_key=(index, k + 1)).generate_state(1)[0]
            out[target] = int(state % 2**31)  # an FMI Integer, >= 0
        return {target: out[target] for target in self.columns}

    @property
    def columns(self):
        return [v.target for v in self.varies] + self.seed_targets


def _grid_point(grids, point):
    """The values of grid point ``point`` (the last --vary grid varies fastest)."""
    values = []
    for vary in reversed(grids):
        point, i = divmod(point, vary.size)
        values.append(vary.point(i))
    return list(reversed(values))


# -- one run, on a worker ---------------------------------------------------------------------

_RUN_LOCK = threading.Lock()  # one run at a time per process: the FMUs share one interpreter
_FILES = {}  # SHA-256 -> the FMU file written from the bytes the cluster sent
_MASTERS = {}  # the configuration's key -> a Master whose instances are reset between runs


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


def run_batch(config, fmus, runs):
    """Runs ``[(index, parameters), ...]`` one after another on a worker."""
    return [run_one(config, fmus, index, parameters) for index, parameters in runs]


def run_one(config, fmus, index, parameters):
    """One run on a worker: ``fmus`` is {instance: (file name, sha256, bytes)}.
    Returns the row's fields (and the recorded series, with --save-series)."""
    start = time.perf_counter()
    try:
        with _RUN_LOCK:
            key = (config["key"], tuple(sorted((name, digest) for name, (_, digest, _) in fmus.items())))
            if key not in _MASTERS:
                paths = {name: _fmu_file(digest, data) for name, (_, digest, data) in fmus.items()}
                _MASTERS[key] = Master(paths, config["connections"], config["order"], STEP_SIZE,
                                       config["algorithm"], reuse_instances=True)
            result = _MASTERS[key].run(config["stop_time"], parameters)
    except Exception as error:  # not the FMUs' (they fail through result.error): still a row
        return dict(index=index, wall=time.perf_counter() - start, error=f"{type(error).__name__}: {error}",
                    metrics=None, series=None)
    row = dict(index=index, wall=result.wall_time, error=result.error or "", metrics=None, series=None)
    if len(result.data):
        from cosim.cases import evaluate

        metrics = get_case(config["case"]).metrics if config["whole"] else GENERIC_METRICS
        row["metrics"] = [value for _, value, _ in evaluate(metrics, result.columns, result.data)]
        if config["record"] is not None:
            keep = [result.columns.index(c) for c in ["time"] + config["record"]]
            row["series"] = np.ascontiguousarray(result.data[:, keep])
    return row


# -- the table ------------------------------------------------------------------------------------

def _text(value):
    """A cell: integers and booleans as such, reals exactly (repr)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


class Table:
    """runs.csv in index order (a reorder buffer holds runs that arrive
    early) and journal.jsonl, every result as it arrives (for --resume).

    Both grow by whole lines, each one ``write`` (cosim/files.py,
    ``append_line``): a reader finds complete rows, and a crash leaves at
    most the last line cut short, which --resume drops and does again.
    ``done``: the runs already in the journal (--resume), ``valid(index,
    cells)`` tells which of them still count."""

    def __init__(self, out, header, metrics, resume, size, valid=None):
        self.csv_path, self.journal_path = out / "runs.csv", out / "journal.jsonl"
        self.header, self.metrics = header, metrics
        self.pending, self.next = {}, 0
        self.done = set()
        records = read_journal(self.journal_path, size, len(header)) if resume else []
        for index, cells in records:
            if valid is None or valid(index, cells):
                self.pending[index] = cells
                self.done.add(index)
        # The journal is rewritten with what is kept (a truncated last line
        # dropped), whole, then appended to; runs.csv is rebuilt from it.
        write_text(self.journal_path, "".join(json.dumps(dict(index=i, cells=self.pending[i])) + "\n"
                                              for i in sorted(self.pending)))
        write_text(self.csv_path, self._line(header))
        self.csv = os.open(self.csv_path, os.O_WRONLY | os.O_APPEND)
        self.journal = os.open(self.journal_path, os.O_WRONLY | os.O_APPEND)
        self._flush_in_order()

    @staticmethod
    def _line(cells):
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(cells)
        return buffer.getvalue()

    def add(self, index, cells):
        append_line(self.journal, json.dumps(dict(index=index, cells=cells)), self.journal_path, sync=False)
        self.done.add(index)
        self.pending[index] = cells
        self._flush_in_order()

    def _flush_in_order(self):
        while self.next in self.pending:
            append_line(self.csv, self._line(self.pending.pop(self.next))[:-1], self.csv_path, sync=False)
            self.next += 1

    def close(self):
        """Write every completed run, in index order (with gaps if the sweep
        was interrupted), so that runs.csv holds all of them."""
        try:
            for index in sorted(self.pending):
                append_line(self.csv, self._line(self.pending[index])[:-1], self.csv_path, sync=False)
            self.pending.clear()
            for fd in (self.csv, self.journal):
                os.fsync(fd)
        finally:
            os.close(self.csv)
            os.close(self.journal)


class JournalError(ConfigurationError):
    """journal.jsonl holds a line --resume cannot trust."""


def read_journal(path, size, width):
    """The ``(index, cells)`` of each line of the journal; a last line
    without its newline (what a crash in the middle of a write leaves) is
    dropped, to be done again; any other bad line is refused with its
    number, since it was not written by a sweep of this definition."""
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    if lines[-1] != b"":
        lines = lines[:-1]  # cut short by a crash: done again
    else:
        lines = lines[:-1]
    records = []
    for number, line in enumerate(lines, start=1):
        where = f"{path}, line {number}"
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise JournalError(f"{where}: not a JSON record ({error.msg if hasattr(error, 'msg') else error}); "
                               "the journal is not this sweep's: start again with --overwrite") from None
        index = record.get("index") if isinstance(record, dict) else None
        cells = record.get("cells") if isinstance(record, dict) else None
        if type(index) is not int:
            raise JournalError(f"{where}: the index {index!r} is not a whole number; start again with --overwrite")
        if not 0 <= index < size:
            raise JournalError(f"{where}: run {index} is not a run of this sweep (0 to {size - 1}); "
                               "start again with --overwrite")
        if not (isinstance(cells, list) and len(cells) == width and all(isinstance(c, str) for c in cells)):
            raise JournalError(f"{where}: run {index}'s row is not {width} text cells; start again with --overwrite")
        if cells[0] != str(index):
            raise JournalError(f"{where}: run {index}'s row says it is run {cells[0]!r}")
        records.append((index, cells))
    return records


def row_cells(sweep, metrics, row):
    values = sweep.values(row["index"])
    cells = [str(row["index"])] + [_text(values[c]) for c in sweep.columns]
    bounded = [m for m in metrics if m.bound is not None]
    if row["metrics"] is None:
        cells += ["nan"] * len(metrics) + [""] * len(bounded) + ["false"]
    else:
        by_metric = dict(zip(metrics, row["metrics"]))
        cells += [_text(v) for v in row["metrics"]]
        oks = [bool(not math.isnan(by_metric[m]) and m.holds(by_metric[m])) for m in bounded]
        cells += [_text(ok) for ok in oks] + [_text(not row["error"] and all(oks))]
    return cells + [f"{row['wall']:.6f}", row["error"]]


def header_of(sweep, metrics):
    return (["index"] + sweep.columns + [m.label for m in metrics]
            + [f"ok: {m.label}" for m in metrics if m.bound is not None] + ["all ok", "wall time s", "error"])


# -- the command ----------------------------------------------------------------------------------

def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case", help="a case of cosim/cases.py")
    parser.add_argument("--runs", type=int, default=None,
                        help="random runs (per grid point, with grids); default 1 with grids")
    parser.add_argument("--vary", action="append", default=[], metavar="INSTANCE.NAME=SPEC",
                        help="uniform:a:b, normal:mean:std, choice:v1,v2,... or grid:a:b:n (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws and of the runs' noise seeds (default 0)")
    add_run_options(parser)
    parser.add_argument("--out", default=None, help="output folder (default: results/sweep-<case>)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes of the local cluster (default: the CPUs)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="use an existing Dask cluster, e.g. tcp://head-node:8786")
    parser.add_argument("--save-series", action="store_true", help="keep each run's recorded outputs in series.h5")
    parser.add_argument("--record", metavar="INSTANCE.VARIABLE,...",
                        help="with --save-series: the outputs to keep (default: every output)")
    parser.add_argument("--resume", action="store_true",
                        help="do only the runs missing from --out (the same command: checked against its sweep.json)")
    parser.add_argument("--overwrite", action="store_true",
                        help="start again in an --out that holds a sweep (otherwise refused)")
    parser.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT, metavar="SECONDS",
                        help=f"how long to wait for --scheduler to answer (default {CONNECT_TIMEOUT:g} s)")
    parser.add_argument("--no-plot", action="store_true", help="no sweep.png")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser.parse_args(argv)


def plan(args):
    """Everything checked before any worker starts: returns the sweep's pieces."""
    case = get_case(args.case)
    system = get_system(case.system)
    estimator = system.variant(args.estimator, args.plant)[0][1]
    fixed = parse_set(args.set)
    varies = [parse_vary(item) for item in args.vary]
    if args.runs is not None and args.runs < 1:
        raise ConfigurationError(f"--runs must be at least 1, got {args.runs}")
    if args.workers is not None and args.workers < 1:
        raise ConfigurationError(f"--workers must be at least 1, got {args.workers}")
    if not (math.isfinite(args.connect_timeout) and args.connect_timeout > 0):
        raise ConfigurationError(f"--connect-timeout must be a finite number of seconds > 0, got {args.connect_timeout!r}")
    if args.workers is not None and args.scheduler:
        raise ConfigurationError("--workers starts a local cluster; --scheduler uses an existing one: not both")
    targets = [v.target for v in varies]
    twice = sorted({t for t in targets if targets.count(t) > 1})
    if twice:
        raise ConfigurationError(f"--vary {', '.join(twice)}: varied twice")
    fixed_targets = {f"{i}.{n}" for i, values in fixed.items() for n in values}
    both = sorted(fixed_targets & set(targets))
    if both:
        raise ConfigurationError(f"{', '.join(both)}: both --set and --vary")
    stop_time = case.stop_time if args.stop_time is None else args.stop_time
    number_of_steps(0.0, stop_time, STEP_SIZE)
    if args.record is not None and not args.save_series:
        raise ConfigurationError("--record chooses the outputs --save-series keeps: use it with --save-series")
    fmu_dir = Path(args.fmus).resolve()
    files = sorted(set(system.fmu_files(estimator, args.plant).values()))
    ensure_fmus(fmu_dir, system, files)
    fmus = dict(system.fmu_paths(fmu_dir, estimator, args.plant), **parse_swap(args.swap, list(system.fmus)))
    connections = system_connections(fmu_dir, system, estimator, args.plant)
    checker = Master(fmus, connections, system.order, STEP_SIZE, args.algorithm)  # reads the modelDescriptions only
    variables = {name: component.variables for name, component in checker.components.items()}
    for vary in varies:
        instance, name = vary.target.split(".", 1)
        v = variables.get(instance, {}).get(name)
        if v is not None and v.type in ("Integer", "Enumeration"):
            values = vary.values if vary.kind == "grid" else vary.args
            if vary.kind in ("uniform", "normal") or any(float(x) != int(x) for x in values):
                raise ConfigurationError(f"--vary {vary.target}: an Integer parameter takes whole numbers: "
                                         "use choice or a grid of whole numbers")
    seed_targets = [f"{name}.{SEED_PARAMETER}" for name in system.order
                    if SEED_PARAMETER in variables[name] and f"{name}.{SEED_PARAMETER}" not in set(targets) | fixed_targets]
    sweep = Sweep(varies, args.seed, args.runs, seed_targets)
    if sweep.runs > 1 and not sweep.random and not seed_targets:
        raise ConfigurationError(f"--runs {sweep.runs}: nothing varies from run to run (no random --vary, and no "
                                 f"{SEED_PARAMETER} left to vary): the runs would all be the same")
    sample = merge(merge(case.parameters, fixed), _nested(sweep.values(0)))
    checker.check_parameters(sample)
    record = None
    if args.save_series:
        outputs = [f"{name}.{v.name}" for name in system.order for v in checker.components[name].outputs]
        record = parse_record(args.record) if args.record else outputs
        missing = [r for r in record if r not in outputs]
        if missing:
            raise ConfigurationError(f"--record: {', '.join(missing)}: not an output of any instance")
    metrics = case.metrics if args.stop_time is None else GENERIC_METRICS
    out = output_folder(args.out or f"results/sweep-{args.case}")
    return dict(case=case, system=system, estimator=estimator, fixed=fixed, sweep=sweep, fmus=fmus,
                connections=connections, stop_time=stop_time, metrics=metrics, record=record, out=out,
                fmu_dir=fmu_dir)


def _nested(flat):
    out = {}
    for target, value in flat.items():
        instance, name = target.split(".", 1)
        out.setdefault(instance, {})[name] = value
    return out


def definition(args, p):
    """What makes two sweeps the same sweep (checked by --resume)."""
    digests = {name: hashlib.sha256(Path(path).read_bytes()).hexdigest() for name, path in p["fmus"].items()}
    return dict(case=args.case, vary=args.vary, seed=args.seed, runs=p["sweep"].runs, set=args.set,
                stop_time=p["stop_time"], estimator=p["estimator"], plant=args.plant, algorithm=args.algorithm,
                fmus=digests, record=p["record"])


def reproduce_command(args, p, values):
    """The run.py command line of one run of the sweep."""
    parts = ["python", "cosim/run.py", args.case]
    for item in args.set:
        parts += ["--set", item]
    for target, value in values.items():
        parts += ["--set", f"{target}={_text(value)}"]
    if args.stop_time is not None:
        parts += ["--stop-time", repr(args.stop_time)]
    if args.estimator:
        parts += ["--estimator", args.estimator]
    if args.plant:
        parts += ["--plant", args.plant]
    if args.algorithm != "gauss-seidel":
        parts += ["--algorithm", args.algorithm]
    for item in args.swap:
        parts += ["--swap", item]
    if Path(args.fmus).resolve() != Path(add_run_defaults()["fmus"]).resolve():
        parts += ["--fmus", args.fmus]
    return " ".join(parts)


def add_run_defaults():
    parser = argparse.ArgumentParser()
    add_run_options(parser)
    return vars(parser.parse_args([]))


#: seconds to wait for a --scheduler to answer (--connect-timeout)
CONNECT_TIMEOUT = 30.0
#: how many times a run may take its worker process down before it is a failed row
WORKER_DEATHS = 3


def _probe_scheduler(address, timeout):
    """A Dask scheduler sends its handshake as soon as a client connects;
    a server that says nothing (an HTTP server, say) would keep Dask's
    client waiting for ever, whatever its timeout.  Raise ConfigurationError
    unless ``address`` (tcp://host:port) answers within ``timeout`` s."""
    import socket

    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
    except (ValueError, TypeError) as error:
        raise ConfigurationError(f"--scheduler {address}: not an address ({error}); give the address the "
                                 "scheduler printed, e.g. tcp://head-node:8786") from None
    if scheme != "tcp":
        return
    try:
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as error:
        raise ConfigurationError(f"--scheduler {address}: cannot connect ({error}); give the address the "
                                 "scheduler printed, e.g. tcp://head-node:8786") from None
    try:
        with socket.create_connection((host, port), timeout=timeout) as connection:
            connection.settimeout(timeout)
            first = connection.recv(1)
    except socket.timeout:
        raise ConfigurationError(f"--scheduler {address}: something listens there but sent nothing in "
                                 f"{timeout:g} s: not a Dask scheduler (--connect-timeout to wait longer)") from None
    except OSError as error:
        raise ConfigurationError(f"--scheduler {address}: cannot connect ({error.strerror or error}); give the "
                                 "address the scheduler printed, e.g. tcp://head-node:8786") from None
    if not first:
        raise ConfigurationError(f"--scheduler {address}: the server there closed the connection: not a Dask scheduler")


def start_client(args):
    import dask
    from distributed import Client, LocalCluster

    timeout = args.connect_timeout
    if args.scheduler:
        _probe_scheduler(args.scheduler, timeout)
        try:
            return Client(args.scheduler, timeout=f"{timeout}s"), None
        except (ValueError, OSError, TimeoutError) as error:  # a malformed address, or nobody listening there
            raise ConfigurationError(f"--scheduler {args.scheduler}: cannot connect ({error}); give the "
                                     "address the scheduler printed, e.g. tcp://head-node:8786") from None
    # Ctrl-C is the client's to handle: the worker processes, started while
    # SIGINT is ignored, keep ignoring it and are closed by the client.
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        # A run that takes its worker down is tried this many times in all,
        # then given up (KilledWorker): see execute.
        with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_DEATHS - 1}):
            cluster = LocalCluster(n_workers=args.workers or os.cpu_count(), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
    finally:
        signal.signal(signal.SIGINT, handler)
    return Client(cluster), cluster


class SweepLock:
    """``<out>/.sweep.lock``: one sweep at a time per folder.  An advisory
    lock (flock) that the kernel releases when its process ends, however it
    ends, so a dead sweep's lock never blocks the next; the file holds the
    holder's PID and host for the message."""

    def __init__(self, folder):
        import fcntl

        self.path = Path(folder) / ".sweep.lock"
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(self.fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(self.fd)
            raise ConfigurationError(f"--out {folder}: another sweep is writing into it ({holder}); wait for it "
                                     "to end, or choose another --out") from None
        import socket

        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"PID {os.getpid()} on {socket.gethostname()}\n".encode(), 0)

    def release(self):
        if self.fd is not None:
            os.close(self.fd)  # closing releases the flock; the file may stay
            self.fd = None


SWEEP_FILES = ("sweep.json", "journal.jsonl", "runs.csv", "series.h5")


def definition_difference(stored, spec):
    """What differs between a stored sweep definition and this command's, in words."""
    names = dict(case="the case", vary="--vary", seed="--seed", runs="--runs", set="--set",
                 stop_time="the stop time", estimator="the estimator", plant="--plant", algorithm="--algorithm",
                 fmus="the FMUs (SHA-256)", record="the recorded outputs")
    differences = []
    for key in list(spec) + [k for k in stored if k not in spec]:
        if stored.get(key) != spec.get(key):
            differences.append(f"{names.get(key, key)}: {json.dumps(stored.get(key))} in the folder, "
                               f"{json.dumps(spec.get(key))} in this command")
    return "; ".join(differences)


def check_folder(args, out, spec):
    """What the folder holds against --resume and --overwrite; touches nothing."""
    held = [name for name in SWEEP_FILES if (out / name).exists()]
    spec_path = out / "sweep.json"
    if args.resume and args.overwrite:
        raise ConfigurationError("--resume continues the sweep in --out, --overwrite starts it again: not both")
    if args.resume:
        if not spec_path.exists():
            raise ConfigurationError(f"--resume: {out} holds no sweep.json, the definition to check this command "
                                     "against" + (f" (it holds {', '.join(held)})" if held else "")
                                     + "; without --resume (and with --overwrite) the sweep starts again")
        try:
            stored = json.loads(spec_path.read_text())
        except (OSError, ValueError) as error:
            raise ConfigurationError(f"--resume: {spec_path} cannot be read ({error})") from None
        if stored != spec:
            raise ConfigurationError(f"--resume: {spec_path} describes another sweep: "
                                     f"{definition_difference(stored, spec)}")
    elif held and not args.overwrite:
        raise ConfigurationError(f"--out {out} holds a sweep ({', '.join(held)}): --resume to complete it, "
                                 "--overwrite to start it again, or choose another --out")


def execute(args, p):
    """Run the missing runs; return True if every run of the sweep is in the table."""
    from concurrent.futures import CancelledError

    from distributed import as_completed

    sweep, metrics = p["sweep"], p["metrics"]
    out = p["out"]
    out.mkdir(parents=True, exist_ok=True)
    spec = definition(args, p)
    lock = SweepLock(out)
    progress = table = series = None
    client = cluster = None
    try:
        check_folder(args, out, spec)
        # The copies a killed sweep left (cosim/files.py names them .<stem>-*.tmp<suffix>).
        for name in SWEEP_FILES + ("sweep.png",):
            for stale in out.glob(f".{Path(name).stem}-*.tmp{Path(name).suffix}"):
                stale.unlink(missing_ok=True)
        base = merge(p["case"].parameters, p["fixed"])
        config = dict(key=json.dumps(spec, sort_keys=True), connections=p["connections"], order=p["system"].order,
                      algorithm=args.algorithm, stop_time=p["stop_time"], case=args.case,
                      whole=args.stop_time is None, record=p["record"])
        signal.signal(signal.SIGINT, _interrupted)
        client, cluster = start_client(args)
        # The sweep has started: only now is anything in the folder written.
        write_text(out / "sweep.json", json.dumps(spec, indent=1) + "\n")
        if args.overwrite:  # what the old sweep wrote and this one will not write again
            for stale in ([] if p["record"] is not None else ["series.h5"]) + ["sweep.png"]:
                (out / stale).unlink(missing_ok=True)
        series = _Series(out / "series.h5", p["record"], args.resume) if p["record"] is not None else None
        table = Table(out, header_of(sweep, metrics), metrics, args.resume, sweep.size,
                      valid=None if series is None else (lambda index, cells: series.has(index)))
        if series is not None:
            series.keep(table.done)
        todo = (i for i in range(sweep.size) if i not in table.done)
        files = {}
        for name, path in p["fmus"].items():
            data = Path(path).read_bytes()
            files[name] = (Path(path).name, hashlib.sha256(data).hexdigest(), data)

        def ship():
            return {name: (file, digest, client.scatter(data, broadcast=True, hash=False))
                    for name, (file, digest, data) in files.items()}

        shipped = ship()
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        deaths = _allowed_deaths(client)
        # Runs go out in batches, a few per worker in flight: a task per run
        # would cost the scheduler's round trip on every short run.
        batch = max(1, min(16, (sweep.size - len(table.done)) // (8 * workers)))
        if not args.no_progress:
            from tqdm import tqdm

            progress = tqdm(total=sweep.size, initial=len(table.done), unit="run", dynamic_ncols=True,
                            file=sys.stderr)

        # By reference (cosim.sweep.run_batch, not __main__'s): the workers import it.
        from cosim.sweep import run_batch as task

        spec_hash = hashlib.sha256(config["key"].encode()).hexdigest()[:12]

        tries = collections.Counter()

        def submit(indices, suspect=False):
            runs = [(index, merge(base, _nested(sweep.values(index)))) for index in indices]
            tries[indices[0]] += 1  # a key of its own for each try
            future = client.submit(task, config, shipped, runs,
                                   key=f"runs-{spec_hash}-{indices[0]}-{tries[indices[0]]}", pure=False)
            batches[future.key] = (indices, suspect)
            return future

        def next_batch():
            return list(itertools.islice(todo, batch))

        def record(rows):
            for row in rows:
                table.add(row["index"], row_cells(sweep, metrics, row))
                if series is not None and row["series"] is not None:
                    series.add(row["index"], row["series"])
            if progress is not None:
                progress.update(len(rows))

        # A run whose worker dies (an FMU that aborts the process, say) takes
        # with it the tasks queued on that worker, and the scattered FMU
        # bytes if it held their only copy, so a lost task proves nothing
        # about its own runs.  Its runs become suspects, run one at a time
        # with nothing else in flight: a suspect's death is then its own.
        # WORKER_DEATHS of them and it is a failed row; the others complete.
        batches = {}  # future key -> (indices, suspect)
        suspects = collections.deque()
        died = collections.Counter()
        running = as_completed([])

        def top_up():
            nonlocal shipped
            if suspects:
                if not batches:  # drained: the next suspect, alone
                    if any(f.status != "finished" for _, _, f in shipped.values()):
                        shipped = ship()
                    running.add(submit([suspects.popleft()], suspect=True))
                return
            if any(f.status != "finished" for _, _, f in shipped.values()):
                shipped = ship()
            while len(batches) < 3 * workers:
                indices = next_batch()
                if not indices:
                    return
                running.add(submit(indices))

        top_up()
        for future in running:
            indices, suspect = batches.pop(future.key)
            rows = error = None
            if future.status == "finished":
                try:
                    rows = future.result()
                except CancelledError:  # its worker died before the result was fetched
                    pass
            elif future.status == "error":
                error = future.exception()
                if not _worker_died(error):
                    raise error
            future.release()
            if rows is not None:
                record(rows)
            elif not suspect:
                suspects.extend(indices)
            else:
                # KilledWorker: the scheduler ran it on a new worker each time it died
                died[indices[0]] += deaths if error is not None and deaths else 1
                if died[indices[0]] < WORKER_DEATHS:
                    suspects.append(indices[0])
                else:
                    record([dict(index=indices[0], wall=0.0, metrics=None, series=None,
                                 error=f"the worker process died running it, {died[indices[0]]} times")])
            top_up()
    finally:
        if progress is not None:
            progress.close()
        try:
            if table is not None:
                table.close()
        finally:
            try:
                if series is not None:
                    series.close()
            finally:
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()
                lock.release()
    return len(table.done) == sweep.size


def _allowed_deaths(client):
    """How many times the scheduler lets a task take its worker down (its
    allowed-failures + 1), or None if it will not say."""
    try:
        return 1 + int(client.run_on_scheduler(_scheduler_allowed_failures))
    except Exception:  # an older or locked-down scheduler: the message says less
        return None


def _scheduler_allowed_failures(dask_scheduler=None):
    return dask_scheduler.allowed_failures


def _worker_died(error):
    from distributed import KilledWorker

    return isinstance(error, KilledWorker)


def _interrupted(signum, frame):
    """Ctrl-C: closing a cluster in the middle of transfers makes Dask log
    the connections it breaks; the message that matters is the client's."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    raise KeyboardInterrupt


class _Series:
    """series.h5: one dataset per run, ``/runs/<index>``; the columns as an attribute.

    HDF5 cannot be appended in complete records a reader can trust (a crash
    in the middle of a write can spoil the whole file), so the sweep writes
    a copy beside it (the old file's runs copied first with --resume) and
    renames it over series.h5 when the sweep ends, Ctrl-C included: a
    killed client leaves the previous series.h5, and --resume does again the
    runs of the journal that it lacks.  Each run's data is checked against
    the free space first: HDF5 hitting a full disk can abort the process."""

    def __init__(self, path, columns, resume):
        import h5py

        self.path, self.broken = Path(path), False
        self._context = atomic_path(self.path)
        self.tmp = self._context.__enter__()
        if resume and self.path.exists():
            copy_file(self.path, self.tmp)
        self.file = h5py.File(self.tmp, "a" if resume else "w")
        self.file.attrs["columns"] = ",".join(["time"] + list(columns))
        self.runs = self.file.require_group("runs")

    def has(self, index):
        return f"{index:07d}" in self.runs

    def keep(self, indices):
        """Drop the runs not in ``indices`` (a run whose row did not reach the journal)."""
        for name in [n for n in self.runs if int(n) not in indices]:
            del self.runs[name]

    def add(self, index, data):
        from cosim.files import free_bytes

        needed = data.nbytes + 64 * 1024  # the dataset and HDF5's bookkeeping, generously
        free = free_bytes(self.path.parent)
        if free is not None and free < needed:
            self.broken = True
            raise WriteError(f"cannot write {self.path}: no space left on device (run {index}'s series needs "
                             f"about {needed} bytes, {free} bytes free in {self.path.parent})")
        name = f"{index:07d}"
        if name in self.runs:
            del self.runs[name]
        self.runs.create_dataset(name, data=data)
        self.file.flush()

    def close(self):
        self.file.close()
        if self.broken:
            self._context.__exit__(WriteError, WriteError("disk full"), None)  # removes the copy
        else:
            self._context.__exit__(None, None, None)  # renames the copy over series.h5


# -- the summary and the figure -----------------------------------------------------------------

def read_table(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def summarize(args, p):
    header, rows = read_table(p["out"] / "runs.csv")
    sweep, metrics = p["sweep"], p["metrics"]
    lines = [f"{p['case'].title}: {len(rows)} of {sweep.size} runs in {p['out'] / 'runs.csv'}"]
    if not rows:
        return "\n".join(lines)
    failed = sum(1 for r in rows if r[-1])
    all_ok = sum(1 for r in rows if r[header.index("all ok")] == "true")
    lines.append(f"meet every bound: {all_ok}/{len(rows)} ({100 * all_ok / len(rows):.1f} %); failed runs: {failed}")
    for metric in metrics:
        column = header.index(metric.label)
        values = np.array([float(r[column]) for r in rows])
        if metric.bound is not None:
            ok = sum(1 for r in rows if r[header.index(f"ok: {metric.label}")] == "true")
            lines.append(f"  {metric.label} {metric.bound_text} {metric.unit}: {ok}/{len(rows)} "
                         f"({100 * ok / len(rows):.1f} %)")
        finite = np.isfinite(values)
        if not finite.any():
            continue
        worst = (np.nanargmin if metric.op == ">=" and metric.bound is not None else np.nanargmax)(
            np.where(finite, values, np.nan))
        index = int(rows[worst][0])
        lines.append(f"  worst {metric.label}: {float(values[worst])!r} {metric.unit} (run {index}): "
                     f"{reproduce_command(args, p, sweep.values(index))}")
    return "\n".join(lines)


def plot(p):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    header, rows = read_table(p["out"] / "runs.csv")
    sweep, metrics = p["sweep"], p["metrics"]
    varied = [v.target for v in sweep.varies] or sweep.seed_targets[:1]
    columns = {name: np.array([float(r[header.index(name)]) for r in rows]) for name in [m.label for m in metrics] + varied}
    fig, axes = plt.subplots(len(metrics), 1 + len(varied), figsize=(4 * (1 + len(varied)), 2.6 * len(metrics)),
                             squeeze=False)
    for i, metric in enumerate(metrics):
        values = columns[metric.label]
        finite = values[np.isfinite(values)]
        ax = axes[i, 0]
        if len(finite):
            ax.hist(finite, bins=min(50, max(5, len(finite) // 5)), color="tab:blue")
        if metric.bound is not None:
            ax.axvline(metric.bound, color="tab:red", linestyle="--", label=f"bound {metric.bound_text}")
            ax.legend(fontsize=7)
        ax.set_xlabel(f"{metric.label} ({metric.unit})" if metric.unit else metric.label, fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        for j, name in enumerate(varied, start=1):
            ax = axes[i, j]
            ax.plot(columns[name], values, ".", markersize=3)
            if metric.bound is not None:
                ax.axhline(metric.bound, color="tab:red", linestyle="--")
            ax.set_xlabel(name, fontsize=8)
            ax.set_ylabel(metric.label, fontsize=8)
    fig.suptitle(f"{p['case'].title}: {len(rows)} runs", fontsize=10)
    fig.tight_layout()
    path = p["out"] / "sweep.png"
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)
    return path


def main(argv=None):
    args = parse_args(argv)
    try:
        p = plan(args)
    except (ConfigurationError, SSPError, KeyError, OutputError) as error:
        print(f"error: {error.args[0] if error.args else error}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        complete = execute(args, p)
    except ConfigurationError as error:
        print(f"error: {error.args[0]}", file=sys.stderr)
        return 2
    except WriteError as error:  # a full disk: runs.csv and the journal hold whole rows of the runs done
        print(f"error: {error}; {p['out'] / 'runs.csv'} holds the runs completed before it, and the same "
              "command with --resume does the rest once there is room", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\ninterrupted: {p['out'] / 'runs.csv'} holds the completed runs; the same command with --resume "
              "does the rest", file=sys.stderr)
        return 1
    print(summarize(args, p))
    print(f"wall time {time.perf_counter() - start:.1f} s")
    if not args.no_plot:
        try:
            print(f"wrote {plot(p)}")
        except WriteError as error:
            print(f"error: {error}", file=sys.stderr)
            return 1
    return 0 if complete else 1


if __name__ == "__main__":
    sys.exit(main())
