"""``cosim.sweep(case, vary=...)``: a sweep run as ``python cosim/sweep.py``
runs it (the command line is :func:`run_sweep` with its parsed options),
returning a :class:`SweepResult`: runs.csv's table, the folder, the summary."""
import argparse
import sys

import numpy as np

from quadpayload_util.errors import ConfigurationError
from cosim.options import _record_text, _set_items, _swap_items


class SweepResult:
    """A sweep, done: ``runs.csv`` as columns and rows, the folder it is in,
    and what the command line prints at its end (``summary``)."""

    def __init__(self, args, plan, complete, wall_time):
        from cosim.sweeps.report import summarize
        from cosim.sweeps.store import read_table

        self._args, self._plan = args, plan
        #: the sweep's folder (runs.csv, sweep.json, journal.jsonl, sweep.png, series.h5)
        self.folder = plan.out
        #: every run of the sweep is in the table (a failed run is a row too)
        self.complete = complete
        #: the sweep's wall time, s, from its first worker's start to its last row
        self.wall_time = wall_time
        #: how many runs the sweep has (its grid points times its runs)
        self.size = plan.sweep.size
        header, rows = read_table(plan.out / "runs.csv")
        #: runs.csv's header: index, the varied values, the seeds, the metrics, ``ok: ...``, all ok, wall time s, error
        self.columns = header
        #: runs.csv's rows, as text (reals exactly: ``float(cell)`` gives the run's double)
        self.rows = rows
        #: the lines ``python cosim/sweep.py`` prints at its end: the share meeting each bound,
        #: the worst run of each metric and the run.py command that reproduces it
        self.summary = summarize(args, plan)

    def __repr__(self):
        return (f"<SweepResult {self._args.case}: {len(self.rows)} of {self.size} runs in {self.folder}, "
                f"{len(self.failures)} failed>")

    def column(self, name):
        """A column of the table as numpy: ``error`` as text, ``ok: ...`` and
        ``all ok`` as booleans, every other column as floats."""
        try:
            i = self.columns.index(name)
        except ValueError:
            raise KeyError(f"no column {name!r} in {self.folder / 'runs.csv'} "
                           f"(columns: {', '.join(self.columns)})") from None
        cells = [row[i] for row in self.rows]
        if name == "error":
            return np.array(cells, dtype=str)
        if name == "all ok" or name.startswith("ok: "):
            return np.array([cell == "true" for cell in cells], dtype=bool)
        return np.array([float(cell) for cell in cells], dtype=float)

    @property
    def data(self):
        """The table as one float array, a column per entry of ``columns``
        (booleans as 0 and 1; ``error``, text, as nan: see ``failures``)."""
        table = np.full((len(self.rows), len(self.columns)), np.nan)
        for j, name in enumerate(self.columns):
            if name != "error":
                table[:, j] = self.column(name)
        return table

    @property
    def failures(self):
        """The runs that failed: ``[(index, why), ...]``, in index order."""
        return [(int(row[0]), row[-1]) for row in self.rows if row[-1]]

    @property
    def ok(self):
        """How many runs met every bound of the case."""
        return int(self.column("all ok").sum()) if self.rows else 0

    def plot(self):
        """Write sweep.png into the folder (the histogram of each metric, and
        each metric against each varied value), as the command line does; its path."""
        from cosim.sweeps.report import plot

        return plot(self._plan)

    def to_pandas(self):
        """The table as a pandas DataFrame, typed as :meth:`column` (pandas is optional)."""
        try:
            import pandas
        except ImportError:
            raise ImportError("to_pandas() needs pandas, which this project does not require: "
                              "pip install pandas") from None
        return pandas.DataFrame({name: self.column(name) for name in self.columns}, columns=self.columns)


def _items(what, values, example):
    """A ``--set``/``--vary``/``--swap`` option's items from a dict or a list of the command line's texts."""
    if values is None:
        return []
    if isinstance(values, str):
        raise ConfigurationError(f"{what}: expected a dict or a list such as {example}, got the text {values!r}")
    if isinstance(values, dict):
        return values
    try:
        items = list(values)
    except TypeError:
        raise ConfigurationError(f"{what}: expected a dict or a list such as {example}, got {values!r}") from None
    if not all(isinstance(item, str) for item in items):
        raise ConfigurationError(f"{what}: expected a dict or a list of texts such as {example}, got {values!r}")
    return items


def sweep_arguments(case, *, vary, runs=None, seed=0, set=None, swap=None, estimator=None, plant=None,
                    algorithm="gauss-seidel", stop_time=None, fmus=None, out=None, workers=None, scheduler=None,
                    save_series=False, record=None, resume=False, overwrite=False, connect_timeout=None,
                    progress=False):
    """The options of :func:`sweep` as ``python cosim/sweep.py`` parses them (an argparse namespace)."""
    from cosim.sweeps.execution import CONNECT_TIMEOUT
    from cosim.system import FMU_DIR

    vary = _items("vary", vary, "{'plant.m_l': 'uniform:0.3:0.7'} or ['plant.m_l=uniform:0.3:0.7']")
    vary = [f"{key}={spec}" for key, spec in vary.items()] if isinstance(vary, dict) else vary
    set_items = _items("set", set, "{'plant.m_l': 0.3} or ['plant.m_l=0.3']")
    set_items = _set_items(set_items) if isinstance(set_items, dict) else set_items
    swap_items = _items("swap", swap, "{'estimator': 'Other.fmu'} or ['estimator=Other.fmu']")
    swap_items = _swap_items(swap_items) if isinstance(swap_items, dict) else swap_items
    return argparse.Namespace(
        case=case, runs=runs, vary=vary, seed=seed, set=set_items, swap=swap_items, estimator=estimator,
        plant=plant, algorithm=algorithm, fmus=str(FMU_DIR if fmus is None else fmus), stop_time=stop_time,
        out=None if out is None else str(out), workers=workers, scheduler=scheduler, save_series=save_series,
        record=_record_text(record), resume=resume, overwrite=overwrite,
        connect_timeout=CONNECT_TIMEOUT if connect_timeout is None else connect_timeout, no_plot=True,
        no_progress=not progress)


def worker_import_problem(modules=None):
    """Why ``cosim.sweep`` must not run here, or None: this process is a
    child that multiprocessing's spawn is preparing by importing the user's
    script as ``__mp_main__`` (a local Dask cluster's workers start so), so
    the call would run again in every worker unless it sits under ``if
    __name__ == "__main__":``.  While spawn imports the script, ``__mp_main__``
    is that half-imported module and ``__main__`` still the bootstrap's;
    once the import is done both name the same module."""
    modules = sys.modules if modules is None else modules
    script = modules.get("__mp_main__")
    if script is None or script is modules.get("__main__"):
        return None
    where = getattr(script, "__file__", None) or "the main script"
    return (f"cosim.sweep was called while a worker process imports {where}: put the call under "
            f'if __name__ == "__main__": (the sweep\'s workers import the script that starts it; docs/api.md)')


def refuse_in_a_worker_import():
    """Exit this worker process with :func:`worker_import_problem`'s line on stderr, if any."""
    why = worker_import_problem()
    if why is not None:
        print(f"error: {why}", file=sys.stderr)
        raise SystemExit(2)


def sweep(case, *, vary, runs=None, seed=0, set=None, swap=None, estimator=None, plant=None,
          algorithm="gauss-seidel", stop_time=None, fmus=None, out=None, workers=None, scheduler=None,
          save_series=False, record=None, resume=False, overwrite=False, connect_timeout=None, progress=False,
          plot=True):
    """Run a sweep over ``case`` as ``python cosim/sweep.py CASE`` with the
    options of the same names does (the same checks and messages, the same
    folder and files); return a :class:`SweepResult`.

    ``vary``: ``{"plant.m_l": "uniform:0.3:0.7"}`` or the command line's
    ``["plant.m_l=uniform:0.3:0.7"]`` (``{}`` with ``runs``: only the noise
    seeds vary); ``set``, ``swap`` as in :func:`simulate` (or lists of the
    command line's texts); ``out``: the folder (default
    ``results/sweep-<case>``); ``workers``: the local cluster's processes
    (default: the CPUs), or ``scheduler``: an existing cluster's address;
    ``progress``: a progress bar on stderr; ``plot``: write sweep.png.

    A configuration error raises :class:`cosim.ConfigurationError`
    with the message the command line prints after ``error:``, before any
    worker starts; a run that fails is a row of the table (``failures``).
    A file that cannot be written raises :class:`quadpayload_util.files.WriteError`, and
    Ctrl-C KeyboardInterrupt, each with the sweep's folder as ``folder``:
    runs.csv then holds whole rows of the runs done, and the same call with
    ``resume=True`` does the rest.
    """
    refuse_in_a_worker_import()
    args = sweep_arguments(case, vary=vary, runs=runs, seed=seed, set=set, swap=swap, estimator=estimator,
                           plant=plant, algorithm=algorithm, stop_time=stop_time, fmus=fmus, out=out,
                           workers=workers, scheduler=scheduler, save_series=save_series, record=record,
                           resume=resume, overwrite=overwrite, connect_timeout=connect_timeout, progress=progress)
    result = run_sweep(args)
    if plot:
        result.plot()
    return result


def run_sweep(args):
    """:func:`sweep` from the command line's namespace (``cosim/sweeps/cli.py``'s ``parse_args``)."""
    import signal
    import threading
    import time

    from quadpayload_util.files import WriteError
    from quadpayload_util.files import OutputError
    from cosim.ssp import SSPError
    from cosim.sweeps.execution import ClusterError, execute
    from cosim.sweeps.plan import plan

    try:
        p = plan(args)
    except ConfigurationError:
        raise
    except (SSPError, KeyError, OutputError) as error:
        raise ConfigurationError(error.args[0] if error.args else str(error)) from error
    main_thread = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGINT) if main_thread else None
    start = time.perf_counter()
    try:
        complete = execute(args, p)
    except (WriteError, ClusterError, KeyboardInterrupt) as error:
        if not isinstance(error, KeyboardInterrupt) or getattr(error, "started", False):  # a Ctrl-C before sweep.json: the sweep never began
            error.folder = p.out
        raise
    finally:
        if main_thread and handler is not None:
            signal.signal(signal.SIGINT, handler)  # execute's Ctrl-C handler ends with the sweep
    try:
        return SweepResult(args, p, complete, time.perf_counter() - start)
    except KeyboardInterrupt as error:  # while the summary is read from runs.csv: the table is whole
        error.folder = p.out
        raise
