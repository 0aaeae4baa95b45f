"""Instructions per communication step, counted by valgrind's callgrind: a
figure that does not drift with the load of a shared machine, for comparing
two trees side by side (``python benchmarks/bench_instructions.py --baseline
PATH``, PATH a checkout of another commit with its FMUs built).

For each tree it runs case 2 twice under callgrind, for N1 and N2 steps, and
prints (count(N2) - count(N1)) / (N2 - N1): the instructions of one step,
without start-up, imports and loading, for

  (a) the fmpy master over the three FMUs (``cosim.master.Master``);
  (b) the same system over the pure models (``cosim.inprocess.run_inprocess``);

and the FMI layer's (a) - (b), and the ratios of this tree to the baseline.
Python's string hashing and the addresses of objects are randomized per
process, and dict and set layouts with them, which moved these counts by up
to 20 % from one process to the next: each run has address randomization off
(``setarch -R``) and a fixed ``PYTHONHASHSEED``, the median over several seeds
is printed, and the two lengths are far apart (default 100 and 1100 steps),
so that what start-up still varies (0.7 % of a 100-step run) is divided by
1000 steps.  Wall-clock figures: benchmarks/bench_cosim.py.
"""
import argparse
import os
import re
import statistics
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: what each timed process runs: ``root variant steps``
PROGRAM = '''
import sys
root, variant, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
from cosim.cases import get_case
from cosim.system import PLANAR
case = get_case("case2")
if variant == "a":
    from cosim.master import Master
    result = Master(PLANAR.fmu_paths(root + "/build/fmus"), PLANAR.wiring(), PLANAR.order).run(n * 0.01, case.parameters)
    assert result.error is None, result.error
else:
    from cosim.inprocess import run_inprocess
    run_inprocess(n * 0.01, case.parameters)
'''


def python_binary():
    """The interpreter itself (callgrind does not follow pyenv's shell shims)."""
    candidate = Path(sysconfig.get_config_var("BINDIR") or "", f"python{sys.version_info[0]}.{sys.version_info[1]}")
    return str(candidate if candidate.is_file() else Path(sys.executable).resolve())


def count(root, variant, steps, where, hash_seed):
    out = Path(where) / f"cg_{variant}_{steps}_{os.getpid()}"
    env = dict(os.environ, PYTHONHASHSEED=str(hash_seed))
    fixed = ["setarch", os.uname().machine, "-R"] if shutil.which("setarch") else []
    # ``python -c`` in the checkout measured: its folder is the first on the
    # program's sys.path, so it imports that checkout's packages, whatever is installed
    done = subprocess.run([*fixed, "valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", python_binary(),
                           "-c", PROGRAM, str(root), variant, str(steps)], capture_output=True,
                          text=True, env=env, cwd=root)
    found = re.search(r"Collected : (\d+)", done.stderr)
    if done.returncode != 0 or not found:
        raise SystemExit(f"callgrind failed on {root} ({variant}, {steps} steps):\n{done.stderr[-2000:]}")
    return int(found.group(1))


def per_step(root, variant, n1, n2, where, hash_seeds):
    return statistics.median((count(root, variant, n2, where, seed) - count(root, variant, n1, where, seed)) / (n2 - n1)
                             for seed in hash_seeds)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", help="a checkout of another commit, its FMUs built (python build_fmus.py there)")
    parser.add_argument("--steps", nargs=2, type=int, default=(100, 1100), metavar=("N1", "N2"),
                        help="the two run lengths, in steps (default 100 1100)")
    parser.add_argument("--hash-seeds", type=int, default=3, help="PYTHONHASHSEED values 0..N-1 (default 3)")
    args = parser.parse_args(argv)
    n1, n2 = args.steps
    if args.hash_seeds < 1:
        parser.error(f"--hash-seeds must be >= 1, got {args.hash_seeds}")
    if not 0 < n1 < n2:
        parser.error(f"--steps needs 0 < N1 < N2, got {n1} {n2}")
    if shutil.which("valgrind") is None:
        parser.error("valgrind is not installed (Debian: apt-get install valgrind)")
    trees = {"this tree": ROOT}
    if args.baseline:
        baseline = Path(args.baseline).resolve()
        if not (baseline / "build" / "fmus").is_dir():
            parser.error(f"{baseline}/build/fmus is missing: run python build_fmus.py in {baseline}")
        trees["baseline"] = baseline
    figures = {}
    with tempfile.TemporaryDirectory(prefix="bench_instructions_") as where:
        for label, root in trees.items():
            seeds = range(args.hash_seeds)
            a, b = per_step(root, "a", n1, n2, where, seeds), per_step(root, "b", n1, n2, where, seeds)
            figures[label] = (a, b, a - b)
    print(f"instructions per step of case 2 (callgrind, ({n2} steps) - ({n1} steps), median over "
          f"PYTHONHASHSEED 0..{args.hash_seeds - 1})")
    print(f"{'':12}{'(a) master':>14}{'(b) models':>14}{'(a)-(b) FMI':>14}")
    for label, (a, b, fmi) in figures.items():
        print(f"{label:12}{a:14,.0f}{b:14,.0f}{fmi:14,.0f}")
    if "baseline" in figures:
        ratios = [x / y for x, y in zip(figures["this tree"], figures["baseline"])]
        print(f"{'ratio':12}" + "".join(f"{r:14.3f}" for r in ratios))


if __name__ == "__main__":
    main()
