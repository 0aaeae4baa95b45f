"""Run a case from Python: ``cosim.simulate("case1", estimator="ekf")`` or
``cosim.simulate(cosim.RunSpec("case1", estimator="ekf"))``; sweep one:
``cosim.sweep("case1", vary={"plant.m_l": cosim.Uniform(0.3, 0.7)}, runs=100)``.

A run is a :class:`cosim.spec.RunSpec`, values only.  :func:`configure`
checks it against its case, its system and its FMUs (the messages name the
options in the caller's voice: keywords here, flags for the command line),
builds the FMUs if they are missing and reads the swapped ones; its
:class:`Setup` wires and runs the case (:func:`run_case`).  :func:`simulate`
is those two; cosim/run.py parses its text into a RunSpec and calls them, so
that :meth:`Simulation.to_csv` writes the bytes ``run.py`` writes.  A
configuration error raises :class:`cosim.ConfigurationError`; an FMU
that fails is in the result (``error``, ``ok`` false), with every row up to
the failure, as in the CSV of a failed ``run.py``.

``master="python"`` runs the same system over the pure models
(:class:`cosim.runner.Runner`: the FMUs' numbers to the bit, no FMU build
needed); ``"libcosim"`` and ``"ecos"`` the SSP in those engines.

The sweep, built on this, is in :mod:`cosim.sweeps.api`.  Nothing here loads fmpy at import: ``import
cosim`` stays free of it.
"""
import builtins
from pathlib import Path

import numpy as np

from quadpayload_util.errors import ConfigurationError
from cosim.options import merge
from cosim.simulation import MetricRow, Simulation  # noqa: F401
from cosim.roles import check_swaps_exist
from cosim.spec import API, COMMAND_LINE, MASTERS, RUN_KEYWORDS, RunSpec, check_keywords, run_spec  # noqa: F401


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


def run_case(spec, case, fmus, connections):
    """Run ``case`` (the spec's case, or an overlay of it) as ``spec`` says,
    with the FMU file of each instance (``fmus``) and the wiring
    (``connections``).

    Returns
    -------
    cosim.results.Result
        The run's table, its error (None) and its warnings.

    Raises
    ------
    quadpayload_util.interrupt.Interrupted
        On Ctrl-C, with the rows completed.
    ConfigurationError
        A libcosim or ecos run whose results would not fit in memory.
    """
    from cosim.master import Master, number_of_steps
    from cosim.system import STEP_SIZE, get_system
    from cosim.validate import result_size_problem

    stop_time = case.stop_time if spec.stop_time is None else spec.stop_time
    parameters = merge(case_parameters(case, fmus, list(spec.swaps)), spec.parameters)
    record = None if spec.record is None else list(spec.record)
    if spec.master == "fmpy":
        order = get_system(case.system).order
        return Master(fmus, connections, order, STEP_SIZE, spec.algorithm).run(stop_time, parameters, record=record)
    if spec.master == "python":
        from cosim.runner import Runner

        return Runner(fmus, connections, get_system(case.system).order, STEP_SIZE, spec.algorithm).run(
            stop_time, parameters, record=record)
    from cosim.loading import FMUInstance

    # What the fmpy master checks first: a safe archive, a library for this
    # machine, and room in memory for the results the engine preallocates.
    outputs = sum(len(FMUInstance(name, path).outputs) for name, path in fmus.items())
    problem = result_size_problem(number_of_steps(0.0, stop_time, STEP_SIZE) + 1, 1 + outputs)
    if problem:
        raise ConfigurationError(problem)
    return run_engine(spec, case, fmus, connections, parameters, stop_time)


def run_engine(spec, case, fmus, connections, parameters, stop_time):
    """Run the case in libcosim or ecos (``spec.master``), from an SSP of exactly this system."""
    import tempfile
    import time

    from quadpayload_util import interrupt
    from cosim.engines import EngineError, run_ecos, run_libcosim
    from cosim.results import Result
    from cosim.ssp import write_ssp
    from cosim.system import STEP_SIZE

    with tempfile.TemporaryDirectory(prefix="cosim_ssp_") as tmp:
        # An SSP of exactly this run (FMUs after the swaps, the wiring of the
        # estimator, the parameters of the spec); build/QuadPayload.ssp holds
        # the defaults only.
        ssp = write_ssp(Path(tmp) / f"{spec.case}.ssp", fmus, connections,
                        {spec.case: case._replace(stop_time=stop_time, parameters=parameters)})
        start = time.perf_counter()
        try:
            if spec.master == "libcosim":
                columns, data = run_libcosim(ssp, stop_time, STEP_SIZE)
            else:
                columns, data = run_ecos(ssp, stop_time, spec.case, STEP_SIZE)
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
    """A :class:`RunSpec` checked against its case, its system and its FMUs
    (:func:`configure`): what each run of the case (:meth:`run`) needs."""

    def __init__(self, spec, case, system, estimator, plant, fmu_dir, swaps, compared, wiring_from_ssd):
        #: the run's spec, as given
        self.spec = spec
        self.case, self.system, self.estimator = case, system, estimator
        #: the plant variant (the spec's, or the system's own)
        self.plant = plant
        #: the folder of the FMUs (the spec's, or build/fmus, build/fmus3 with FMI 3.0), resolved
        self.fmu_dir = fmu_dir
        #: ``{instance: Path}`` of the swapped FMUs, resolved
        self.swaps = swaps
        #: the estimators run: the chosen one, or each of the system's when they are compared
        self.compared = compared
        self._wiring_from_ssd = wiring_from_ssd
        self._swap_checks = {}

    def swap_check(self, estimator=None):
        """The swapped FMUs checked against their roles (:func:`cosim.roles.check_swaps`)
        for a run with ``estimator``: a :class:`cosim.roles.SwapCheck`."""
        from cosim.roles import check_swaps

        estimator = self.estimator if estimator is None else estimator
        if estimator not in self._swap_checks:
            self._swap_checks[estimator] = check_swaps(self.system, self.swaps, estimator, self.spec.plant)
        return self._swap_checks[estimator]

    @property
    def skipped(self):
        """One line per swapped FMU that lacks optional ports of its role: what the run skips."""
        return list(dict.fromkeys(line for name in self.compared for line in self.swap_check(name).skipped))

    def fmus(self, estimator=None):
        """The FMU file of each instance, the swaps applied."""
        estimator = self.estimator if estimator is None else estimator
        return dict(self.system.fmu_paths(self.fmu_dir, estimator, self.spec.plant), **self.swaps)

    def connections(self, estimator=None):
        """The wiring of a run with ``estimator``: ``[(from, output, to, input), ...]``."""
        estimator = self.estimator if estimator is None else estimator
        if self._wiring_from_ssd:
            from cosim.assembly import system_connections

            wiring = system_connections(self.fmu_dir, self.system, estimator, self.spec.plant)
        else:
            # the pure models need no build: the wiring is the system's own
            # description, which the SSPs are written from
            wiring = self.system.wiring(None, estimator, self.spec.plant)
        # inputs of their roles' optional ports that a swapped FMU lacks stay unconnected
        dropped = builtins.set(self.swap_check(estimator).dropped)
        return [c for c in wiring if tuple(c) not in dropped]

    def run(self, estimator=None, case=None):
        """Run the case (or ``case``, an overlay of it) with ``estimator`` in the loop.

        Returns
        -------
        cosim.results.Result

        Raises
        ------
        quadpayload_util.interrupt.Interrupted
            On Ctrl-C, with the rows completed.
        """
        return run_case(self.spec, self.case if case is None else case, self.fmus(estimator),
                        self.connections(estimator))


def configure(spec, voice=API, compare=False, build=None, before_build=None):
    """Check ``spec`` against its case, its system and its FMUs, before any
    FMU is built or loaded; then build the FMUs if they are missing from
    the default folder, and read the swapped ones.

    Parameters
    ----------
    spec : RunSpec
        The run.
    voice : cosim.spec.Voice
        How the messages name the options: :data:`cosim.spec.API` (keywords)
        or :data:`cosim.spec.COMMAND_LINE` (flags).
    compare : bool
        Each of the system's estimators is run in turn (their FMUs are built).
    build : bool, optional
        Build missing FMUs; None: unless the pure models run (``master="python"``).
    before_build : callable, optional
        Called once every option is checked, before anything is built
        (the command line makes its output folder there).

    Returns
    -------
    Setup

    Raises
    ------
    ConfigurationError
        What is wrong, in ``voice``; also for an SSP that cannot be read or
        an unknown case (SSPError, KeyError, OutputError are turned into it
        by :func:`simulate`).
    """
    import sys

    from cosim.assembly import ensure_fmus
    from cosim.cases import get_case
    from cosim.master import number_of_steps
    from cosim.system import FMU3_DIR, FMU_DIR, STEP_SIZE, get_system

    if not isinstance(spec, RunSpec):
        raise TypeError(f"configure: expected a RunSpec, got {spec!r}")
    master = spec.master
    case = get_case(spec.case)
    system = get_system(case.system)
    chosen = system.variant(spec.estimator, spec.plant)
    estimator, plant = chosen[0][1], chosen[1][1]
    if spec.record is not None and master not in ("fmpy", "python"):
        raise ConfigurationError(f"{voice('record')} writes a CSV of the chosen outputs only: use it with the "
                                 "fmpy (or python) master")
    if compare and spec.estimator not in (None, next(iter(system.estimators))):
        raise ConfigurationError(f"{voice('compare_estimators')} puts each estimator in the loop: not with "
                                 f"{voice('estimator')}")
    if spec.stop_time is not None:
        number_of_steps(0.0, spec.stop_time, STEP_SIZE)
    if master not in ("fmpy", "python") and spec.algorithm != "gauss-seidel":
        raise ConfigurationError(f"{voice('algorithm')} applies to the fmpy and python masters; {master} always "
                                 "steps Jacobi")
    if spec.fmi == 3 and master == "libcosim":
        raise ConfigurationError(f"{voice('fmi')} 3: libcosim (libcosimpy 0.0.6) loads FMI 1.0 and 2.0 FMUs "
                                 "only; use the fmpy master or ecos")
    if before_build is not None:
        before_build()
    fmu_dir = Path(FMU_DIR if spec.fmus is None else spec.fmus).resolve()
    if spec.fmi == 3 and fmu_dir == FMU_DIR:
        fmu_dir = FMU3_DIR
    compared = [name for name in system.estimators if name != "truth"] if compare else [estimator]
    built = master != "python" if build is None else build
    if built:
        files = builtins.set()
        for name in compared:
            files.update(system.fmu_files(name, spec.plant).values())
        ensure_fmus(fmu_dir, system, sorted(files))
    swaps = check_swaps_exist(spec.swaps, list(system.fmus), voice)
    moved_parameters(system, spec.parameters, swaps, voice)
    setup = Setup(spec, case, system, estimator, plant, fmu_dir, swaps, compared, built)
    for line in setup.skipped:  # each swapped FMU against its role, before anything is instantiated
        print(f"note: {line}", file=sys.stderr)
    return setup


def moved_parameters(system, values, swaps, voice=API):
    """Refuse, with where they are now, the commanded trajectory's parameters
    set on our controller (they are the trajectory instance's)."""
    from fmus.controls import TRAJECTORY

    moved = {p.name for p in TRAJECTORY} | {"y_ref", "psi_ref"}
    if "trajectory" not in system.fmus or "controller" in swaps:
        return
    wrong = [name for name in values.get("controller", {}) if name in moved]
    if wrong:
        where = (lambda name: f"--set trajectory.{name}=... (not controller.{name})") if voice is COMMAND_LINE \
            else (lambda name: f"parameters['trajectory'][{name!r}] (not ['controller'][{name!r}])")
        raise ConfigurationError("the commanded trajectory is the trajectory instance's: "
                                 + ", ".join(where(name) for name in wrong))


def simulate(case, **options):
    """Run a case; the Python form of ``python cosim/run.py CASE``.

    Parameters
    ----------
    case : str or RunSpec
        A name of :data:`cosim.CASES`, or a whole :class:`RunSpec` (then no
        other keyword).
    **options
        The fields of :class:`RunSpec` as keywords: ``set`` (or
        ``parameters``): ``{"plant.m_l": 0.3}`` or ``{"plant": {"m_l": 0.3}}``;
        ``swap`` (or ``swaps``): ``{"estimator": "Other.fmu"}``;
        ``estimator``, ``plant``, ``stop_time``, ``algorithm``, ``master``
        (one of :data:`MASTERS`), ``record`` (``["plant.x_Q"]``), ``fmi``
        (2 or 3), ``fmus`` (the folder of the FMUs; the default one is built
        if missing).

    Returns
    -------
    Simulation
        The run (an FMU that fails is in it: ``error``, ``ok`` false, with
        every row up to the failure); its CSV is the bytes run.py writes.

    Raises
    ------
    ConfigurationError
        A value that does not fit the case, its system or its FMUs, named
        by its keyword, before anything runs.
    quadpayload_util.interrupt.Interrupted
        On Ctrl-C, with the rows completed.
    """
    from quadpayload_util.files import OutputError
    from cosim.ssp import SSPError

    if isinstance(case, RunSpec) and options:
        raise ConfigurationError(f"simulate: a RunSpec is the whole run; change it with spec.replace("
                                 f"{', '.join(f'{k}=...' for k in options)}) instead of keywords")
    check_keywords("simulate", options, RUN_KEYWORDS,
                   " (a Simulation stays in memory: to_csv(path) writes its CSV, plot(path) its figure)"
                   if {"out", "plot"} & set(options) else "")
    spec = run_spec(case, **options)
    try:
        setup = configure(spec)
        result = setup.run()
    except ConfigurationError:
        raise
    except (SSPError, KeyError, OutputError) as error:
        raise ConfigurationError(error.args[0] if error.args else str(error)) from error
    return simulation_of(setup, result)


def simulation_of(setup, result, case=None):
    """The :class:`Simulation` of ``setup``'s run ``result`` (of ``case``, an overlay, if given)."""
    spec = setup.spec

    def rerun(changes):
        overlay = setup.case._replace(parameters=merge(setup.case.parameters, changes))
        return simulation_of(setup, setup.run(case=overlay), overlay)

    return Simulation(setup.case if case is None else case, spec.case, setup.system, setup.estimator, setup.plant,
                      result, spec.stop_time is None, spec.record is not None, rerun, spec=spec)
