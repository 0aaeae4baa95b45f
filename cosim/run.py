"""Run one of the paper's cases through the FMUs: ``python cosim/run.py case2``.

Writes ``<out>/<case>.csv`` (``<case>_truth.csv`` with ``--estimator truth``),
one column per output of every FMU, and ``<out>/<case>.png`` with the paper's
plots (both runs overlaid when both CSVs exist), and prints the case's metrics
beside the bounds it must meet.  Exit status: 0 on success, 1 if an FMU failed
(the CSV then holds every step up to the failure) or a file could not be
written, 2 for a configuration error, 130 if interrupted (Ctrl-C: the CSV
holds every completed communication point); see the README's "Exit statuses".
"""
if __name__ == "__main__":  # hold Ctrl-C from the first line on: see cosim/interrupt.py, install
    import signal as _signal

    _EARLY_SIGINT = []
    _signal.signal(_signal.SIGINT, lambda signum, frame: _EARLY_SIGINT.append(signum))

import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script: the project as installed (pip install -e .), this checkout's
    try:
        from cosim.checkout import require
    except ModuleNotFoundError as _error:  # nothing installed: one line, not a traceback
        print(f"error: {_error}: run pip install -e . in {Path(__file__).resolve().parent.parent} first",
              file=sys.stderr)
        sys.exit(2)
    require(Path(__file__).resolve().parent.parent)

if __name__ == "__main__":
    from cosim import interrupt

    interrupt.install(_EARLY_SIGINT)

import argparse  # noqa: E402

import numpy as np  # noqa: E402

from cosim import interrupt  # noqa: E402,F811
from cosim.archives import check_archive  # noqa: E402
from cosim.validate import result_size_problem  # noqa: E402
from cosim.files import WriteError  # noqa: E402
from cosim.cases import CASES, get_case  # noqa: E402
from cosim.master import ALGORITHMS, ConfigurationError, Master, number_of_steps  # noqa: E402
from cosim.ssp import SSPError  # noqa: E402
from cosim.results import OutputError, format_metrics, metrics, output_folder, read_csv, write_csv  # noqa: E402
from cosim.system import FMU3_DIR, FMU_DIR, STEP_SIZE, SYSTEMS, get_system  # noqa: E402

#: fmpy: our master over the FMUs; python: the same system over the pure
#: models (cosim/runner.py, the FMUs' numbers without FMI); the engines from SSPs
MASTERS = ("fmpy", "python", "libcosim", "ecos")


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
    from cosim.ssp import stale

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
    from cosim.ssp import read_connections

    check_archive(fmu_dir.parent / system.ssp)  # and the FMUs among its resources
    connections, _ = read_connections(fmu_dir.parent / system.ssp)
    return system.wiring(connections, estimator, plant)


def parse_swap(items, instances):
    """``["estimator=Other.fmu"]`` -> ``{"estimator": Path("Other.fmu")}``."""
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
    from fmpy import read_model_description

    parameters = {instance: dict(values) for instance, values in case.parameters.items()}
    for instance in sorted(set(swapped) & set(parameters)):
        names = {v.name for v in read_model_description(str(fmus[instance])).modelVariables}
        left_out = sorted(set(parameters[instance]) - names)
        if left_out:
            print(f"note: {fmus[instance].name} in {instance}'s place has no {', '.join(left_out)}: "
                  f"the case's values for them are left out", file=sys.stderr)
        parameters[instance] = {k: v for k, v in parameters[instance].items() if k in names}
    return parameters


def simulate(args, case, fmus, connections):
    """Run the case with the chosen master; return a Result."""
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

    from cosim.engines import EngineError, run_ecos, run_libcosim
    from cosim.master import Result
    from cosim.ssp import write_ssp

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


def report(result, csv_path):
    """Write the CSV and the FMUs' warnings; return False if the run failed."""
    write_csv(csv_path, result.columns, result.data)
    for message in result.warnings:
        print(message, file=sys.stderr)
    if result.error:
        print(f"error: {result.error}", file=sys.stderr)
        reached = f"up to t = {result.data[-1, 0]:g} s" if len(result.data) else "with no step completed"
        print(f"wrote {csv_path} {reached}", file=sys.stderr)
        return False
    return True


def timing(result):
    simulated = result.data[-1, 0] - result.data[0, 0]
    return [("wall time", result.wall_time, "s", "", None),
            ("real-time factor", simulated / result.wall_time, "", "", None)]


def _variant_names(kind):
    names = []
    for system in SYSTEMS.values():
        names += [n for n in getattr(system, kind) if n not in names]
    return names


def add_run_options(parser):
    """The options that say what one run is: ``--set``, ``--swap``,
    ``--estimator``, ``--plant``, ``--algorithm``, ``--fmus``, ``--stop-time``
    (shared with the sweep, cosim/sweeps/cli.py)."""
    parser.add_argument("--set", action="append", default=[], metavar="INSTANCE.NAME=VALUE",
                        help="override a parameter, e.g. --set plant.m_l=0.3 (repeatable)")
    parser.add_argument("--swap", action="append", default=[], metavar="INSTANCE=FMU",
                        help="replace an instance's FMU, e.g. --swap estimator=Other.fmu (repeatable)")
    parser.add_argument("--estimator", default=None,
                        help=f"what feeds the controller the swing: {', '.join(_variant_names('estimators'))} "
                             "(default: the system's first, the CDKF; 'truth': the true swing)")
    parser.add_argument("--plant", default=None,
                        help=f"the plant: {', '.join(_variant_names('plants'))} (default: the system's own; "
                             "3d on a planar case: the spatial 8-DOF plant, restricted to the plane by the "
                             "planar controller)")
    parser.add_argument("--algorithm", choices=ALGORITHMS, default="gauss-seidel",
                        help="the fmpy master's order (libcosim and ecos always step Jacobi)")
    parser.add_argument("--fmus", default=str(FMU_DIR),
                        help="folder of the FMUs, with the systems' SSPs in its parent (default: build/fmus)")
    parser.add_argument("--stop-time", type=float, default=None, help="override the case's stop time (s)")


def main(argv=None):
    parser = argparse.ArgumentParser(description="Run a case of the quad-payload co-simulation.")
    parser.add_argument("case", help=f"one of: {', '.join(CASES)}")
    parser.add_argument("--out", default="results", help="output folder (default: results)")
    add_run_options(parser)
    parser.add_argument("--compare-estimators", action="store_true",
                        help="run the case with each of the system's estimators in the loop; compare them")
    parser.add_argument("--master", choices=MASTERS, default="fmpy",
                        help="the co-simulation engine (default: the project's fmpy master)")
    parser.add_argument("--fmi", choices=("2", "3"), default="2",
                        help="run the FMI 2.0 FMUs (build/fmus, the default) or the FMI 3.0 ones (build/fmus3; "
                             "with --fmus, that folder's; the fmpy master or ecos); --swap may mix both")
    parser.add_argument("--no-plot", action="store_true", help="write the CSV only")
    parser.add_argument("--record", metavar="INSTANCE.VARIABLE,...",
                        help="record only these outputs, e.g. plant.x_Q,plant.phi_l (with --no-plot; "
                             "no metrics: they need every output)")
    parser.add_argument("--animate", action="store_true",
                        help="also write <out>/<case>.mp4 (.gif without imageio-ffmpeg): the flight, to scale")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="the animation's playback speed: flight seconds per video second (default: 1, real time)")
    parser.add_argument("--fps", type=float, default=25.0, help="the animation's frames per second (default: 25)")
    args = parser.parse_args(argv)
    reached = []  # the end of each run that returned: what "interrupted at" reports
    try:
        return _main(args, reached)
    except WriteError as error:  # a full disk, say: the file's final name holds nothing half-written
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C outside a run (cosim/interrupt.py): what was written stays
        where = f"t = {reached[-1]:g} s" if reached else "before the first communication point"
        print(f"interrupted {where}", file=sys.stderr)
        return interrupt.EXIT_INTERRUPTED


def _main(args, reached):
    try:
        case = get_case(args.case)
        system = get_system(case.system)
        chosen = system.variant(args.estimator, args.plant)
        estimator = chosen[0][1]
        parse_set(args.set)  # report a malformed --set before any work
        if args.record is not None:
            parse_record(args.record)
            if not args.no_plot or args.master not in ("fmpy", "python") or args.compare_estimators:
                raise ConfigurationError("--record writes a CSV of the chosen outputs only: use it with --no-plot, "
                                         "the fmpy or python master and no --compare-estimators")
        if args.animate:
            from cosim.animate import check_options

            check_options(args)
        if args.compare_estimators and args.estimator not in (None, next(iter(system.estimators))):
            raise ConfigurationError("--compare-estimators puts each estimator in the loop: not with --estimator")
        if args.stop_time is not None:
            number_of_steps(0.0, args.stop_time, STEP_SIZE)
        if args.master not in ("fmpy", "python") and args.algorithm != "gauss-seidel":
            raise ConfigurationError(f"--algorithm applies to the fmpy and python masters; {args.master} always "
                                     "steps Jacobi")
        if args.fmi == "3" and args.master == "libcosim":
            raise ConfigurationError("--fmi 3: libcosim (libcosimpy 0.0.6) loads FMI 1.0 and 2.0 FMUs only; "
                                     "use the fmpy master or ecos")
        out = output_folder(args.out)  # before any FMU is built or loaded
        fmu_dir = Path(args.fmus).resolve()
        if args.fmi == "3" and fmu_dir == FMU_DIR:
            fmu_dir = FMU3_DIR
        compared = [name for name in system.estimators if name != "truth"] if args.compare_estimators else [estimator]
        files = set()
        for name in compared:
            files.update(system.fmu_files(name, args.plant).values())
        ensure_fmus(fmu_dir, system, sorted(files))
        swaps = parse_swap(args.swap, list(system.fmus))
        if args.compare_estimators:
            return compare_estimators(args, case, system, compared, swaps, fmu_dir, out, reached)
        fmus = dict(system.fmu_paths(fmu_dir, estimator, args.plant), **swaps)
        result, stopped = simulate_or_stop(args, case, fmus, system_connections(fmu_dir, system, estimator, args.plant),
                                           reached)
    except (ConfigurationError, SSPError, KeyError, OutputError) as error:
        print(f"error: {error.args[0] if error.args else error}", file=sys.stderr)
        return 2

    default = next(iter(system.estimators))
    csv_path = out / f"{args.case}{_suffix(estimator, default)}.csv"
    title = run_title(case, args)
    if stopped:
        report(result, csv_path)
        return interrupted(args, case, system, result, csv_path, out, title,
                           {system.estimators[estimator].description: (result.columns, result.data)})
    if not report(result, csv_path):
        return 1
    how = (args.algorithm if args.master == "fmpy" else f"python master, {args.algorithm}" if args.master == "python"
           else f"{args.master}, jacobi")
    swapped = [f"{name}={path.name}" for name, path in fmus.items()
               if path != fmu_dir / system.fmu_files(estimator, args.plant)[name]]
    label = system.estimators[estimator].description if not swapped else ", ".join(swapped)
    print(f"{title} [{label}, {how}]")
    bounds = [] if args.record else metrics(case, result.columns, result.data, whole=args.stop_time is None)
    print(format_metrics(bounds, timing(result)))
    print(f"wrote {csv_path}")
    # The case's overlays: the same run with some parameters changed (the rigid rod).
    overlays = {}
    for name, changes in case.overlays:
        overlay, stopped = simulate_or_stop(args, case._replace(parameters=merge(case.parameters, changes)), fmus,
                                            system_connections(fmu_dir, system, estimator, args.plant), reached)
        path = out / f"{args.case}_{name}{_suffix(estimator, default)}.csv"
        if stopped:
            report(overlay, path)
            runs = {system.estimators[estimator].description: (result.columns, result.data), **overlays,
                    name: (overlay.columns, overlay.data)}
            return interrupted(args, case, system, overlay, path, out, title, runs)
        if not report(overlay, path):
            return 1
        print(f"wrote {path} ({name}: {', '.join(f'{i}.{k} = {v:g}' for i, c in changes.items() for k, v in c.items())})")
        overlays[name] = (overlay.columns, overlay.data)
    if not args.no_plot:
        import cosim.plots

        # The run with the estimator and the run with the true swing, overlaid when both exist.
        runs = {}
        for mode in (default, "truth"):
            path = out / f"{args.case}{_suffix(mode, default)}.csv"
            if path.exists():
                runs[system.estimators[mode].description] = read_csv(path)
        runs.update(overlays)
        figures = getattr(cosim.plots, case.plot or system.plot)(out / args.case, title, runs)
        for figure in figures:
            print(f"wrote {figure}")
    if args.animate:
        from cosim.animate import animate_case

        print(animate_case(out / csv_path.stem, result, case.title, args.fps, args.speed))
    return 0


def run_title(case, args):
    """The case's title, and what --set changed of it: the title describes
    the case's own values (e.g. "released at phi_l = 30 deg")."""
    if not args.set:
        return case.title
    return f"{case.title}; run with {', '.join(item.strip() for item in args.set)}"


def simulate_or_stop(args, case, fmus, connections, reached):
    """:func:`simulate`, and whether Ctrl-C cut the run short: ``(result, stopped)``."""
    try:
        result, stopped = simulate(args, case, fmus, connections), False
    except interrupt.Interrupted as stop:
        result, stopped = stop.result, True
    if len(result.data):
        reached.append(float(result.data[-1, 0]))
    return result, stopped


def interrupted(args, case, system, result, csv_path, out, title, runs):
    """After Ctrl-C stopped a run: its CSV is written (every completed
    communication point); one line on stderr, the figure of what ran
    (``runs``, as the plot functions take them), status 130."""
    where = f"at t = {result.data[-1, 0]:g} s" if len(result.data) else "before the first communication point"
    print(f"interrupted {where}", file=sys.stderr)
    print(f"wrote {csv_path}")
    if not args.no_plot and args.record is None and all(len(data) > 1 for _, data in runs.values()):
        import cosim.plots

        for figure in getattr(cosim.plots, case.plot or system.plot)(out / args.case, title, runs):
            print(f"wrote {figure}")
    return interrupt.EXIT_INTERRUPTED


def _suffix(estimator, default):
    return "" if estimator == default else f"_{estimator}"


def compare_estimators(args, case, system, estimators, swaps, fmu_dir, out, reached):
    """The case with each of the system's estimators in the loop in turn."""
    runs = {}
    default = next(iter(system.estimators))
    for name in estimators:
        fmus = dict(system.fmu_paths(fmu_dir, name, args.plant), **swaps)
        result, stopped = simulate_or_stop(args, case, fmus, system_connections(fmu_dir, system, name, args.plant),
                                           reached)
        csv_path = out / f"{args.case}{_suffix(name, default)}.csv"
        if stopped:
            report(result, csv_path)
            where = f"at t = {result.data[-1, 0]:g} s" if len(result.data) else "before the first communication point"
            print(f"interrupted {where} ({name} in the loop)", file=sys.stderr)
            print(f"wrote {csv_path}")
            return interrupt.EXIT_INTERRUPTED
        if not report(result, csv_path):
            return 1
        print(f"wrote {csv_path}")
        runs[name.upper()] = result
    whole = args.stop_time is None
    rows = {label: metrics(case, r.columns, r.data, whole) + timing(r) for label, r in runs.items()}
    print(f"{run_title(case, args)}: estimators compared")
    print(f"{'metric':<34} " + " ".join(f"{label:>12}" for label in rows) + "  unit   bound")
    for table in zip(*rows.values()):
        print(f"{table[0][0]:<34} " + " ".join(f"{row[1]:>12.4g}" for row in table)
              + f"  {table[0][2]:<6} {table[0][3]}")
    if not args.no_plot:
        from cosim.plots import plot_estimators

        figure = plot_estimators(out / f"{args.case}_estimators.png", run_title(case, args),
                                 {label: (r.columns, r.data) for label, r in runs.items()})
        print(f"wrote {figure}")
    return 0


if __name__ == "__main__":
    # a Ctrl-C while the modules import or the options are read: nothing ran yet
    sys.exit(interrupt.run_main(main, message="interrupted before the first communication point"))
