"""Run a case from Python: ``cosim.simulate("case1", estimator="ekf")``.

:func:`simulate` runs one case exactly as ``python cosim/run.py`` does: the
same checks, in the same order, with the same messages, and the same
functions of ``cosim/run.py`` to wire, parameterize and run it, so that
:meth:`Simulation.to_csv` writes the bytes ``run.py`` writes.  A
configuration error raises :class:`cosim.errors.ConfigurationError` with the
message the command line prints after ``error:``; an FMU that fails is in
the result (``error``, ``ok`` false), with every row up to the failure, as
in the CSV of a failed ``run.py``.

``master="python"`` runs the same system over the pure models
(:class:`cosim.runner.Runner`: the FMUs' numbers to the bit, no FMU build
needed); ``"libcosim"`` and ``"ecos"`` the SSP in those engines.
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


def simulate(case, *, set=None, estimator=None, plant=None, swap=None, stop_time=None, algorithm="gauss-seidel",
             master="fmpy", record=None, fmus=None):
    """Run ``case`` (a name of :data:`cosim.CASES`) as ``python cosim/run.py
    CASE`` with the options of the same names does; return a :class:`Simulation`.

    ``set``: parameter values, ``{"plant.m_l": 0.3}`` or ``{"plant": {"m_l": 0.3}}``;
    ``swap``: ``{"estimator": "Other.fmu"}``; ``record``: a list of outputs
    (``["plant.x_Q"]``) or run.py's comma-separated text; ``fmus``: the folder
    of the FMUs (default ``build/fmus``, built if missing as run.py does);
    ``master``: one of :data:`MASTERS`.
    """
    from cosim.cases import get_case
    from cosim.system import FMU_DIR, STEP_SIZE, get_system

    # run.py's own checks and wiring (fmpy is loaded here, not by ``import cosim``)
    import cosim.run as run
    from cosim.ssp import SSPError

    args = argparse.Namespace(case=case, set=_set_items(set), swap=_swap_items(swap), estimator=estimator,
                              plant=plant, stop_time=stop_time, algorithm=algorithm, master=master,
                              record=_record_text(record), fmus=str(FMU_DIR if fmus is None else fmus))
    try:
        # the order of run.py's main(): every option is checked before any FMU is built or loaded
        case_def = get_case(case)
        system = get_system(case_def.system)
        chosen = system.variant(estimator, plant)
        estimator = chosen[0][1]
        plant = chosen[1][1]
        run.parse_set(args.set)
        if master not in MASTERS:
            raise ConfigurationError(f"master {master!r}: choose one of {', '.join(MASTERS)}")
        if args.record is not None:
            run.parse_record(args.record)
            if master not in ("fmpy", "python"):
                raise ConfigurationError("--record writes a CSV of the chosen outputs only: use it with the fmpy "
                                         "(or python) master")
        if stop_time is not None:
            run.number_of_steps(0.0, stop_time, STEP_SIZE)
        if algorithm not in run.ALGORITHMS:
            raise ConfigurationError(f"algorithm {algorithm!r}: choose one of {', '.join(run.ALGORITHMS)}")
        if master not in ("fmpy", "python") and algorithm != "gauss-seidel":
            raise ConfigurationError(f"--algorithm applies to the fmpy and python masters; {master} always "
                                     "steps Jacobi")
        fmu_dir = Path(args.fmus).resolve()
        if master == "python":
            # the pure models need no build: the wiring is the system's own
            # description, which the SSPs are written from
            swaps = run.parse_swap(args.swap, list(system.fmus))
            paths = dict(system.fmu_paths(fmu_dir, args.estimator, args.plant), **swaps)
            connections = system.wiring(None, args.estimator, args.plant)
        else:
            run.ensure_fmus(fmu_dir, system, sorted(builtins.set(system.fmu_files(args.estimator, args.plant).values())))
            swaps = run.parse_swap(args.swap, list(system.fmus))
            paths = dict(system.fmu_paths(fmu_dir, args.estimator, args.plant), **swaps)
            connections = run.system_connections(fmu_dir, system, args.estimator, args.plant)

        def one(case_run):
            if master == "python":
                return _run_python(args, case_run, system, paths, connections, swaps)
            return run.simulate(args, case_run, paths, connections)

        result = one(case_def)
    except ConfigurationError:
        raise
    except (SSPError, KeyError, run.OutputError) as error:
        raise ConfigurationError(error.args[0] if error.args else str(error)) from error

    def rerun(changes):
        overlay = case_def._replace(parameters=run.merge(case_def.parameters, changes))
        return Simulation(overlay, case, system, estimator, plant, one(overlay), stop_time is None,
                          args.record is not None, None)

    return Simulation(case_def, case, system, estimator, plant, result, stop_time is None,
                      args.record is not None, rerun)



def _run_python(args, case, system, fmus, connections, swapped):
    """run.py's simulate() over the pure models: the case's parameters (of a
    swapped instance only those its component has, as run.py's
    case_parameters() leaves out the others), then ``set``."""
    from cosim.run import merge, parse_record, parse_set
    from cosim.runner import Runner
    from cosim.system import STEP_SIZE

    runner = Runner(fmus, connections, system.order, STEP_SIZE, args.algorithm)
    parameters = {name: {k: v for k, v in values.items() if name not in swapped or k in runner.variables[name]}
                  for name, values in case.parameters.items()}
    stop_time = case.stop_time if args.stop_time is None else args.stop_time
    return runner.run(stop_time, merge(parameters, parse_set(args.set)), record=parse_record(args.record))
