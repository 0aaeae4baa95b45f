"""How fast the cooperative cases run: ``python benchmarks/bench_coop.py [--label LABEL]``.

Runs each cooperative case (docs/coop.md), and case 8 on rotor thrusts
(``plant="coop2-rotors"``), through the fmpy master (``cosim.simulate``,
loading the FMUs included) ``--repeats`` times, prints the median wall time,
the median CPU time of this process and the real-time factors of both, and
stores them in ``benchmarks/results.json`` under ``coop`` / ``--label``
(default "latest"), from which ``python benchmarks/report.py`` writes the
table of docs/performance.md.  On a machine whose cores other jobs share,
the CPU time is what the run costs, the wall time what it waited too.  The
target: case 8 at least 20 times faster than real time.  RotorTM, the
reference for these cases, runs at wall-clock rate: a real-time factor of 1.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import cosim  # noqa: E402
from cosim.cases import COOP_CASES  # noqa: E402
from common import git_commit  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results.json"
#: (row, case, cosim.simulate's options): every cooperative case, and case 8 on rotor thrusts
ROWS = tuple((name, name, {}) for name in COOP_CASES) + (("case8 rotors", "case8", {"plant": "coop2-rotors"}),)
#: case 8's real-time factor, at least (in CPU time: what the run costs on a shared machine)
TARGET_CASE8 = 20.0


def time_case(case, options, repeats):
    """The wall and CPU times (s) of ``repeats`` runs of ``case`` through the fmpy master."""
    walls, cpus = [], []
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        cosim.simulate(case, **options)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return walls, cpus


def store(out_file, label, figures):
    """``figures`` as ``coop[label]`` of the results file, every other entry kept."""
    from quadpayload_util.files import write_text  # files written whole

    stored = json.loads(out_file.read_text()) if out_file.exists() else {}
    stored.setdefault("coop", {})[label] = figures
    write_text(out_file, json.dumps(stored, indent=1) + "\n")
    print(f"wrote {out_file} (coop, label {label!r})")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of each case (default 3)")
    parser.add_argument("--fmus", default=None, help="the FMU folder (default: build/fmus)")
    parser.add_argument("--label", default="latest", help="key of this run under coop in results.json (default latest)")
    parser.add_argument("--out", default=str(RESULTS), help="results file (default: benchmarks/results.json)")
    parser.add_argument("--no-store", action="store_true", help="print only: leave the results file as it is")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    figures = dict(label=args.label, commit=git_commit(), date=time.strftime("%Y-%m-%d %H:%M:%S"),
                   machine=dict(cpus=os.cpu_count(), python=platform.python_version(),
                                load_average_before=os.getloadavg()),
                   master="fmpy", repeats=args.repeats, cases={})
    print(f"{'case':13s} {'simulated':>10s} {'wall (s)':>9s} {'cpu (s)':>8s} {'RTF wall':>9s} {'RTF cpu':>8s}")
    for row, name, options in ROWS:
        stop = COOP_CASES[name].stop_time
        walls, cpus = time_case(name, dict(options, **({"fmus": args.fmus} if args.fmus else {})), args.repeats)
        w, c = statistics.median(walls), statistics.median(cpus)
        figures["cases"][row] = dict(case=name, options=options, simulated_s=stop, walls_s=walls, cpus_s=cpus,
                                     median_wall_s=w, median_cpu_s=c, rtf_wall=stop / w, rtf_cpu=stop / c)
        print(f"{row:13s} {stop:10.1f} {w:9.3f} {c:8.3f} {stop / w:9.1f} {stop / c:8.1f}")
    figures["machine"]["load_average_after"] = os.getloadavg()
    rtf = figures["cases"]["case8"]["rtf_cpu"]
    figures["target_case8"] = dict(rtf_cpu=rtf, bound=TARGET_CASE8, met=rtf >= TARGET_CASE8)
    print(f"case 8: {rtf:.1f} x real time in CPU time (target >= {TARGET_CASE8:g}: "
          f"{'met' if rtf >= TARGET_CASE8 else 'not met'}); load average "
          f"{figures['machine']['load_average_before'][0]:.2f} before, "
          f"{figures['machine']['load_average_after'][0]:.2f} after")
    if not args.no_store:
        store(Path(args.out), args.label, figures)
    return 0


if __name__ == "__main__":
    raise SystemExit(_entry.run(main))
