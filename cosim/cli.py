"""One command for the project's tools: ``quadpayload build|run|sweep|bench``.

Each subcommand is one of the scripts, with the same options and the same
results: ``quadpayload run case2`` is ``python cosim/run.py case2``,
``quadpayload build`` is ``python build_fmus.py``, ``quadpayload sweep`` is
``python cosim/sweep.py``, ``quadpayload bench [cosim|sweep|instances]`` is
``python benchmarks/bench_<name>.py`` (the benchmarks live in the checkout,
not in the installed package).  ``pip install -e .`` installs the command;
``python -m cosim.cli`` is the same without it.
"""
import importlib
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: subcommand -> (what it does, the module whose main(argv) it runs)
COMMANDS = {
    "build": ("build the FMUs and the systems' SSPs: a checkout's build/, else ~/.local/share/quadpayload, "
              "or --out DIR (build_fmus.py)", "build_fmus"),
    "run": ("run one of the paper's cases; CSV, figures, metrics, --animate (cosim/run.py)", "cosim.run"),
    "sweep": ("Monte Carlo and parameter sweeps over a case on Dask (cosim/sweep.py)", "cosim.sweeps.cli"),
    "bench": ("time the co-simulation: bench [cosim|sweep|instances] (benchmarks/bench_*.py)", None),
}
BENCHES = ("cosim", "sweep", "instances")


def usage():
    width = max(map(len, COMMANDS))
    lines = ["usage: quadpayload COMMAND [OPTIONS ...]", "",
             "Co-simulation of a quadcopter with a cable-suspended payload: the FMUs, the paper's cases, sweeps.",
             "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (text, _) in COMMANDS.items()]
    lines += ["", "quadpayload COMMAND --help lists a command's options."]
    return "\n".join(lines)


#: the modules of benchmarks/ that the bench_*.py scripts import by name
BENCH_HELPERS = ("common",)


def _bench(argv):
    which = argv[0] if argv and argv[0] in BENCHES else "cosim"
    rest = argv[1:] if argv and argv[0] in BENCHES else argv
    script = ROOT / "benchmarks" / f"bench_{which}.py"
    if not script.is_file():
        raise SystemExit(f"quadpayload bench: {script} is missing: the benchmarks are in the repository's "
                         "checkout (pip install -e . from it), not in an installed package")
    # the scripts import their helper modules by name (run by path, their folder
    # is the first on sys.path; loaded from here it is not): load those first
    for helper in BENCH_HELPERS:
        if helper not in sys.modules:
            sys.modules[helper] = _module(helper, ROOT / "benchmarks" / f"{helper}.py")
    return f"bench {which}", _module(f"bench_{which}", script).main, rest


def _module(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: subcommand -> what its script's one line says when Ctrl-C stops it before its work began
INTERRUPTED = {"run": "interrupted before the first communication point",
               "sweep": "interrupted before the sweep started"}


def main(argv=None):
    """Run the subcommand ``argv[0]`` with the rest of ``argv`` (default:
    the process's arguments); return its exit status.  As the process's
    entry (``argv`` None: the console script, ``python -m cosim.cli``),
    Ctrl-C is held while the command's modules import and then ends the
    command as its script ends it (status 130 and one line, see
    quadpayload_util/interrupt.py), never in a traceback."""
    entry = argv is None
    argv = list(sys.argv[1:] if entry else argv)
    if entry:
        from quadpayload_util import interrupt

        interrupt.install()
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"quadpayload: unknown command {command!r}; choose one of {', '.join(COMMANDS)}\n\n{usage()}",
              file=sys.stderr)
        return 2
    if command == "bench":
        name, run, rest = _bench(rest)
    else:
        name, run = command, importlib.import_module(COMMANDS[command][1]).main

    def run_command():
        # argparse names the program after sys.argv[0]: the scripts' usage and
        # errors then read "quadpayload run ...", not "cli.py"
        saved = sys.argv[0]
        sys.argv[0] = f"quadpayload {name}"
        try:
            status = run(rest)
        finally:
            sys.argv[0] = saved
        return 0 if status is None else status

    if entry:
        return interrupt.run_main(run_command, message=INTERRUPTED.get(command, "interrupted"))
    return run_command()


if __name__ == "__main__":
    sys.exit(main())
