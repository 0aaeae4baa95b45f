"""Run one of the paper's cases through the FMUs: ``python cosim/run.py case2``.

Writes ``<out>/<case>.csv`` (``<case>_truth.csv`` with ``--estimator truth``),
one column per output of every FMU, and ``<out>/<case>.png`` with the paper's
plots (both runs overlaid when both CSVs exist), and prints the case's metrics
beside the bounds it must meet.  Exit status: 0 on success, 1 if an FMU failed
(the CSV then holds every step up to the failure) or a file could not be
written, 2 for a configuration error, 3 if the whole case ran and missed a
bound of its metrics, 130 if interrupted (Ctrl-C: the CSV
holds every completed communication point); see the README's "Exit statuses".

A command line over the API: :func:`spec_of` reads the options' text into
a :class:`cosim.spec.RunSpec` (the one place a run's text becomes values),
:func:`cosim.api.configure` checks it and builds the FMUs, ``Setup.run``
runs the case, as ``cosim.simulate`` does; here are the options, what is
printed and written, the exit statuses.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)

import argparse  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from quadpayload_util import interrupt  # noqa: E402
from quadpayload_util.files import WriteError  # noqa: E402
from cosim.options import check_known_options, merge, parse_record, parse_set, parse_swap, value_text  # noqa: E402
from cosim.cases import CASES, GENERIC_METRICS, get_case  # noqa: E402
from quadpayload_util.errors import ConfigurationError  # noqa: E402
from cosim.ssp import SSPError  # noqa: E402
from cosim.results import format_metrics, metrics, read_csv, write_csv  # noqa: E402
from quadpayload_util.files import OutputError, output_folder  # noqa: E402
from cosim.spec import ALGORITHMS, COMMAND_LINE, MASTERS, RunSpec  # noqa: E402
from cosim.api import configure  # noqa: E402
from cosim.system import FMU_DIR, SYSTEMS  # noqa: E402


#: the exit status of a run that reached its stop time with a bound of its metrics not met
EXIT_BOUND_MISSED = 3


def report(result, csv_path, stopped=False):
    """Write the CSV and the FMUs' warnings; return False if the run failed.
    A Ctrl-C while the CSV is written takes effect once it is whole: the
    rows are complete, and a file cut off would lose all of them.  A run
    that failed or was stopped (``stopped``) keeps the CSV it replaces as
    ``<name>.previous.csv``, and says so: a half run does not silently take
    the place of the last whole one."""
    kept = None
    if (result.error or stopped) and csv_path.is_file():
        # a second name for the old file; the new one then replaces only the first
        # (written whole or not at all: quadpayload_util/files.py), so a write that fails leaves both as they were
        kept = csv_path.with_name(f"{csv_path.stem}.previous.csv")
        kept.unlink(missing_ok=True)
        try:
            os.link(csv_path, kept)
        except OSError:  # a file system without hard links
            import shutil

            shutil.copy2(csv_path, kept)
    try:
        with interrupt.deferred():
            write_csv(csv_path, result.columns, result.data)
    except BaseException:
        if kept is not None:
            kept.unlink(missing_ok=True)
        raise
    if kept is not None:
        print(f"kept the previous {csv_path.name} as {kept}", file=sys.stderr)
    if interrupt.take():
        print(f"wrote {csv_path}")
        raise KeyboardInterrupt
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
                        help="folder of the FMUs, with the systems' SSPs in its parent (default: the checkout's build/fmus; "
                             "installed without one ~/.local/share/quadpayload/fmus; $QUADPAYLOAD_BUILD_DIR/fmus if set)")
    parser.add_argument("--stop-time", type=float, default=None, help="override the case's stop time (s)")


def spec_of(args):
    """The :class:`cosim.spec.RunSpec` of the options :func:`add_run_options`
    adds (and ``--master``, ``--record``, ``--fmi`` where the command has
    them), parsed: ConfigurationError naming the flag of a malformed one."""
    fmus = Path(args.fmus)
    return RunSpec(args.case, parameters=parse_set(args.set), estimator=args.estimator, plant=args.plant,
                   swaps=parse_swap(args.swap), stop_time=args.stop_time, algorithm=args.algorithm,
                   master=getattr(args, "master", "fmpy"), record=parse_record(getattr(args, "record", None)),
                   fmi=int(getattr(args, "fmi", "2")),
                   fmus=None if fmus.resolve() == FMU_DIR.resolve() else fmus)


def reproduce_command(spec):
    """The ``python cosim/run.py`` command line that runs ``spec`` (a RunSpec):
    its options at their defaults left out, each parameter as ``--set``."""
    parts = ["python", "cosim/run.py", spec.case]
    for instance, values in spec.parameters.items():
        for name, value in values.items():
            parts += ["--set", f"{instance}.{name}={value_text(value)}"]
    if spec.stop_time is not None:
        parts += ["--stop-time", repr(spec.stop_time)]
    for option in ("estimator", "plant"):
        if getattr(spec, option):
            parts += [f"--{option}", getattr(spec, option)]
    if spec.algorithm != "gauss-seidel":
        parts += ["--algorithm", spec.algorithm]
    if spec.master != "fmpy":
        parts += ["--master", spec.master]
    if spec.record is not None:
        parts += ["--record", ",".join(spec.record)]
    if spec.fmi != 2:
        parts += ["--fmi", str(spec.fmi)]
    for instance, path in spec.swaps.items():
        parts += ["--swap", f"{instance}={path}"]
    if spec.fmus is not None:
        parts += ["--fmus", str(spec.fmus)]
    return " ".join(parts)


def main(argv=None):
    parser = build_parser()
    check_known_options(parser, sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    if not args.animate and (args.speed is not None or args.fps is not None):
        parser.error("--speed and --fps set the animation's playback: use them with --animate")
    args.speed = 1.0 if args.speed is None else args.speed
    args.fps = 25.0 if args.fps is None else args.fps
    reached = []  # the end of each run that returned: what "interrupted at" reports
    try:
        return _main(args, reached)
    except WriteError as error:  # a full disk, say: the file's final name holds nothing half-written
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C outside a run (quadpayload_util/interrupt.py): what was written stays
        where = f"at t = {reached[-1]:g} s" if reached else "before the first communication point"
        print(f"interrupted {where}", file=sys.stderr)
        return interrupt.EXIT_INTERRUPTED


def build_parser():
    """run.py's options: an argparse parser."""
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
    parser.add_argument("--animate", nargs="?", const=True, default=None, metavar="FILE.gif|FILE.mp4",
                        help="also write the flight, to scale, as an animation: alone, <out>/<case>.mp4 (.gif "
                             "without imageio-ffmpeg); with a file name, that file (in --out if relative), its "
                             "suffix choosing GIF or MP4")
    parser.add_argument("--speed", type=float, default=None,
                        help="the animation's playback speed: flight seconds per video second (default: 1, real time)")
    parser.add_argument("--fps", type=float, default=None, help="the animation's frames per second (default: 25)")
    return parser


def _main(args, reached):
    try:
        spec = spec_of(args)
        case = get_case(args.case)
        check_command_line(args, spec, case)
        out = []
        # every option checked, the output folder made, the FMUs built (cosim/api.py)
        setup = configure(spec, COMMAND_LINE, compare=args.compare_estimators, build=True,
                          before_build=lambda: out.append(output_folder(args.out)))
        out = out[0]
        case, system, estimator, fmu_dir = setup.case, setup.system, setup.estimator, setup.fmu_dir
        if args.compare_estimators:
            return compare_estimators(args, setup, out, reached)
        fmus = setup.fmus()
        result, stopped = simulate_or_stop(lambda: setup.run(), reached)
    except (ConfigurationError, SSPError, KeyError, OutputError) as error:
        print(f"error: {error.args[0] if error.args else error}", file=sys.stderr)
        return 2

    default = next(iter(system.estimators))
    csv_path = out / f"{args.case}{_suffix(estimator, default)}.csv"
    title = run_title(case, args)
    if stopped:
        report(result, csv_path, stopped=True)
        return interrupted(args, case, system, result, csv_path, out, title,
                           {system.estimators[estimator].description: (result.columns, result.data)})
    if not report(result, csv_path):
        return 1
    how = (args.algorithm if args.master == "fmpy" else f"python master, {args.algorithm}" if args.master == "python"
           else f"{args.master}, jacobi")
    swapped = [f"{name}={path.name}" for name, path in fmus.items()
               if path != fmu_dir / system.fmu_files(estimator, args.plant)[name]]
    label = system.estimators[estimator].description if not swapped else ", ".join(swapped)
    # A Ctrl-C while the metrics print takes effect after them: the run is
    # whole, and its figure is still drawn (docs/errors.md).
    with interrupt.deferred():
        print(f"{title} [{label}, {how}]")
        bounds = [] if args.record else metrics(case, result.columns, result.data, whole=args.stop_time is None)
        print(format_metrics(bounds, timing(result)))
    if interrupt.take():
        return interrupted(args, case, system, result, csv_path, out, title,
                           {system.estimators[estimator].description: (result.columns, result.data)})
    print(f"wrote {csv_path}")
    # The case's overlays: the same run with some parameters changed (the rigid rod).
    overlays = {}
    for name, changes in case.overlays:
        changed = case._replace(parameters=merge(case.parameters, changes))
        overlay, stopped = simulate_or_stop(lambda: setup.run(case=changed), reached)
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
        with interrupt.deferred():  # a Ctrl-C while the figure is drawn: the figure first
            figures = getattr(cosim.plots, case.plot or system.plot)(out / args.case, title, runs,
                                                                     judged_by(case, args))
            for figure in figures:
                print(f"wrote {figure}")
        if interrupt.take():
            print(f"interrupted at t = {result.data[-1, 0]:g} s", file=sys.stderr)
            return interrupt.EXIT_INTERRUPTED
    if args.animate:
        from cosim.animate import animate_case, animation_path

        print(animate_case(animation_path(out, csv_path.stem, args.animate), result, case.title, args.fps,
                           args.speed))
    # the whole case ran and missed one of its bounds: a status of its own, for scripts (a run
    # stopped early by --stop-time is not the case, and is not judged by its status)
    missed = [row[0] for row in bounds if row[4] is False] if args.stop_time is None else []
    if missed:
        print(f"bound not met: {'; '.join(missed)}", file=sys.stderr)
        return EXIT_BOUND_MISSED
    return 0


def check_command_line(args, spec, case):
    """The options of the command line alone, against each other: ConfigurationError."""
    if args.record is not None and (not args.no_plot or args.master not in ("fmpy", "python")
                                    or args.compare_estimators):
        raise ConfigurationError("--record writes a CSV of the chosen outputs only: use it with --no-plot, "
                                 "the fmpy or python master and no --compare-estimators")
    if args.animate:
        from cosim.animate import check_options

        check_options(args, case.stop_time if args.stop_time is None else args.stop_time)


def judged_by(case, args):
    """The metrics whose bounds the figures draw: the case's for a whole
    case run, the generic ones for a run stopped early (``--stop-time``)."""
    return case.metrics if args.stop_time is None else GENERIC_METRICS


def run_title(case, args):
    """The case's title, and what --set changed of it: the title describes
    the case's own values (e.g. "released at phi_l = 30 deg")."""
    if not args.set:
        return case.title
    return f"{case.title}; run with {', '.join(item.strip() for item in args.set)}"


def simulate_or_stop(run, reached):
    """``run()`` (a run of the case: a Result), and whether Ctrl-C cut it short: ``(result, stopped)``."""
    try:
        result, stopped = run(), False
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

        for figure in getattr(cosim.plots, case.plot or system.plot)(out / args.case, title, runs, GENERIC_METRICS):
            print(f"wrote {figure}")
    return interrupt.EXIT_INTERRUPTED


def _suffix(estimator, default):
    return "" if estimator == default else f"_{estimator}"


def compare_estimators(args, setup, out, reached):
    """The case with each of the system's estimators in the loop in turn."""
    case, system = setup.case, setup.system
    runs = {}
    default = next(iter(system.estimators))
    for name in setup.compared:
        result, stopped = simulate_or_stop(lambda: setup.run(name), reached)
        csv_path = out / f"{args.case}{_suffix(name, default)}.csv"
        if stopped:
            report(result, csv_path, stopped=True)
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
                                 {label: (r.columns, r.data) for label, r in runs.items()}, judged_by(case, args))
        print(f"wrote {figure}")
    return 0


if __name__ == "__main__":
    # a Ctrl-C while the modules import or the options are read: nothing ran yet
    sys.exit(_entry.run(main, message="interrupted before the first communication point"))
