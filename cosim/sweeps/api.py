"""``cosim.sweep(case, vary=...)`` or ``cosim.sweep(SweepSpec(...))``: a
sweep run as ``python cosim/sweep.py`` runs it (the command line parses its
text into a :class:`cosim.spec.SweepSpec` and calls :func:`run_sweep`),
returning a :class:`SweepResult`: runs.csv's table, the folder, the summary."""
import sys

import numpy as np

from quadpayload_util.errors import ConfigurationError
from cosim.spec import API, SweepSpec, run_spec


class SweepResult:
    """A sweep, done: ``runs.csv`` as columns and rows, the folder it is in,
    and what the command line prints at its end (``summary``)."""

    def __init__(self, plan, complete, wall_time, reproduce=repr):
        from cosim.sweeps.report import summarize
        from cosim.sweeps.store import read_table

        self._plan = plan
        #: the sweep's :class:`cosim.spec.SweepSpec`
        self.spec = plan.spec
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
        #: the lines the sweep prints at its end: the share meeting each bound, the worst
        #: run of each metric and what reproduces it (its RunSpec; the command line: its run.py command)
        self.summary = summarize(plan, reproduce)

    def __repr__(self):
        return (f"<SweepResult {self.spec.run.case}: {len(self.rows)} of {self.size} runs in {self.folder}, "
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

    def run(self, index):
        """The :class:`cosim.spec.RunSpec` of run ``index`` (``cosim.simulate`` of it reproduces the run)."""
        from cosim.sweeps.report import run_of

        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < self.size:
            raise IndexError(f"run {index!r}: the sweep's runs are 0 to {self.size - 1}")
        return run_of(self._plan, int(index))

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


def sweep_spec(case, *, vary, runs=None, seed=0, workers=None, scheduler=None, out=None, save_series=False,
               resume=False, overwrite=False, connect_timeout=None, progress=False, **run):
    """A :class:`cosim.spec.SweepSpec` from :func:`sweep`'s keywords: ``run``
    those of :func:`cosim.simulate`; a distribution of ``vary`` may be given
    as the command line's text (``"uniform:0.3:0.7"``), read by the same parser."""
    from cosim.spec import DISTRIBUTIONS
    from cosim.sweeps.draws import parse_distribution
    from cosim.sweeps.execution import CONNECT_TIMEOUT

    if vary is None or isinstance(vary, str) or not hasattr(vary, "items"):
        raise ConfigurationError(f"vary: expected a dict such as {{'plant.m_l': cosim.Uniform(0.3, 0.7)}}, "
                                 f"got {vary!r}")
    distributions = {}
    for target, distribution in vary.items():
        if isinstance(distribution, str):
            distribution = parse_distribution(distribution, f"vary {target!r}")
        elif type(distribution) not in DISTRIBUTIONS.values():
            raise ConfigurationError(f"vary {target!r}: expected cosim.Uniform, Normal, Choice or Grid (or the "
                                     f"text 'uniform:0.3:0.7'), got {distribution!r}")
        distributions[target] = distribution
    return SweepSpec(run_spec(case, **run), vary=distributions, runs=runs, seed=seed, workers=workers,
                     scheduler=scheduler, out=out, save_series=save_series, resume=resume, overwrite=overwrite,
                     connect_timeout=CONNECT_TIMEOUT if connect_timeout is None else connect_timeout,
                     progress=progress)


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


#: :func:`sweep_spec`'s own keywords (the run's are :data:`cosim.spec.RUN_KEYWORDS`)
SWEEP_KEYWORDS = ("vary", "runs", "seed", "workers", "scheduler", "out", "save_series", "resume", "overwrite",
                  "connect_timeout", "progress")


def sweep(case, *, plot=True, **options):
    """Run a sweep over a case; the Python form of ``python cosim/sweep.py CASE``.

    Parameters
    ----------
    case : str or SweepSpec
        A name of :data:`cosim.CASES`, or a whole :class:`cosim.spec.SweepSpec`
        (then no keyword but ``plot``).
    plot : bool
        Write sweep.png into the folder.
    **options
        The fields of :class:`cosim.spec.SweepSpec` (``vary``, ``runs``,
        ``seed``, ``workers``, ``scheduler``, ``out``, ``save_series``,
        ``resume``, ``overwrite``, ``connect_timeout``, ``progress``) and of
        the run, as :func:`cosim.simulate` takes them (``set``, ``swap``,
        ``estimator``, ``plant``, ``algorithm``, ``stop_time``, ``master``:
        ``"fmpy"`` or ``"python"``, the pure models; ``record``: with
        ``save_series``, the outputs kept; ``fmus``).  ``vary``:
        ``{"plant.m_l": cosim.Uniform(0.3, 0.7)}`` (or the command line's
        text, ``"uniform:0.3:0.7"``); ``{}`` with ``runs``: only the noise
        seeds vary.

    Returns
    -------
    SweepResult
        The table (a failed run is a row, with its reason), the folder, the summary.

    Raises
    ------
    ConfigurationError
        A value that does not fit, named by its keyword, before any worker starts.
    quadpayload_util.files.WriteError, KeyboardInterrupt
        A file that cannot be written, or Ctrl-C, each with the sweep's
        folder as ``folder``: runs.csv then holds whole rows of the runs
        done, and the same call with ``resume=True`` does the rest.
    """
    refuse_in_a_worker_import()
    if isinstance(case, SweepSpec):
        if options:
            raise ConfigurationError(f"sweep: a SweepSpec is the whole sweep; change it with spec.replace("
                                     f"{', '.join(f'{k}=...' for k in options)}) instead of keywords")
        spec = case
    else:
        if "vary" not in options:
            raise ConfigurationError("sweep: name what varies, vary={'plant.m_l': cosim.Uniform(0.3, 0.7)} "
                                     "(or vary={} with runs: only the noise seeds vary)")
        from cosim.spec import RUN_KEYWORDS, check_keywords

        check_keywords("sweep", options, (*RUN_KEYWORDS, *SWEEP_KEYWORDS, "plot"))
        spec = sweep_spec(case, **options)
    result = run_sweep(spec)
    if plot:
        result.plot()
    return result


def run_sweep(spec, voice=API, reproduce=repr):
    """Run the sweep ``spec`` (a SweepSpec); the messages in ``voice``
    (:data:`cosim.spec.API` or :data:`cosim.spec.COMMAND_LINE`), each
    worst run's reproduction in the summary by ``reproduce``.

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigurationError, quadpayload_util.files.WriteError, KeyboardInterrupt
        As :func:`sweep` says.
    """
    import signal
    import threading
    import time

    from quadpayload_util.files import WriteError
    from quadpayload_util.files import OutputError
    from cosim.ssp import SSPError
    from cosim.sweeps.execution import ClusterError, execute
    from cosim.sweeps.plan import plan

    try:
        p = plan(spec, voice)
    except ConfigurationError:
        raise
    except (SSPError, KeyError, OutputError) as error:
        raise ConfigurationError(error.args[0] if error.args else str(error)) from error
    main_thread = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGINT) if main_thread else None
    start = time.perf_counter()
    try:
        complete = execute(p, voice)
    except (WriteError, ClusterError, KeyboardInterrupt) as error:
        if not isinstance(error, KeyboardInterrupt) or getattr(error, "started", False):  # a Ctrl-C before sweep.json: the sweep never began
            error.folder = p.out
        raise
    finally:
        if main_thread and handler is not None:
            signal.signal(signal.SIGINT, handler)  # execute's Ctrl-C handler ends with the sweep
    try:
        return SweepResult(p, complete, time.perf_counter() - start, reproduce)
    except KeyboardInterrupt as error:  # while the summary is read from runs.csv: the table is whole
        error.folder = p.out
        raise
