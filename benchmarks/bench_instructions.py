"""Instructions per communication step, counted by valgrind's callgrind: a
figure that does not drift with the load of a shared machine, for comparing
two trees side by side (``python benchmarks/bench_instructions.py --baseline
PATH``, PATH a checkout of another commit with its FMUs built).

For each tree it runs case 2 twice under callgrind, for N1 and N2 steps, and
prints (count(N2) - count(N1)) / (N2 - N1): the instructions of one step,
without start-up, imports and loading, for

  (a) the fmpy master over the three FMUs (``cosim.master.Master``);
  (b) the same system over the pure models (``pure_models.run_inprocess``);
  (e) the same master over three trivial pythonfmu FMUs with our FMUs'
      variables and a do_step that does nothing (built once per tree, as
      benchmarks/bench_cosim.py builds them): the floor of the FMI stack;
  (f) with ``--fmi3``, the same master over the FMI 3.0 FMUs (build/fmus3);

and the FMI layer's (a) - (b), its ratio to the floor ((a) - (b)) / (e), and
the ratios of this tree to the baseline.
What moved these counts from one process to the next, and what each run
does about it: numpy's idle OpenBLAS threads spin, and callgrind counts their
spinning (up to ~15 % of a step's count, differently in every process): numpy
runs one BLAS thread (``OPENBLAS_NUM_THREADS=1``); Python's string hashing and
the addresses of objects are randomized per process, and dict and set layouts
with them: address randomization is off (``setarch -R``), ``PYTHONHASHSEED``
fixed, and the median over several seeds printed (with one BLAS thread the
seeds moved a step's count by about 0.2 %); start-up varies too (0.7 % of a
100-step run): the two lengths are far apart (default 100 and 1100 steps), so
that it is divided by 1000 steps.  Wall-clock figures: benchmarks/bench_cosim.py.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import json
import os
import re
import statistics
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

from common import git_commit  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

#: what each timed process runs: ``root variant steps``
PROGRAM = '''
import sys
root, variant, n, trivial = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
from pathlib import Path
from cosim.cases import get_case
from cosim.system import PLANAR
case = get_case("case2")
if variant in ("a", "e", "f"):
    from cosim.master import Master
    fmus = (PLANAR.fmu_paths(root + "/build/fmus") if variant == "a" else
            PLANAR.fmu_paths(root + "/build/fmus3") if variant == "f" else
            {name: Path(trivial) / ("Trivial" + file) for name, file in PLANAR.fmus.items()})
    result = Master(fmus, PLANAR.wiring(), PLANAR.order).run(n * 0.01, case.parameters)
    assert result.error is None, result.error
else:
    try:
        from pure_models import run_inprocess
    except ImportError:  # a baseline tree from before benchmarks/pure_models.py
        from cosim.inprocess import run_inprocess
    run_inprocess(n * 0.01, case.parameters)
'''


def python_binary():
    """The interpreter itself (callgrind does not follow pyenv's shell shims)."""
    candidate = Path(sysconfig.get_config_var("BINDIR") or "", f"python{sys.version_info[0]}.{sys.version_info[1]}")
    return str(candidate if candidate.is_file() else Path(sys.executable).resolve())


def tree_environment(root, **variables):
    """The environment of a process that imports ``root``'s code (the tree
    measured need not be the installed one): PYTHONPATH comes before the
    installed packages."""
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(Path(root) / "benchmarks")]), **variables)


def count(root, variant, steps, where, hash_seed, trivial):
    out = Path(where) / f"cg_{variant}_{steps}_{os.getpid()}"
    program = Path(where) / "program.py"
    program.write_text(PROGRAM)
    # one BLAS thread: see the module's docstring
    env = tree_environment(root, PYTHONHASHSEED=str(hash_seed), OPENBLAS_NUM_THREADS="1")
    fixed = ["setarch", os.uname().machine, "-R"] if shutil.which("setarch") else []
    done = subprocess.run([*fixed, "valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", python_binary(),
                           str(program), str(root), variant, str(steps), str(trivial)], capture_output=True, text=True, env=env)
    found = re.search(r"Collected : (\d+)", done.stderr)
    if done.returncode != 0 or not found:
        raise SystemExit(f"callgrind failed on {root} ({variant}, {steps} steps):\n{done.stderr[-2000:]}")
    return int(found.group(1))


def per_step(root, variant, n1, n2, where, hash_seeds, trivial=""):
    """The instructions of one step, one figure per hash seed."""
    return [(count(root, variant, n2, where, seed, trivial) - count(root, variant, n1, where, seed, trivial)) / (n2 - n1)
            for seed in hash_seeds]


def store(path, label, record):
    """``record`` under ``instructions.<label>`` in the results file, the
    other figures kept; written whole (quadpayload_util/files.py)."""
    from quadpayload_util.files import write_text

    results = json.loads(Path(path).read_text()) if Path(path).exists() else {}
    results.setdefault("instructions", {})[label] = record
    write_text(path, json.dumps(results, indent=1) + "\n")


def build_trivial(root, where):
    """The trivial FMUs of (e) for this tree's FMUs and contract layer, built
    by this tree's own bench_cosim in a child process (the tree need not be
    the installed one)."""
    out = Path(where) / f"trivial_{abs(hash(str(root)))}"
    out.mkdir()
    code = "import sys, bench_cosim; bench_cosim.build_trivial_fmus(sys.argv[1])"
    done = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True,
                          env=tree_environment(root))
    if done.returncode != 0:
        raise SystemExit(f"building the trivial FMUs of {root} failed:\n{done.stderr[-2000:]}")
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", help="a checkout of another commit, its FMUs built (python build_fmus.py there)")
    parser.add_argument("--steps", nargs=2, type=int, default=(100, 1100), metavar=("N1", "N2"),
                        help="the two run lengths, in steps (default 100 1100)")
    parser.add_argument("--hash-seeds", type=int, default=3, help="PYTHONHASHSEED values 0..N-1 (default 3)")
    parser.add_argument("--fmi3", action="store_true",
                        help="also (f), the same master over the FMI 3.0 FMUs (build/fmus3), and (f)/(a)")
    parser.add_argument("--label", help="store the figures under instructions.LABEL in the results file "
                        "(docs/performance.md's table is generated from them: benchmarks/report.py)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results.json"),
                        help="results file (default: benchmarks/results.json)")
    args = parser.parse_args(argv)
    n1, n2 = args.steps
    if args.hash_seeds < 1:
        parser.error(f"--hash-seeds must be >= 1, got {args.hash_seeds}")
    if not 0 < n1 < n2:
        parser.error(f"--steps needs 0 < N1 < N2, got {n1} {n2}")
    if args.label:
        from quadpayload_util.files import OutputError, output_file

        try:
            output_file(args.out)  # before minutes of runs, not after
        except OutputError as error:
            parser.error(str(error))
    if shutil.which("valgrind") is None:
        parser.error("valgrind is not installed (Debian: apt-get install valgrind)")
    trees = {"this tree": ROOT}
    if args.baseline:
        baseline = Path(args.baseline).resolve()
        if not (baseline / "cosim").is_dir():
            parser.error(f"--baseline {args.baseline}: not a checkout of this project (no cosim/ folder in {baseline})")
        if not (baseline / "build" / "fmus").is_dir():
            parser.error(f"{baseline}/build/fmus is missing: run python build_fmus.py in {baseline}")
        trees["baseline"] = baseline
    figures, per_seed = {}, {}
    with tempfile.TemporaryDirectory(prefix="bench_instructions_") as where:
        for label, root in trees.items():
            seeds = range(args.hash_seeds)
            trivial = build_trivial(root, where)
            per_seed[label] = {variant: per_step(root, variant, n1, n2, where, seeds, trivial) for variant in "abe"}
            a, b, e = (statistics.median(per_seed[label][variant]) for variant in "abe")
            figures[label] = (a, b, a - b, e, (a - b) / e)
            if args.fmi3:
                per_seed[label]["f"] = per_step(root, "f", n1, n2, where, seeds)
    print(f"instructions per step of case 2 (callgrind, ({n2} steps) - ({n1} steps), median over "
          f"PYTHONHASHSEED 0..{args.hash_seeds - 1})")
    print(f"{'':12}{'(a) master':>14}{'(b) models':>14}{'(a)-(b) FMI':>14}{'(e) floor':>14}{'(a-b)/(e)':>14}")
    for label, (a, b, fmi, e, ratio) in figures.items():
        print(f"{label:12}{a:14,.0f}{b:14,.0f}{fmi:14,.0f}{e:14,.0f}{ratio:14.3f}")
    if args.fmi3:
        for label in figures:
            f, a = statistics.median(per_seed[label]["f"]), figures[label][0]
            print(f"{label:12}(f) FMI 3.0 {f:,.0f} per step, (f)/(a) {f / a:.3f}")
    if "baseline" in figures:
        ratios = [x / y for x, y in zip(figures["this tree"], figures["baseline"])]
        print(f"{'ratio':12}" + "".join(f"{r:14.3f}" for r in ratios))
    if args.label:
        keys = ("a", "b", "fmi_layer", "e", "ratio")
        store(args.out, args.label, {
            "date": time.strftime("%Y-%m-%d %H:%M:%S"), "steps": [n1, n2], "hash_seeds": args.hash_seeds,
            "trees": {label: {"commit": git_commit(trees[label]), **dict(zip(keys, values)),
                              "per_seed": per_seed[label]} for label, values in figures.items()}})
        print(f"stored under instructions.{args.label} in {args.out}")


if __name__ == "__main__":
    sys.exit(_entry.run(main, message="interrupted: nothing stored"))
