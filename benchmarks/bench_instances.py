"""What one instance costs, and what many leave behind: ``python benchmarks/bench_instances.py``.

Prints, and stores in ``benchmarks/results.json`` under ``runs.<label>.instances``:

- per FMU of the build (default parameters): the median time of loading it
  with fmpy (``FMU2Slave``: the library's functions), ``fmi2Instantiate``,
  and setting up, entering and leaving initialization; and of ``fmi2Reset``
  plus the same initialization, which is what a reused instance costs;
- per run of the planar system through ``cosim/master.py`` (one 0.01 s step,
  so that the run is almost all loading): fresh instances against instances
  reused through ``fmi2Reset`` (``Master(..., reuse_instances=True)``), and
  whether the two give the same bytes over runs with other seeds;
- after ``--cycles`` (default 2,000) instantiate .. free cycles of the planar
  system through the master, and of each FMU in the C host of the tests
  (tests/data/c/host.c, compiled here with gcc): how often each resources
  folder is on ``sys.path``, the change in the number of gc-tracked objects
  over the second half, and tracemalloc's growth per cycle over the second
  half (the first few hundred cycles fill the interpreter's caches).

``bench_cosim.py`` runs the first two parts too.  Nothing here is a test.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import gc
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
from quadpayload_util import interrupt  # noqa: E402
from quadpayload_util.files import write_text  # noqa: E402,F401

from cosim.loading import extracted as _extracted
from cosim.master import Master  # noqa: E402
from cosim.system import FMU_DIR, PLANAR  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results.json"


def _fmus():
    return sorted(p for p in FMU_DIR.glob("*.fmu"))


def instantiation_costs(repeats=15):
    """fmu name -> median seconds of (load + instantiate + initialize) and of (reset + initialize)."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    costs = {}
    for path in _fmus():
        md = read_model_description(str(path))
        unzipdir = _extracted(path)

        def initialize(slave):
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()

        fresh, reset = [], []
        slave = None
        # FMU calls outside the master: Ctrl-C waits for the end of a cycle (quadpayload_util/interrupt.py)
        with interrupt.deferred():
            for _ in range(repeats + 1):  # the first: imports, not counted
                start = time.perf_counter()
                slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
                slave.instantiate()
                initialize(slave)
                fresh.append(time.perf_counter() - start)
                slave.terminate()
                start = time.perf_counter()
                slave.reset()
                initialize(slave)
                reset.append(time.perf_counter() - start)
                slave.terminate()
                slave.fmi2FreeInstance(slave.component)  # not freeInstance(): it would unload the library
                interrupt.check()
        costs[path.name] = dict(fresh_s=statistics.median(fresh[1:]), reset_s=statistics.median(reset[1:]))
    return costs


def per_run_saving(repeats=40):
    """One 0.01 s run of the planar system: fresh instances against reset ones."""
    fmus = PLANAR.fmu_paths()
    masters = {mode: Master(fmus, PLANAR.connections, PLANAR.order, reuse_instances=mode == "reused")
               for mode in ("fresh", "reused")}
    walls = {mode: [] for mode in masters}
    identical = True
    for i in range(repeats + 1):
        parameters = {"plant": {"noise_seed": i, "phi_l_0": 0.01 * i}}
        results = {}
        for mode, master in masters.items():
            start = time.perf_counter()
            results[mode] = master.run(0.01 if i % 4 else 0.5, parameters)
            walls[mode].append(time.perf_counter() - start)
        identical &= results["fresh"].data.tobytes() == results["reused"].data.tobytes()
    masters["reused"].close()
    short = [k for k in range(1, repeats + 1) if k % 4]  # the 0.01 s runs, after the first
    medians = {mode: statistics.median(walls[mode][k] for k in short) for mode in walls}
    return dict(fresh_s=medians["fresh"], reused_s=medians["reused"],
                saving_s=medians["fresh"] - medians["reused"], bytes_identical=identical,
                runs_compared=repeats + 1)


def master_cycles(cycles):
    """Instantiate .. free cycles of the planar system through the master."""
    fmus = PLANAR.fmu_paths()
    master = Master(fmus, PLANAR.connections, PLANAR.order)
    folders = [str(Path(_extracted(p)) / "resources") for p in fmus.values()]
    half = cycles // 2
    tracemalloc.start()
    traced, objects = [], []
    for i in range(cycles):
        master.run(0.01, {"plant": {"noise_seed": 3}})
        if i + 1 in (half, cycles):
            gc.collect()
            traced.append(tracemalloc.get_traced_memory()[0])
            objects.append(len(gc.get_objects()))
    tracemalloc.stop()
    return dict(cycles=cycles, sys_path_entries_per_folder=max(sys.path.count(f) for f in folders),
                gc_objects_change_second_half=objects[1] - objects[0],
                tracemalloc_bytes_per_cycle_second_half=(traced[1] - traced[0]) / (cycles - half))


def _test_module(name):
    """``tests/<name>.py``, imported by its path (as ``name``, so that the
    tests' own ``from helpers import ...`` finds it), without sys.path."""
    import importlib.util

    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def c_host_cycles(cycles, where):
    """Each FMU of the C host tests, ``cycles`` times in one C process."""
    from fmpy import extract, read_model_description

    helpers = _test_module("helpers")  # the C host's tests' own helpers, not a package anyone installs
    C_SOURCES, compile_c, host_plan = helpers.C_SOURCES, helpers.compile_c, helpers.host_plan
    test_native = _test_module("test_native")
    EMPTY_ENVIRONMENT, SCENARIOS = test_native.EMPTY_ENVIRONMENT, test_native.SCENARIOS

    if shutil.which("gcc") is None:
        return "gcc is not installed"
    host = compile_c(C_SOURCES / "host.c", where / "host")
    figures = {}
    from fmus.build import COMPONENTS

    for instance, (parameters, inputs, rows) in SCENARIOS.items():
        file = f"{COMPONENTS[instance][0]}.fmu"
        path = FMU_DIR / file
        unzipdir = extract(str(path), unzipdir=str(where / instance))
        probe = where / f"{instance}.jsonl"
        plan = where / f"{instance}.plan"
        plan.write_text(host_plan(instance, read_model_description(str(path)), unzipdir, parameters, inputs, rows,
                                  runs=cycles, steps=1, probe=probe))
        subprocess.run([str(host), str(plan)], check=True, stdout=subprocess.DEVNULL, env=EMPTY_ENVIRONMENT)
        probes = [json.loads(line) for line in probe.read_text().splitlines()]
        half = cycles // 2
        resources = str(Path(unzipdir, "resources"))
        figures[file] = dict(
            cycles=cycles, sys_path_entries=max(p[0].count(resources) for p in probes),
            gc_objects_change_second_half=probes[-1][1] - probes[half - 1][1],
            tracemalloc_bytes_per_cycle_second_half=(probes[-1][2] - probes[half - 1][2]) / (cycles - half))
    return figures


def measure(cycles=2000, repeats=15):
    figures = dict(instantiation=instantiation_costs(repeats), per_run=per_run_saving())
    if cycles:
        with tempfile.TemporaryDirectory(prefix="bench_instances_") as tmp:
            figures["master_cycles"] = master_cycles(cycles)
            figures["c_host_cycles"] = c_host_cycles(cycles, Path(tmp))
    return figures


def report(f):
    print(f"{'FMU':<28}{'load+instantiate+init ms':>26}{'reset+init ms':>15}")
    for name, c in f["instantiation"].items():
        print(f"{name:<28}{c['fresh_s'] * 1e3:>26.2f}{c['reset_s'] * 1e3:>15.2f}")
    r = f["per_run"]
    print(f"one 0.01 s run of the planar system: fresh instances {r['fresh_s'] * 1e3:.2f} ms, reused through "
          f"fmi2Reset {r['reused_s'] * 1e3:.2f} ms, saving {r['saving_s'] * 1e3:.2f} ms a run; "
          f"bytes identical over {r['runs_compared']} runs: {'yes' if r['bytes_identical'] else 'NO'}")
    if "master_cycles" in f:
        m = f["master_cycles"]
        print(f"{m['cycles']} cycles through the master: sys.path entries per resources folder "
              f"{m['sys_path_entries_per_folder']}, gc objects {m['gc_objects_change_second_half']:+d} and "
              f"tracemalloc {m['tracemalloc_bytes_per_cycle_second_half']:+.1f} bytes a cycle over the second half")
        hosts = f["c_host_cycles"]
        if isinstance(hosts, str):
            print(f"C host: {hosts}")
        else:
            for name, h in hosts.items():
                print(f"{h['cycles']} cycles of {name} in the C host: sys.path entries {h['sys_path_entries']}, "
                      f"gc objects {h['gc_objects_change_second_half']:+d} and tracemalloc "
                      f"{h['tracemalloc_bytes_per_cycle_second_half']:+.1f} bytes a cycle over the second half")


def store(figures, label, out=RESULTS):
    stored = json.loads(out.read_text()) if out.exists() else {}
    stored.setdefault("runs", {}).setdefault(label, {})["instances"] = figures
    write_text(out, json.dumps(stored, indent=1) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000, help="instantiate .. free cycles (default 2000; 0: skip)")
    parser.add_argument("--repeats", type=int, default=15, help="timed instantiations of each FMU (default 15)")
    parser.add_argument("--label", default="latest", help="key in results.json (default: latest)")
    args = parser.parse_args(argv)
    if args.cycles < 0:
        parser.error(f"--cycles must be at least 0, got {args.cycles}")
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    if not _fmus():
        parser.error(f"no FMUs in {FMU_DIR}: run python build_fmus.py")
    figures = dict(date=time.strftime("%Y-%m-%d %H:%M:%S"), load_average_before=os.getloadavg(),
                   **measure(args.cycles, args.repeats))
    report(figures)
    store(figures, args.label)
    print(f"wrote {RESULTS} (label {args.label!r}, key 'instances')")
    return 0


if __name__ == "__main__":
    sys.exit(_entry.run(main))
