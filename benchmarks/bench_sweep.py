"""How fast do sweeps go: ``python benchmarks/bench_sweep.py``.

Runs ``cosim/sweep.py case1 --runs N --vary plant.m_l=uniform:0.3:0.7`` as a
user would (a process; a local cluster started by it) and prints, and stores
in ``benchmarks/results.json`` under ``sweeps.<label>``:

- the wall time of 1000 runs with 1 and with 2 workers, and the speedup;
- the overhead of a run in the sweep: the sweep's time per run and worker
  (1 worker, the cluster's start left out: its 100-run time subtracted)
  against the same runs one after another through ``cosim/master.py`` in one
  process (a new ``Master`` per run, as run.py does; and one reused);
- the growth with the number of runs: 100 and 1000 measured, 10,000
  projected from the rate between them, and the client's peak memory.

``--stop-time`` (default 5 s; the case's 30 s makes a 1000-run sweep take
minutes) shortens every run alike; the figures scale with it (see the
projection printed for the whole case).

``--back-ends`` measures instead the same sweep (``--runs`` runs of the whole
case 1, or ``--stop-time``, on 2 local workers) on each back-end side by
side, interleaved in one run: the FMUs (``--master fmpy``) and the pure
Python models of the same components (``--master python``), whose rows are
the FMUs' to the bit; stored under ``sweeps.<label>-back-ends``.  Nothing
here is a test.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
from quadpayload_util.files import write_text  # noqa: E402,F401

RESULTS = Path(__file__).resolve().parent / "results.json"
VARY = ["--vary", "plant.m_l=uniform:0.3:0.7"]


def sweep(runs, workers, stop_time, out, master="fmpy"):
    """Wall time of the whole sweep process and the client's peak RSS (KiB);
    ``stop_time`` None: the whole case."""
    command = [sys.executable, str(ROOT / "cosim" / "sweep.py"), "case1", "--runs", str(runs), *VARY,
               *([] if stop_time is None else ["--stop-time", repr(stop_time)]), "--workers", str(workers),
               "--out", str(out), "--no-plot", "--no-progress", "--seed", "1", "--master", master]
    start = time.perf_counter()
    done = subprocess.run(["/usr/bin/time", "-f", "maxrss %M", *command], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"the sweep failed:\n{done.stderr[-3000:]}")
    rss = int(re.search(r"maxrss (\d+)", done.stderr).group(1))
    return dict(runs=runs, workers=workers, master=master, wall_s=wall, client_peak_rss_kib=rss)


def alone(runs, stop_time, reuse):
    """The same runs one after another through the master, in this process."""
    from cosim.cases import get_case
    from cosim.master import Master
    from cosim.sweeps.draws import Sweep, Vary, nested
    from cosim.options import merge
    from cosim.system import PLANAR

    case = get_case("case1")
    plan = Sweep([Vary("plant.m_l", "uniform", (0.3, 0.7))], 1, runs, ["plant.noise_seed"])
    fmus = PLANAR.fmu_paths()
    master = Master(fmus, PLANAR.connections, PLANAR.order, reuse_instances=True) if reuse else None
    Master(fmus, PLANAR.connections, PLANAR.order).run(stop_time, case.parameters)  # imports, unzipping
    start = time.perf_counter()
    for index in range(runs):
        parameters = merge(case.parameters, nested(plan.values(index)))
        (master or Master(fmus, PLANAR.connections, PLANAR.order)).run(stop_time, parameters)
    if master is not None:
        master.close()
    return (time.perf_counter() - start) / runs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=5.0, help="simulated seconds per run (default 5)")
    parser.add_argument("--runs", type=int, default=1000, help="runs of the big sweeps (default 1000)")
    parser.add_argument("--label", default="latest", help="key in results.json (default: latest)")
    parser.add_argument("--back-ends", action="store_true",
                        help="the sweep on the FMUs and on the pure models side by side (2 workers, the whole "
                             "case unless --stop-time is given)")
    parser.add_argument("--repeats", type=int, default=1, help="with --back-ends: sweeps per back-end, interleaved")
    args = parser.parse_args(argv)
    if args.back_ends:
        return back_ends(args, parser)
    if args.runs <= 100:  # the slope per run is taken between 100 runs and --runs
        parser.error(f"--runs must be more than 100, got {args.runs}")
    if not args.stop_time > 0:
        parser.error(f"--stop-time must be > 0, got {args.stop_time}")
    figures = dict(date=time.strftime("%Y-%m-%d %H:%M:%S"), cpus=os.cpu_count(), stop_time_s=args.stop_time,
                   load_average_before=os.getloadavg())
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        measured = {}
        for runs, workers in ((100, 1), (args.runs, 1), (100, 2), (args.runs, 2)):
            measured[(runs, workers)] = sweep(runs, workers, args.stop_time, Path(tmp) / f"{runs}_{workers}")
            print(f"{runs} runs, {workers} worker(s): {measured[(runs, workers)]['wall_s']:.1f} s", flush=True)
    per_run = {w: (measured[(args.runs, w)]["wall_s"] - measured[(100, w)]["wall_s"]) / (args.runs - 100)
               for w in (1, 2)}
    fixed = {w: measured[(100, w)]["wall_s"] - 100 * per_run[w] for w in (1, 2)}
    fresh, reused = alone(200, args.stop_time, reuse=False), alone(200, args.stop_time, reuse=True)
    figures.update(
        sweeps=[dict(v) for v in measured.values()],
        speedup_2_workers=measured[(args.runs, 1)]["wall_s"] / measured[(args.runs, 2)]["wall_s"],
        speedup_2_workers_without_start=per_run[1] / per_run[2],
        seconds_per_run=dict(sweep_1_worker=per_run[1], sweep_2_workers=per_run[2], alone_fresh_master=fresh,
                             alone_reused_master=reused),
        start_s=fixed,
        overhead_vs_alone_fresh=per_run[1] / fresh - 1, overhead_vs_alone_reused=per_run[1] / reused - 1,
        projection_10000_runs_s={w: fixed[w] + 10000 * per_run[w] for w in (1, 2)},
        projection_whole_case_1000_runs_2_workers_s=fixed[2] + args.runs * per_run[2] * 30.0 / args.stop_time,
        load_average_after=os.getloadavg())
    report(figures, args.runs)
    stored = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    stored.setdefault("sweeps", {})[args.label] = figures
    write_text(RESULTS, json.dumps(stored, indent=1) + "\n")
    print(f"wrote {RESULTS} (sweeps.{args.label})")
    return 0


def back_ends(args, parser):
    """The same sweep on the FMUs and on the pure models, interleaved; the
    median wall time of each and their ratio."""
    import statistics

    if args.runs < 1 or args.repeats < 1:
        parser.error("--runs and --repeats must be at least 1")
    stop_time = None if "--stop-time" not in sys.argv[1:] else args.stop_time
    figures = dict(date=time.strftime("%Y-%m-%d %H:%M:%S"), cpus=os.cpu_count(), runs=args.runs, workers=2,
                   stop_time_s=stop_time, load_average_before=os.getloadavg())
    walls = {"fmpy": [], "python": []}
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        for repeat in range(args.repeats):
            for master in walls:
                done = sweep(args.runs, 2, stop_time, Path(tmp) / f"{master}{repeat}", master)
                walls[master].append(done["wall_s"])
                print(f"{args.runs} runs on {master}: {done['wall_s']:.1f} s", flush=True)
            import csv

            tables = [list(csv.reader(Path(tmp, f"{m}{repeat}", "runs.csv").open(newline=""))) for m in walls]
            header = tables[0][0]
            differ = [(row[0], name, x, y) for row, other in zip(tables[0][1:], tables[1][1:])
                      for name, x, y in zip(header, row, other) if x != y and name != "wall time s"]
            if differ or len(tables[0]) != len(tables[1]):
                raise SystemExit("the back-ends' rows differ (they must be equal to the bit): "
                                 + "; ".join(f"run {i} {name}: {x} against {y}" for i, name, x, y in differ[:5]))
    figures.update({f"wall_s_{m}": w for m, w in walls.items()}, load_average_after=os.getloadavg())
    fmpy, python = statistics.median(walls["fmpy"]), statistics.median(walls["python"])
    figures.update(median_wall_s_fmpy=fmpy, median_wall_s_python=python, ratio_python_to_fmpy=python / fmpy)
    what = "the whole case 1" if stop_time is None else f"case 1 shortened to {stop_time:g} s"
    print(f"\n{args.runs} runs of {what} on 2 local workers, {args.repeats} sweep(s) per back-end, load average "
          f"{figures['load_average_before'][0]:.1f} before, {figures['load_average_after'][0]:.1f} after")
    print(f"  FMUs (--master fmpy): {fmpy:.1f} s; pure models (--master python): {python:.1f} s; "
          f"ratio {python / fmpy:.2f}; the rows equal to the bit")
    stored = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    stored.setdefault("sweeps", {})[f"{args.label}-back-ends"] = figures
    write_text(RESULTS, json.dumps(stored, indent=1) + "\n")
    print(f"wrote {RESULTS} (sweeps.{args.label}-back-ends)")
    return 0


def report(f, runs):
    print(f"\ncase 1 shortened to {f['stop_time_s']:g} s, {f['cpus']} CPUs, load average "
          f"{f['load_average_before'][0]:.1f} before, {f['load_average_after'][0]:.1f} after")
    for s in f["sweeps"]:
        print(f"  {s['runs']:>6} runs, {s['workers']} worker(s): {s['wall_s']:7.1f} s, "
              f"client peak RSS {s['client_peak_rss_kib'] / 1024:.0f} MiB")
    p = f["seconds_per_run"]
    print(f"speedup with 2 workers: {f['speedup_2_workers']:.2f} ({f['speedup_2_workers_without_start']:.2f} "
          f"without the cluster's start; target >= 1.8)")
    print(f"per run: sweep {p['sweep_1_worker'] * 1e3:.1f} ms (1 worker), {p['sweep_2_workers'] * 1e3:.1f} ms "
          f"(2 workers); alone through the master {p['alone_fresh_master'] * 1e3:.1f} ms (a new Master per run), "
          f"{p['alone_reused_master'] * 1e3:.1f} ms (instances reset)")
    print(f"overhead of a run in the sweep: {100 * f['overhead_vs_alone_fresh']:+.1f} % against a new Master per "
          f"run, {100 * f['overhead_vs_alone_reused']:+.1f} % against reset instances (target <= 10 %)")
    print("projection for 10,000 runs: " + ", ".join(f"{w} worker(s) {s:.0f} s"
                                                      for w, s in f["projection_10000_runs_s"].items()))
    print(f"projection for {runs} runs of the whole 30 s case on 2 workers: "
          f"{f['projection_whole_case_1000_runs_2_workers_s']:.0f} s")


if __name__ == "__main__":
    sys.exit(_entry.run(main))
