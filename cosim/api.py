"""Run a case from Python: ``cosim.simulate("case1", estimator="ekf")``, and
sweep one: ``cosim.sweep("case1", vary={"plant.m_l": "uniform:0.3:0.7"}, runs=100)``.

The work of ``python cosim/run.py`` is here: :func:`configure` checks a
run's options in the order run.py checks them, with the messages it prints,
builds the FMUs if they are missing and reads the swapped ones; its
:class:`Setup` wires and runs the case (:func:`run_case`).  :func:`simulate`
is those two, and run.py a command line over them, so that
:meth:`Simulation.to_csv` writes the bytes ``run.py`` writes.  A
configuration error raises :class:`cosim.ConfigurationError` with the
message the command line prints after ``error:``; an FMU that fails is in
the result (``error``, ``ok`` false), with every row up to the failure, as
in the CSV of a failed ``run.py``.

``master="python"`` runs the same system over the pure models
(:class:`cosim.runner.Runner`: the FMUs' numbers to the bit, no FMU build
needed); ``"libcosim"`` and ``"ecos"`` the SSP in those engines.

:func:`sweep` runs a sweep as ``python cosim/sweep.py`` does (the command
line is :func:`run_sweep` with its parsed options) and returns a
:class:`SweepResult`: runs.csv's table, the folder, the summary.

The options' parsing is in :mod:`cosim.options`, the result in
:mod:`cosim.simulation`, the sweep in :mod:`cosim.sweeps.api` (``sweep``,
``SweepResult`` and ``run_sweep`` are here too, for the callers of before).
Nothing here loads fmpy at import: ``import cosim`` stays free of it.
"""
import argparse
import builtins
from pathlib import Path

import numpy as np

from quadpayload_util.errors import ConfigurationError
from cosim.options import (_record_text, _set_items, _swap_items, merge, parse_record,  # noqa: F401
                           parse_set, parse_value)
from cosim.simulation import MetricRow, Simulation  # noqa: F401

MASTERS = ("fmpy", "python", "libcosim", "ecos")


def ensure_fmus(fmu_dir, system, files):
    """Build the FMUs and the SSPs if they are missing from the default build
    folder, or if the system's SSP no longer matches the system description
    in cosim/system.py; in any other folder, refuse with a message."""
    import sys

    from quadpayload_util.locations import build_command
    from cosim.ssp import stale
    from cosim.system import FMU3_DIR, FMU_DIR

    needed = [fmu_dir / name for name in files] + [fmu_dir.parent / system.ssp]
    missing = sorted({path.name for path in needed if not path.exists()})
    outdated = None if missing else stale(fmu_dir.parent / system.ssp, system)
    if (missing or outdated) and fmu_dir in (FMU_DIR, FMU3_DIR):
        why = f"{', '.join(missing)} missing" if missing else outdated
        print(f"building the FMUs into {fmu_dir.parent} ({why}): {build_command()}", file=sys.stderr)
        from cosim.assembly import build_all, build_all3

        build_all(fmu_dir.parent, quiet=True)
        if fmu_dir == FMU3_DIR:
            build_all3(fmu_dir.parent, quiet=True)
    elif missing:
        raise ConfigurationError(
            f"{fmu_dir} (or its parent) lacks {', '.join(missing)}: run {build_command()} --out {fmu_dir.parent}")
    elif outdated:
        raise ConfigurationError(f"{outdated}: run {build_command()} --out {fmu_dir.parent}")


def system_connections(fmu_dir, system, estimator=None, plant=None):
    """The wiring, read from the system's SSD (the one source of the
    connections), which build_fmus.py writes into the build folder, with the
    chosen variants applied."""
    from quadpayload_util.archives import check_archive
    from cosim.ssp import read_connections

    check_archive(fmu_dir.parent / system.ssp)  # and the FMUs among its resources
    connections, _ = read_connections(fmu_dir.parent / system.ssp)
    return system.wiring(connections, estimator, plant)


def parse_swap(items, instances):
    """``["estimator=Other.fmu"]`` -> ``{"estimator": Path("Other.fmu")}``."""
    from quadpayload_util.archives import check_archive

    out = {}
    for item in items:
        instance, eq, path = item.partition("=")
        if not eq or not instance or not path:
            raise ConfigurationError(f"--swap {item!r}: expected instance=path/to/Other.fmu")
        if instance not in instances:
            raise ConfigurationError(f"--swap {item!r}: no instance {instance!r} (instances: {', '.join(instances)})")
        if not Path(path).is_file():
            raise ConfigurationError(f"--swap {item!r}: no file {path}")
        check_archive(path, f"--swap {item}")  # before any engine unpacks it (quadpayload_util/archives.py)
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
    from cosim.loading import FMUInstance

    # What the fmpy master checks first: a safe archive, a library for this
    # machine, and room in memory for the results the engine preallocates.
    outputs = sum(len(FMUInstance(name, path).outputs) for name, path in fmus.items())
    problem = result_size_problem(number_of_steps(0.0, stop_time, STEP_SIZE) + 1, 1 + outputs)
    if problem:
        raise ConfigurationError(problem)
    return run_engine(args, case, fmus, connections, parameters, stop_time)


def run_engine(args, case, fmus, connections, parameters, stop_time):
    """Run the case in libcosim or ecos, from an SSP of exactly this system."""
    import tempfile
    import time

    from quadpayload_util import interrupt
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
        self._swap_checks = {}

    def swap_check(self, estimator=None):
        """The swapped FMUs checked against their roles (:func:`cosim.roles.check_swaps`)
        for a run with ``estimator``: a :class:`cosim.roles.SwapCheck`."""
        from cosim.roles import check_swaps

        estimator = self.estimator if estimator is None else estimator
        if estimator not in self._swap_checks:
            self._swap_checks[estimator] = check_swaps(self.system, self.swaps, estimator, self.args.plant)
        return self._swap_checks[estimator]

    @property
    def skipped(self):
        """One line per swapped FMU that lacks optional ports of its role: what the run skips."""
        return list(dict.fromkeys(line for name in self.compared for line in self.swap_check(name).skipped))

    def fmus(self, estimator=None):
        """The FMU file of each instance, ``--swap`` applied."""
        estimator = self.estimator if estimator is None else estimator
        return dict(self.system.fmu_paths(self.fmu_dir, estimator, self.args.plant), **self.swaps)

    def connections(self, estimator=None):
        estimator = self.estimator if estimator is None else estimator
        if self._wiring_from_ssd:
            wiring = system_connections(self.fmu_dir, self.system, estimator, self.args.plant)
        else:
            # the pure models need no build: the wiring is the system's own
            # description, which the SSPs are written from
            wiring = self.system.wiring(None, estimator, self.args.plant)
        # inputs of their roles' optional ports that a swapped FMU lacks stay unconnected
        dropped = builtins.set(self.swap_check(estimator).dropped)
        return [c for c in wiring if tuple(c) not in dropped]

    def run(self, estimator=None, case=None):
        """The case (or ``case``, an overlay of it) with ``estimator`` in the loop: a Result
        (:class:`quadpayload_util.interrupt.Interrupted` on Ctrl-C, with the rows completed)."""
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
    import sys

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

        check_options(args, case.stop_time if args.stop_time is None else args.stop_time)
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
        from quadpayload_util.files import output_folder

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
    moved_parameters(system, parse_set(args.set), swaps)
    setup = Setup(args, case, system, estimator, plant, fmu_dir, swaps, compared, out, built)
    for line in setup.skipped:  # each swapped FMU against its role, before anything is instantiated
        print(f"note: {line}", file=sys.stderr)
    return setup


def moved_parameters(system, values, swaps):
    """Refuse, with where they are now, the commanded trajectory's parameters
    set on our controller (they are the trajectory instance's)."""
    from fmus.controls import TRAJECTORY

    moved = {p.name for p in TRAJECTORY} | {"y_ref", "psi_ref"}
    if "trajectory" not in system.fmus or "controller" in swaps:
        return
    wrong = [name for name in values.get("controller", {}) if name in moved]
    if wrong:
        raise ConfigurationError("the commanded trajectory is the trajectory instance's: "
                                 + ", ".join(f"--set trajectory.{name}=... (not controller.{name})" for name in wrong))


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
    from quadpayload_util.files import OutputError
    from cosim.ssp import SSPError
    from cosim.system import FMU_DIR

    if not isinstance(case, str):
        raise TypeError(f"simulate: case must be the name of a case, such as 'case1', got {case!r}; "
                        "run several cases with one simulate() call each")
    if stop_time is not None and (isinstance(stop_time, bool) or not isinstance(stop_time, (int, float))):
        raise TypeError(f"simulate: stop_time must be a number of seconds or None, got {stop_time!r}")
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


def __getattr__(name):
    # the sweep's API lives with the sweeps; its names stay importable from here
    if name in ("sweep", "SweepResult", "run_sweep", "sweep_arguments"):
        from cosim.sweeps import api as sweeps_api

        return getattr(sweeps_api, name)
    raise AttributeError(f"module 'cosim.api' has no attribute {name!r}")
