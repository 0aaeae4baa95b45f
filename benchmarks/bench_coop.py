"""How fast the cooperative cases run: ``python benchmarks/bench_coop.py``.

Runs each cooperative case (docs/coop.md) through the fmpy master
(``cosim.simulate``, loading the FMUs included) ``--repeats`` times and prints
the median wall time, the median CPU time of this process and the real-time
factors of both: on a machine whose cores other jobs share, the CPU time is
what the run costs, the wall time what it waited too.  A printed figure, not
a test.  RotorTM, the reference for these cases, runs at wall-clock rate: a
real-time factor of 1.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import statistics
import time

import cosim  # noqa: E402
from cosim.cases import COOP_CASES  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of each case (default 3)")
    parser.add_argument("--fmus", default=None, help="the FMU folder (default: build/fmus)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    print(f"{'case':8s} {'simulated':>10s} {'wall (s)':>9s} {'cpu (s)':>8s} {'RTF wall':>9s} {'RTF cpu':>8s}")
    for name, case in COOP_CASES.items():
        walls, cpus = [], []
        for _ in range(args.repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            cosim.simulate(name, **({"fmus": args.fmus} if args.fmus else {}))
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
        w, c = statistics.median(walls), statistics.median(cpus)
        print(f"{name:8s} {case.stop_time:10.1f} {w:9.3f} {c:8.3f} {case.stop_time / w:9.1f} {case.stop_time / c:8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_entry.run(main))
