"""What :func:`cosim.simulate` returns: a run of a case with its metrics,
its CSV (the bytes ``run.py`` writes), its figure and its animation."""
from pathlib import Path
from typing import NamedTuple, Optional

from quadpayload_util.files import written_whole


class MetricRow(NamedTuple):
    """One line of the case's metrics: ``ok`` is None for a metric without a bound."""
    label: str
    value: float
    unit: str
    bound: str
    ok: Optional[bool]


class Simulation:
    """One run of a case: what ``run.py`` writes and prints, as objects."""

    def __init__(self, case, case_name, system, estimator, plant, result, whole, recorded, rerun, spec=None):
        #: the :class:`cosim.spec.RunSpec` that was run
        self.spec = spec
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

    @property
    def bounds_met(self):
        """Every bound of the case met: True, or False if one is missed or
        cannot be computed from what the run recorded (what ``run.py``'s exit
        status 3 tells a script); None for a run that is not the whole case
        (``stop_time``, ``record``, or an FMU that failed), which is not judged."""
        if not self._whole or self._recorded or self.error is not None:
            return None
        return all(row.ok is not False for row in self.metrics())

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
        from cosim.cases import GENERIC_METRICS

        judged = self.case.metrics if self._whole else GENERIC_METRICS  # the bounds the figure draws
        if kind == "plot_case3d":
            figure = plots.case3d_figures(self.case.title, runs, judged)[1]
        elif kind == "plot_coop":
            from cosim.plots import coop_figures

            figure = coop_figures(self.case.title, runs)[1]
        else:
            figure = {"plot_case": plots.case_figure, "plot_cable": plots.cable_figure}[kind](
                self.case.title, runs, metrics=judged)
        if path is not None:
            written_whole(Path(path), lambda tmp: figure.savefig(tmp, dpi=110, format=Path(path).suffix[1:] or None))
        return figure

    def animate(self, path, fps=None, speed=1.0):
        """The flight as an MP4 (or GIF, see :mod:`cosim.animate`) at ``path``;
        returns the path written."""
        from cosim.animate import DEFAULT_FPS, animate
        from quadpayload_util.errors import ConfigurationError

        if not isinstance(path, (str, Path)) or not str(path):
            raise ConfigurationError(f"animate: expected the path of the file to write, such as "
                                     f"'{self.case_name}.mp4', got {path!r}")
        if Path(path).is_dir():
            raise ConfigurationError(f"animate: {path} is a folder; give the file to write, such as "
                                     f"{Path(path) / (self.case_name + '.mp4')}")
        return animate(self.result.columns, self.result.data, path, self.case.title,
                       DEFAULT_FPS if fps is None else fps, speed)[0]
