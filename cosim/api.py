"""Run a case from Python: ``cosim.simulate("case1", estimator="ekf")``, and
sweep one: ``cosim.sweep("case1", vary={"plant.m_l": "uniform:0.3:0.7"}, runs=100)``.

The work of ``python cosim/run.py`` is here: :func:`configure` checks a
run's options in the order run.py checks them, with the messages it prints,
builds the FMUs if they are missing and reads the swapped ones; its
:class:`Setup` wires and runs the case (:func:`run_case`).  :func:`simulate`
is those two, and run.py a command line over them, so that
:meth:`Simulation.to_csv` writes the bytes ``run.py`` writes.  A
configuration error raises :class:`cosim.errors.ConfigurationError` with the
message the command line prints after ``error:``; an FMU that fails is in
the result (``error``, ``ok`` false), with every row up to the failure, as
in the CSV of a failed ``run.py``.

``master="python"`` runs the same system over the pure models
(:class:`cosim.runner.Runner`: the FMUs' numbers to the bit, no FMU build
needed); ``"libcosim"`` and ``"ecos"`` the SSP in those engines.

:func:`sweep` runs a sweep as ``python cosim/sweep.py`` does (the command
line is :func:`run_sweep` with its parsed options) and returns a
:class:`SweepResult`: runs.csv's table, the folder, the summary.

Nothing here loads fmpy at import: ``import cosim`` stays free of it.
"""
import argparse
import builtins
import math
from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np

from cosim.errors import ConfigurationError
from cosim.files import written_whole

MASTERS = ("fmpy", "python", "libcosim", "ecos")


class MetricRow(NamedTuple):
    """One line of the case's metrics: ``ok`` is None for a metric without a bound."""
    label: str
    value: float
    unit: str
    bound: str
    ok: Optional[bool]


class Simulation:
    """One run of a case: what ``run.py`` writes and prints, as objects."""

    def __init__(self, case, case_name, system, estimator, plant, result, whole, recorded, rerun):
        self.case, self.case_name, self.system = case, case_name, system
        self.estimator, self.plant = estimator, plant
        self.result = result
        self._whole, self._recorded, self._rerun = whole, recorded, rerun
        self._overlays = None

    # -- the run's table -----------------------------------------------------------------
    @property
    def columns(self):
        return list(self.result.columns)

    @property
    def data(self):
        """One row per communication point reached (numpy, SI units)."""
        return self.result.data

    def column(self, name):
        try:
            return self.result.data[:, self.result.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r} in this run (columns: {', '.join(self.result.columns)})") from None

    @property
    def error(self):
        """Why the run stopped early (an FMU's failure), or None."""
        return self.result.error

    @property
    def warnings(self):
        return self.result.warnings

    @property
    def wall_time(self):
        return self.result.wall_time

    @property
    def label(self):
        return self.system.estimators[self.estimator].description

    def __repr__(self):
        state = f"failed: {self.error}" if self.error else ("ok" if self.ok else "a bound fails")
        return f"<Simulation {self.case_name} [{self.label}]: {len(self.data)} rows, {state}>"

    # -- judged --------------------------------------------------------------------------
    def metrics(self):
        """The case's metrics beside their bounds, as ``run.py`` prints them:
        a list of :class:`MetricRow` (a run stopped early by ``stop_time`` is
        judged by the generic metrics; a run that recorded some outputs only
        has none)."""
        if self._recorded or not len(self.data):
            return []
        from cosim.results import metrics

        return [MetricRow(*row) for row in metrics(self.case, self.result.columns, self.result.data, self._whole)]

    @property
    def ok(self):
        """The run reached its stop time and every bounded metric holds."""
        return self.error is None and all(row.ok is not False for row in self.metrics())

    # -- written -------------------------------------------------------------------------
    def to_csv(self, path):
        """Write the run as ``run.py`` does (the same bytes), whole: into a
        temporary file beside ``path``, then renamed.  Returns the path."""
        from cosim.results import write_csv

        path = Path(path)
        return written_whole(path, lambda tmp: write_csv(tmp, self.result.columns, self.result.data))

    def to_pandas(self):
        """The run as a pandas DataFrame (pandas is optional: ``pip install pandas``)."""
        try:
            import pandas
        except ImportError:
            raise ImportError("to_pandas() needs pandas, which this project does not require: "
                              "pip install pandas") from None
        return pandas.DataFrame(self.result.data, columns=self.result.columns)

    def overlays(self):
        """The case's overlay runs, as ``run.py`` runs them beside the case
        (case 4 and 6: the rigid rod): ``{name: Simulation}``, run on first use."""
        if self._overlays is None:
            self._overlays = {name: self._rerun(changes) for name, changes in self.case.overlays}
        return self._overlays

    def plot(self, path=None, also=None):
        """The case's figure (the one ``run.py`` writes to ``<case>.png``,
        with the case's overlays); ``also``: ``{label: Simulation}`` drawn
        with it, dashed.  Written to ``path`` if given.  Returns the figure."""
        import cosim.plots as plots

        if self.error is None:
            runs = {self.label: (self.result.columns, self.result.data)}
        else:
            raise ValueError(f"the run failed, nothing to plot as the case's figure: {self.error}")
        runs.update((label, (run.columns, run.data)) for label, run in (also or {}).items())
        runs.update((name, (run.columns, run.data)) for name, run in self.overlays().items())
        kind = self.case.plot or self.system.plot
        if kind == "plot_case3d":
            figure = plots.case3d_figures(self.case.title, runs)[1]
        else:
            figure = {"plot_case": plots.case_figure, "plot_cable": plots.cable_figure}[kind](self.case.title, runs)
        if path is not None:
            written_whole(Path(path), lambda tmp: figure.savefig(tmp, dpi=110, format=Path(path).suffix[1:] or None))
        return figure

    def animate(self, path, fps=None, speed=1.0):
        """The flight as an MP4 (or GIF, see :mod:`cosim.animate`) at ``path``;
        returns the path written."""
        from cosim.animate import DEFAULT_FPS, animate

        return animate(self.result.columns, self.result.data, path, self.case.title,
                       DEFAULT_FPS if fps is None else fps, speed)[0]


def _set_items(values):
    """``{"plant.m_l": 0.3}`` or ``{"plant": {"m_l": 0.3}}`` -> run.py's
    ``--set`` items, so that they are checked by the command line's own
    parser, with its messages."""
    if values is None:
        return []
    if not isinstance(values, dict):
        raise ConfigurationError(f"set: expected a dict such as {{'plant.m_l': 0.3}}, got {values!r}")
    items = []
    for key, value in values.items():
        if isinstance(value, dict):
            if "." in str(key):
                raise ConfigurationError(f"set {key!r}: an instance's values go under its name alone, e.g. "
                                         "{'plant': {'m_l': 0.3}}")
            items += [f"{key}.{name}={_text(value[name])}" for name in value]
        else:
            items.append(f"{key}={_text(value)}")
    return items


def _text(value):
    """A value as the command line would take it back, exactly (repr of a
    float is the shortest text that reads back as the same double)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return "nan" if math.isnan(value) else repr(float(value))
    return str(value)


def _swap_items(swap):
    if swap is None:
        return []
    if not isinstance(swap, dict):
        raise ConfigurationError(f"swap: expected a dict such as {{'estimator': 'Other.fmu'}}, got {swap!r}")
    return [f"{instance}={path}" for instance, path in swap.items()]


def _record_text(record):
    if record is None or isinstance(record, str):
        return record
    return ",".join(record)


# -- one run: the checks, the build, the wiring and the run (run.py prints and exits) --------

def parse_value(text):
    """A --set value: an integer, a real (nan and inf included) or true/false."""
    text = text.strip()
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    raise ValueError(text)


def parse_set(items):
    """``["plant.m_l=0.3", ...]`` -> ``{"plant": {"m_l": 0.3}}``."""
    out = {}
    for item in items:
        target, eq, text = item.partition("=")
        instance, dot, name = target.partition(".")
        if not eq or not dot or not instance or not name:
            raise ConfigurationError(f"--set {item!r}: expected instance.name=value, e.g. plant.m_l=0.3")
        try:
            value = parse_value(text)
        except ValueError:
            raise ConfigurationError(f"--set {item!r}: {text!r} is not a number or true/false") from None
        out.setdefault(instance, {})[name] = value
    return out


def parse_record(text):
    """``"plant.x_Q,plant.phi_l"`` -> ``["plant.x_Q", "plant.phi_l"]``; None: every output."""
    if text is None:
        return None
    names = list(dict.fromkeys(name.strip() for name in text.split(",") if name.strip()))
    if not names:
        raise ConfigurationError("--record: name at least one output, e.g. --record plant.x_Q,plant.phi_l")
    return names


def merge(base, override):
    merged = {k: dict(v) for k, v in base.items()}
    for instance, values in override.items():
        merged.setdefault(instance, {}).update(values)
    return merged


def ensure_fmus(fmu_dir, system, files):
    """Build the FMUs and the SSPs if they are missing from the default build
    folder, or if the system's SSP no longer matches the system description
    in cosim/system.py; in any other folder, refuse with a message."""
    import sys

    from cosim.ssp import stale
    from cosim.system import FMU3_DIR, FMU_DIR

    needed = [fmu_dir / name for name in files] + [fmu_dir.parent / system.ssp]
    missing = sorted({path.name for path in needed if not path.exists()})
    outdated = None if missing else stale(fmu_dir.parent / system.ssp, system)
    if (missing or outdated) and fmu_dir in (FMU_DIR, FMU3_DIR):
        why = f"{', '.join(missing)} missing" if missing else outdated
        print(f"building the FMUs ({why}): python build_fmus.py", file=sys.stderr)
        import build_fmus  # installed with the package (pyproject.toml's py-modules)

        build_fmus.build_all(fmu_dir.parent, quiet=True)
        if fmu_dir == FMU3_DIR:
            import build_fmus3

            build_fmus3.build_all3(fmu_dir.parent, quiet=True)
    elif missing:
        raise ConfigurationError(
            f"{fmu_dir} (or its parent) lacks {', '.join(missing)}: run python build_fmus.py --out {fmu_dir.parent}")
    elif outdated:
        raise ConfigurationError(f"{outdated}: run python build_fmus.py --out {fmu_dir.parent}")


def system_connections(fmu_dir, system, estimator=None, plant=None):
    """The wiring, read from the system's SSD (the one source of the
    connections), which build_fmus.py writes into the build folder, with the
    chosen variants applied."""
    from cosim.archives import check_archive
    from cosim.ssp import read_connections

    check_archive(fmu_dir.parent / system.ssp)  # and the FMUs among its resources
    connections, _ = read_connections(fmu_dir.parent / system.ssp)
    return system.wiring(connections, estimator, plant)


def parse_swap(items, instances):
    """``["estimator=Other.fmu"]`` -> ``{"estimator": Path("Other.fmu")}``."""
    from cosim.archives import check_archive

    out = {}
    for item in items:
        instance, eq, path = item.partition("=")
        if not eq or not instance or not path:
            raise ConfigurationError(f"--swap {item!r}: expected instance=path/to/Other.fmu")
        if instance not in instances:
            raise ConfigurationError(f"--swap {item!r}: no instance {instance!r} (instances: {', '.join(instances)})")
        if not Path(path).is_file():
            raise ConfigurationError(f"--swap {item!r}: no file {path}")
        check_archive(path, f"--swap {item}")  # before any engine unpacks it (cosim/archives.py)
        out[instance] = Path(path).resolve()
    return out


def case_parameters(case, fmus, swapped):
    """The case's parameter values; of a swapped instance only those its
    replacement has (the others were meant for the FMU the case names, and
    are left out with a note; --set values are checked as always)."""
    import sys

    from fmpy import read_model_description

    parameters = {instance: dict(values) for instance, values in case.parameters.items()}
    for instance in sorted(builtins.set(swapped) & builtins.set(parameters)):
        names = {v.name for v in read_model_description(str(fmus[instance])).modelVariables}
        left_out = sorted(builtins.set(parameters[instance]) - names)
        if left_out:
            print(f"note: {fmus[instance].name} in {instance}'s place has no {', '.join(left_out)}: "
                  f"the case's values for them are left out", file=sys.stderr)
        parameters[instance] = {k: v for k, v in parameters[instance].items() if k in names}
    return parameters


def run_case(args, case, fmus, connections):
    """Run the case with the chosen master (``args``: run.py's options); return a Result."""
    from cosim.master import Master, number_of_steps
    from cosim.system import STEP_SIZE, get_system
    from cosim.validate import result_size_problem

    stop_time = case.stop_time if args.stop_time is None else args.stop_time
    swapped = [item.partition("=")[0] for item in args.swap]
    parameters = merge(case_parameters(case, fmus, swapped), parse_set(args.set))
    if args.master == "fmpy":
        order = get_system(case.system).order
        return Master(fmus, connections, order, STEP_SIZE, args.algorithm).run(
            stop_time, parameters, record=parse_record(args.record))
    if args.master == "python":
        from cosim.runner import Runner

        return Runner(fmus, connections, get_system(case.system).order, STEP_SIZE, args.algorithm).run(
            stop_time, parameters, record=parse_record(args.record))
    from cosim.loading import Component

    # What the fmpy master checks first: a safe archive, a library for this
    # machine, and room in memory for the results the engine preallocates.
    outputs = sum(len(Component(name, path).outputs) for name, path in fmus.items())
    problem = result_size_problem(number_of_steps(0.0, stop_time, STEP_SIZE) + 1, 1 + outputs)
    if problem:
        raise ConfigurationError(problem)
    return run_engine(args, case, fmus, connections, parameters, stop_time)


def run_engine(args, case, fmus, connections, parameters, stop_time):
    """Run the case in libcosim or ecos, from an SSP of exactly this system."""
    import tempfile
    import time

    from cosim import interrupt
    from cosim.engines import EngineError, run_ecos, run_libcosim
    from cosim.results import Result
    from cosim.ssp import write_ssp
    from cosim.system import STEP_SIZE

    with tempfile.TemporaryDirectory(prefix="cosim_ssp_") as tmp:
        # An SSP of exactly this run (FMUs after --swap, the wiring of
        # --estimator, the parameters after --set); build/QuadPayload.ssp holds
        # the defaults only.
        ssp = write_ssp(Path(tmp) / f"{args.case}.ssp", fmus, connections,
                        {args.case: case._replace(stop_time=stop_time, parameters=parameters)})
        start = time.perf_counter()
        try:
            if args.master == "libcosim":
                columns, data = run_libcosim(ssp, stop_time, STEP_SIZE)
            else:
                columns, data = run_ecos(ssp, stop_time, args.case, STEP_SIZE)
            error = None
        except EngineError as failure:
            columns = failure.columns or ["time"]
            data = failure.data if failure.data is not None else np.empty((0, len(columns)))
            error = None if failure.interrupted else str(failure)
            if failure.interrupted:
                interrupt.take()
                raise interrupt.Interrupted(Result(columns, data, None, time.perf_counter() - start, []))
    result = Result(columns, data, error, time.perf_counter() - start, [])
    if error is None and interrupt.take():  # Ctrl-C as the engine finished: the run is complete
        raise interrupt.Interrupted(result)
    return result


class Setup:
    """A run's options checked against its case, its system and its FMUs
    (:func:`configure`): what each run of the case (``run``) needs."""

    def __init__(self, args, case, system, estimator, plant, fmu_dir, swaps, compared, out, wiring_from_ssd):
        self.args, self.case, self.system, self.estimator = args, case, system, estimator
        #: the plant variant (``--plant``, or the system's own)
        self.plant = plant
        #: the folder of the FMUs (``--fmus``, or build/fmus3 with ``--fmi 3``), resolved
        self.fmu_dir = fmu_dir
        #: ``{instance: Path}`` of ``--swap``
        self.swaps = swaps
        #: the estimators run: the chosen one, or each of the system's with ``--compare-estimators``
        self.compared = compared
        #: the output folder (``--out``), the command line's only
        self.out = out
        self._wiring_from_ssd = wiring_from_ssd

    def fmus(self, estimator=None):
        """The FMU file of each instance, ``--swap`` applied."""
        estimator = self.estimator if estimator is None else estimator
        return dict(self.system.fmu_paths(self.fmu_dir, estimator, self.args.plant), **self.swaps)

    def connections(self, estimator=None):
        estimator = self.estimator if estimator is None else estimator
        if self._wiring_from_ssd:
            return system_connections(self.fmu_dir, self.system, estimator, self.args.plant)
        # the pure models need no build: the wiring is the system's own
        # description, which the SSPs are written from
        return self.system.wiring(None, estimator, self.args.plant)

    def run(self, estimator=None, case=None):
        """The case (or ``case``, an overlay of it) with ``estimator`` in the loop: a Result
        (:class:`cosim.interrupt.Interrupted` on Ctrl-C, with the rows completed)."""
        return run_case(self.args, self.case if case is None else case, self.fmus(estimator),
                        self.connections(estimator))


def configure(args, command_line=False):
    """Check a run's options (``args``: run.py's namespace) in the order
    run.py checks them, before any FMU is built or loaded, then build the
    FMUs if they are missing and read the swapped ones: a :class:`Setup`, or
    ConfigurationError (SSPError, KeyError, OutputError) with the message
    run.py prints.  ``command_line``: run.py's own options too (``--no-plot``
    with ``--record``, ``--animate``, ``--compare-estimators``, ``--out``),
    and the FMUs built for the python master as for the others."""
    from cosim.cases import get_case
    from cosim.master import ALGORITHMS, number_of_steps
    from cosim.system import FMU3_DIR, FMU_DIR, STEP_SIZE, get_system

    master, algorithm = args.master, args.algorithm
    case = get_case(args.case)
    system = get_system(case.system)
    chosen = system.variant(args.estimator, args.plant)
    estimator, plant = chosen[0][1], chosen[1][1]
    parse_set(args.set)  # report a malformed --set before any work
    if master not in MASTERS:
        raise ConfigurationError(f"master {master!r}: choose one of {', '.join(MASTERS)}")
    if args.record is not None:
        parse_record(args.record)
        if command_line and (not args.no_plot or master not in ("fmpy", "python") or args.compare_estimators):
            raise ConfigurationError("--record writes a CSV of the chosen outputs only: use it with --no-plot, "
                                     "the fmpy or python master and no --compare-estimators")
        if master not in ("fmpy", "python"):
            raise ConfigurationError("--record writes a CSV of the chosen outputs only: use it with the fmpy "
                                     "(or python) master")
    compare = command_line and args.compare_estimators
    if command_line and args.animate:
        from cosim.animate import check_options

        check_options(args)
    if compare and args.estimator not in (None, next(iter(system.estimators))):
        raise ConfigurationError("--compare-estimators puts each estimator in the loop: not with --estimator")
    if args.stop_time is not None:
        number_of_steps(0.0, args.stop_time, STEP_SIZE)
    if algorithm not in ALGORITHMS:
        raise ConfigurationError(f"algorithm {algorithm!r}: choose one of {', '.join(ALGORITHMS)}")
    if master not in ("fmpy", "python") and algorithm != "gauss-seidel":
        raise ConfigurationError(f"--algorithm applies to the fmpy and python masters; {master} always "
                                 "steps Jacobi")
    if args.fmi not in ("2", "3"):
        raise ConfigurationError(f"fmi {args.fmi!r}: choose 2 (FMI 2.0) or 3 (FMI 3.0)")
    if args.fmi == "3" and master == "libcosim":
        raise ConfigurationError("--fmi 3: libcosim (libcosimpy 0.0.6) loads FMI 1.0 and 2.0 FMUs only; "
                                 "use the fmpy master or ecos")
    out = None
    if command_line:
        from cosim.results import output_folder

        out = output_folder(args.out)  # before any FMU is built or loaded
    fmu_dir = Path(args.fmus).resolve()
    if args.fmi == "3" and fmu_dir == FMU_DIR:
        fmu_dir = FMU3_DIR
    compared = [name for name in system.estimators if name != "truth"] if compare else [estimator]
    built = command_line or master != "python"
    if built:
        files = builtins.set()
        for name in compared:
            files.update(system.fmu_files(name, args.plant).values())
        ensure_fmus(fmu_dir, system, sorted(files))
    swaps = parse_swap(args.swap, list(system.fmus))
    return Setup(args, case, system, estimator, plant, fmu_dir, swaps, compared, out, built)


def simulate(case, *, set=None, estimator=None, plant=None, swap=None, stop_time=None, algorithm="gauss-seidel",
             master="fmpy", record=None, fmus=None, fmi="2"):
    """Run ``case`` (a name of :data:`cosim.CASES`) as ``python cosim/run.py
    CASE`` with the options of the same names does; return a :class:`Simulation`.

    ``set``: parameter values, ``{"plant.m_l": 0.3}`` or ``{"plant": {"m_l": 0.3}}``;
    ``swap``: ``{"estimator": "Other.fmu"}``; ``record``: a list of outputs
    (``["plant.x_Q"]``) or run.py's comma-separated text; ``fmus``: the folder
    of the FMUs (default ``build/fmus``, built if missing as run.py does);
    ``master``: one of :data:`MASTERS`; ``fmi``: ``"3"`` for the FMI 3.0
    FMUs (build/fmus3 unless ``fmus`` names a folder), as ``--fmi 3``.
    """
    from cosim.results import OutputError
    from cosim.ssp import SSPError
    from cosim.system import FMU_DIR

    args = argparse.Namespace(case=case, set=_set_items(set), swap=_swap_items(swap), estimator=estimator,
                              plant=plant, stop_time=stop_time, algorithm=algorithm, master=master,
                              record=_record_text(record), fmus=str(FMU_DIR if fmus is None else fmus),
                              fmi=str(fmi))
    try:
        setup = configure(args)
        result = setup.run()
    except ConfigurationError:
        raise
    except (SSPError, KeyError, OutputError) as error:
        raise ConfigurationError(error.args[0] if error.args else str(error)) from error

    def rerun(changes):
        overlay = setup.case._replace(parameters=merge(setup.case.parameters, changes))
        return Simulation(overlay, case, setup.system, setup.estimator, setup.plant, setup.run(case=overlay),
                          stop_time is None, args.record is not None, None)

    return Simulation(setup.case, case, setup.system, setup.estimator, setup.plant, result, stop_time is None,
                      args.record is not None, rerun)



# -- sweeps --------------------------------------------------------------------------------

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

    A configuration error raises :class:`cosim.errors.ConfigurationError`
    with the message the command line prints after ``error:``, before any
    worker starts; a run that fails is a row of the table (``failures``).
    A file that cannot be written raises :class:`cosim.files.WriteError`, and
    Ctrl-C KeyboardInterrupt, each with the sweep's folder as ``folder``:
    runs.csv then holds whole rows of the runs done, and the same call with
    ``resume=True`` does the rest.
    """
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

    from cosim.files import WriteError
    from cosim.results import OutputError
    from cosim.ssp import SSPError
    from cosim.sweeps.execution import execute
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
    except (WriteError, KeyboardInterrupt) as error:
        error.folder = p.out
        raise
    finally:
        if main_thread and handler is not None:
            signal.signal(signal.SIGINT, handler)  # execute's Ctrl-C handler ends with the sweep
    return SweepResult(args, p, complete, time.perf_counter() - start)
