"""How fast is the co-simulation, and where does the time go: ``python benchmarks/bench_cosim.py``.

Runs case 2 (100 s simulated, 10,000 communication steps of 0.01 s) at least
``--repeats`` times for each of

  (a) the project's fmpy master (cosim/master.py, Gauss-Seidel) over the three
      FMUs in build/fmus, FMU loading included (``Master(...)`` + ``run()``);
  (b) the same pure models stepped in-process (``pure_models.run_inprocess``),
      the floor the FMI layer adds to;
  (c) libcosim on build/case2.ssp (libcosim applies each component's first
      parameter set, so it gets the archive with case 2 alone);
  (d) ecos on build/QuadPayload.ssp with the parameter set "case2";
  (e) the same master over three trivial pythonfmu FMUs, built here in a
      temporary folder from the modelDescriptions of ours: the same variables
      (names, types, Boolean included, causalities), the same contract layer in
      front of pythonfmu's library, a do_step that does nothing.  Called exactly
      as (a) calls ours, it is the floor of the FMI stack itself;
  (f) the same master as (a) over the FMI 3.0 FMUs of the same components
      (build/fmus3: pythonfmu3 and the FMI 3.0 contract layer), same run:
      what FMI 3.0 costs per step beside FMI 2.0 ((f) - (a)) / 10,000.

and prints the median wall time and real-time factor of each, the cost of the
FMI layer per communication step ((a) - (b)) / 10,000 beside (e) per step,
the peak memory of (a), the growth with simulated time (10 s, 100 s, 1000 s)
and with the number of recorded variables, and the wall time of
``python cosim/run.py case2 --no-plot`` as a whole process.  The figures go to
``benchmarks/results.json`` under ``--label`` (default "latest"), next to
those of earlier labels, so that later changes are compared against them.

How the engines are timed: each runs in its own long-lived worker process
(``run_libcosim(..., isolated=False)`` / ``run_ecos(..., isolated=False)``),
warmed up once like the master, and every timed run is one call there, from
reading the SSP to the last row: the same span as (a), without the interpreter
start that the child-process path (``isolated=True``, the default) adds to
every run.  ``--engine-children`` also times that path, for the record.  All
variants run round-robin, one of each per round, and every run records how
many CPUs other processes kept busy meanwhile ("others": 0 on a quiet
machine).  On this 2-CPU machine a busy second CPU leaves (a), (b) and (e)
alone but makes both engines *faster* (their threads then stop handing the
GIL across CPUs), so compare runs whose "others" are near 0.

``--profile`` adds where the time goes: the time of every instance's
fmi2Set*, fmi2DoStep and fmi2Get* inside the loop of (a) and of (e)
(instrumented), each of our FMUs stepped alone with the same inputs, the
cost of recording, and a pyinstrument profile of (a) and (b) summed by
component (``pip install pyinstrument``; skipped without it).
``--compare LABEL ...`` prints stored runs side by side as a markdown table.
Nothing here is a test: the targets are printed and stored as
figures, not asserted.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import importlib.util
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import git_commit  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
from quadpayload_util import interrupt  # noqa: E402
from cosim import progress  # noqa: E402
from quadpayload_util.files import write_text  # noqa: E402,F401

from cosim.cases import get_case  # noqa: E402
from cosim.validate import number_of_steps  # noqa: E402
from quadpayload_util.files import OutputError, output_file  # noqa: E402
from cosim.system import BUILD_DIR, FMU3_DIR, FMU_DIR, PLANAR, STEP_SIZE  # noqa: E402

CASE = "case2"
RESULTS = Path(__file__).resolve().parent / "results.json"
TARGETS = dict(fmi_layer_ratio=1.5, speedup_vs_engines=1.5, rtf=100.0, process_s=1.25)


# -- the variants ------------------------------------------------------------------------

def fmu_paths(folder=FMU_DIR, prefix=""):
    return {name: Path(folder) / (prefix + file) for name, file in PLANAR.fmus.items()}


def run_master(fmus, stop_time, record=None):
    """(a) and (e): load the FMUs (model descriptions, instantiation) and run."""
    from cosim.master import Master

    result = Master(fmus, PLANAR.connections, PLANAR.order, STEP_SIZE).run(stop_time, get_case(CASE).parameters, record=record)
    if result.error:
        raise RuntimeError(result.error)
    return len(result.data)


def run_pure(stop_time):
    """(b): the pure models in a plain loop."""
    from pure_models import run_inprocess

    return len(run_inprocess(stop_time, get_case(CASE).parameters))


def busy_seconds():
    """CPU time used by the whole machine so far (all CPUs; steal counts as
    used: on a VM it is time another guest had)."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    idle = fields[3] + fields[4]  # idle + iowait
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def timed(function, *args, **kwargs):
    """Wall and CPU time of one call, and how many CPUs other processes kept
    busy meanwhile (0: a quiet machine)."""
    busy, wall, cpu = busy_seconds(), time.perf_counter(), time.process_time()
    rows = function(*args, **kwargs)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return dict(wall=wall, cpu=cpu, rows=rows, others=max(0.0, busy_seconds() - busy - cpu) / wall)


# -- (e): trivial pythonfmu FMUs with our FMUs' variables ---------------------------------

TRIVIAL_PREFIX = "Trivial"


def trivial_script(identifier, md):
    """A pythonfmu script declaring every variable of ``md``, doing nothing."""
    def start(v):
        if v.type == "Real":
            return float(v.start or 0.0)
        if v.type in ("Integer", "Enumeration"):
            return int(v.start or 0)
        return str(v.start).lower() in ("true", "1")

    lines = [f'"""{identifier}: the variables of {md.modelName}, a do_step that does nothing."""',
             "from pythonfmu import Boolean, Fmi2Slave, Integer, Real",
             "from pythonfmu.enums import Fmi2Causality, Fmi2Variability", "", "",
             f"class {identifier}(Fmi2Slave):",
             "    def __init__(self, **kwargs):",
             "        super().__init__(**kwargs)"]
    for v in md.modelVariables:
        lines.append(f"        self.{v.name} = {start(v)!r}")
        lines.append(f"        self.register_variable({v.type}({v.name!r}, causality=Fmi2Causality.{v.causality}, "
                     f"variability=Fmi2Variability.{v.variability}))")
    lines += ["", "    def do_step(self, current_time, step_size):", "        return True", "", "",
              "# pythonfmu 0.7.0 releases a reference to this dict on every instantiation (fmus/build.py).",
              'globals().setdefault("_dict_references", []).append(globals())', ""]
    return "\n".join(lines)


def build_trivial_fmus(where):
    """Build the three trivial FMUs into ``where``; return their paths and
    whether our contract layer sits in front of pythonfmu as in ours."""
    from fmpy import read_model_description

    from fmus import build

    where = Path(where)
    contract = build.have_compiler()
    for name, file in PLANAR.fmus.items():
        md = read_model_description(str(FMU_DIR / file))
        identifier = TRIVIAL_PREFIX + md.coSimulation.modelIdentifier
        script = where / f"{identifier}.py"
        script.write_text(trivial_script(identifier, md))
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(where)],
                       check=True, capture_output=True, text=True, cwd=where)
        if contract:
            # their FMU state is pythonfmu's own (the FMI variables only): not offered
            build.install_contract(where / f"{identifier}.fmu", identifier,
                                   build.Contract(can_save_state=False))
    return fmu_paths(where, TRIVIAL_PREFIX), contract


# -- engine workers ----------------------------------------------------------------------------

def engine_run(engine, stop_time):
    from cosim.engines import run_ecos, run_libcosim

    if engine == "libcosim":
        _, data = run_libcosim(BUILD_DIR / f"{CASE}.ssp", stop_time, STEP_SIZE, isolated=False)
    else:
        _, data = run_ecos(BUILD_DIR / PLANAR.ssp, stop_time, CASE, STEP_SIZE, isolated=False)
    return len(data)


def worker(engine, fd):
    """A long-lived process that times one engine run per line on stdin."""
    out = os.fdopen(fd, "w", buffering=1)
    try:
        engine_run(engine, 1.0)  # warm-up, like the master's
        out.write(json.dumps(dict(ready=True)) + "\n")
    except Exception as error:
        out.write(json.dumps(dict(ready=False, error=str(error))) + "\n")
        return 1
    for line in sys.stdin:
        command = json.loads(line)
        try:
            out.write(json.dumps(timed(engine_run, engine, command["stop_time"])) + "\n")
        except Exception as error:
            out.write(json.dumps(dict(error=str(error))) + "\n")
    return 0


class Worker:
    def __init__(self, engine, log_dir):
        read, write = os.pipe()
        self.log = open(Path(log_dir) / f"{engine}.log", "w")
        self.process = subprocess.Popen([sys.executable, __file__, "--worker", engine, str(write)],
                                        stdin=subprocess.PIPE, stdout=self.log, stderr=self.log,
                                        text=True, pass_fds=(write,), cwd=log_dir)
        os.close(write)
        self.replies = os.fdopen(read)
        first = self._reply()
        self.error = None if first.get("ready") else first.get("error", "the worker died")

    def _reply(self):
        line = self.replies.readline()
        return json.loads(line) if line else dict(error="the worker died (see its log)")

    def run(self, stop_time):
        busy = busy_seconds()
        self.process.stdin.write(json.dumps(dict(stop_time=stop_time)) + "\n")
        self.process.stdin.flush()
        reply = self._reply()
        if "error" in reply:
            raise RuntimeError(reply["error"])
        reply["others"] = max(0.0, busy_seconds() - busy - reply["cpu"]) / reply["wall"]
        return reply

    def close(self):
        if self.process.poll() is None:
            self.process.stdin.close()
            self.process.wait(timeout=60)
        self.log.close()


# -- memory (in a fresh process each) -------------------------------------------------------

def memory_probe(stop_time, trace):
    """Print the memory of one run of (a): RSS before and peak after, and
    with ``trace`` the tracemalloc peak of the run (which includes the
    preallocated result array, reported apart)."""
    import tracemalloc

    __import__("numpy")  # before the baseline, as run.py imports it
    from cosim.master import Master

    def rss_kib():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024

    before = rss_kib()
    if trace:
        run_master(fmu_paths(), 1.0)  # imports the FMUs' code: not part of the per-run figure
        tracemalloc.start()
    result = Master(fmu_paths(), PLANAR.connections, PLANAR.order, STEP_SIZE).run(stop_time, get_case(CASE).parameters)
    figures = dict(stop_time=stop_time, rows=len(result.data), rss_before_run_kib=before,
                   peak_rss_kib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                   result_array_bytes=result.data.nbytes)
    if trace:
        figures["tracemalloc_peak_bytes"] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    print(json.dumps(figures))


def probe(stop_time, trace=False):
    done = subprocess.run([sys.executable, __file__, "--memory-probe", str(stop_time)] + (["--trace"] if trace else []),
                          capture_output=True, text=True, check=True, cwd=tempfile.gettempdir())
    return json.loads(done.stdout.strip().splitlines()[-1])


# -- profile -------------------------------------------------------------------------------

#: where a frame's time goes, by the first match in its file path
CATEGORIES = (
    ("/plant/model.py", "plant integration + sensor (model)"),
    ("/plant/fmu.py", "plant adapter (fmu.py)"),
    ("/estimator/model.py", "estimator (model)"),
    ("/estimator/fmu.py", "estimator adapter (fmu.py)"),
    ("/controller/model.py", "controller (model)"),
    ("/controller/fmu.py", "controller adapter (fmu.py)"),
    ("fmi_slave.py", "slave base: input checks, dispatch (fmi_slave.py)"),
    ("checks.py", None),  # the caller's
    ("numpy/random", None),
    ("pythonfmu/fmi2slave.py", "pythonfmu get/set (Python side)"),
    ("fmpy/", "fmpy (loading; per call before the change)"),
    ("cosim/master.py", "master: loop, ctypes calls, pythonfmu C++, recording"),
    ("cosim/runner.py", "pure back-end: exchange + recording"),
)


def _category(path):
    for fragment, name in CATEGORIES:
        if path and fragment in path.replace(os.sep, "/"):
            return name
    return "other"


def summarize(root):
    """Sum the profile's leaf times by category (a leaf without a category of
    its own, a [self] or a builtin, counts for its caller's)."""
    totals = {}

    def walk(frame, inherited):
        own = _category(frame.file_path) if frame.file_path else None
        category = own if own not in (None, "other") else (inherited or own or "other")
        if not frame.children:
            totals[category] = totals.get(category, 0.0) + frame.time
        for child in frame.children:
            walk(child, category)

    walk(root, None)
    total = sum(totals.values())
    return {k: dict(seconds=round(v, 4), share=round(v / total, 4))
            for k, v in sorted(totals.items(), key=lambda kv: -kv[1])}


def profile(label, function, *args):
    from pyinstrument import Profiler

    profiler = Profiler(interval=0.0005)
    profiler.start()
    function(*args)
    profiler.stop()
    summary = summarize(profiler.last_session.root_frame())
    print(f"\nprofile of {label} (pyinstrument, {profiler.last_session.duration:.3f} s with the profiler on)")
    for name, figure in summary.items():
        print(f"  {figure['share'] * 100:5.1f} %  {figure['seconds']:7.3f} s  {name}")
    return summary


def op_breakdown(fmus, stop_time):
    """Per instance, the time of its write (fmi2Set*), step (fmi2DoStep) and
    read (fmi2Get*) in the master's loop, in us per step, and the loop's own
    time (recording included), through the master's ``timings`` hook.  Each
    timed call adds a timer (~0.1 us)."""
    from cosim.master import Master

    def run(stop, totals):
        result = Master(fmus, PLANAR.connections, PLANAR.order, STEP_SIZE).run(
            stop, get_case(CASE).parameters, timings=totals)
        if result.error:
            raise RuntimeError(result.error)

    run(1.0, {})  # warm-up: libraries loaded, caches filled
    totals = {}
    start = time.perf_counter()
    run(stop_time, totals)
    wall = time.perf_counter() - start
    steps = stop_time / STEP_SIZE
    figures = {k: round(v / steps * 1e6, 2) for k, v in totals.items()}
    figures["rest (loading, loop, recording, timers)"] = round((wall - sum(totals.values())) / steps * 1e6, 2)
    return figures


def step_alone(stop_time):
    """Each of our FMUs stepped alone, with the inputs it gets in case 2 set
    before every step exactly as in the co-simulation: fmi2DoStep's time in
    us per step, to set beside its time inside the loop (op_breakdown)."""
    import ctypes

    from cosim.master import Master

    reference = Master(fmu_paths(), PLANAR.connections, PLANAR.order, STEP_SIZE).run(stop_time, get_case(CASE).parameters)
    column = {name: reference.data[:, i] for i, name in enumerate(reference.columns)}
    figures = {}
    for name in PLANAR.order:
        # FMU calls outside the master: Ctrl-C waits for this FMU's loop (quadpayload_util/interrupt.py)
        with interrupt.deferred():
            inputs = [(target.split(".", 1)[1], source) for source, target in PLANAR.connections if target.startswith(name + ".")]
            alone = Master({name: fmu_paths()[name]}, [], [name], STEP_SIZE)
            component = alone.components[name]
            component.load(alone._log)
            slave = component.slave
            slave.setupExperiment(startTime=0.0, stopTime=stop_time)
            slave.enterInitializationMode()
            component.set(get_case(CASE).parameters.get(name, {}).items())
            component.set((variable, column[source][0]) for variable, source in inputs)
            slave.exitInitializationMode()
            set_real, do_step = slave.dll["fmi2SetReal"], slave.dll["fmi2DoStep"]
            handle = ctypes.c_void_p(slave.component)
            vrs = (ctypes.c_uint * len(inputs))(*(component.variables[v].valueReference for v, _ in inputs))
            values, n = (ctypes.c_double * len(inputs))(), ctypes.c_size_t(len(inputs))
            t, h, true = ctypes.c_double(0.0), ctypes.c_double(STEP_SIZE), ctypes.c_int(1)
            # Gauss-Seidel: the plant holds the command of t_k, the others get the values of t_k+1.
            rows = list(zip(*(column[source] for _, source in inputs)))
            first = 0 if name == PLANAR.order[0] else 1
            spent = 0.0
            for k in range(len(rows) - 1):
                values[:] = rows[k + first]
                set_real(handle, vrs, n, values)
                t.value = k * STEP_SIZE
                start = time.perf_counter()
                do_step(handle, t, h, true)
                spent += time.perf_counter() - start
            component.close()
        interrupt.check()
        figures[name] = round(spent / (len(rows) - 1) * 1e6, 2)
    return figures


# -- the benchmark ------------------------------------------------------------------------

def median(values):
    return statistics.median(values)


def parse_arguments(argv):
    """The options; the hidden ones (``--worker``, ``--memory-probe``,
    ``--trace``) are how this script runs its own child processes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of each variant (default 5)")
    parser.add_argument("--label", default="latest", help="key of this run in results.json (default: latest)")
    parser.add_argument("--out", default=str(RESULTS), help="results file (default: benchmarks/results.json)")
    parser.add_argument("--profile", action="store_true", help="also show where the time goes (instrumented loop; pyinstrument if installed)")
    parser.add_argument("--engine-children", action="store_true",
                        help="also time the engines' default child-process path (isolated=True)")
    parser.add_argument("--skip-growth", action="store_true", help="skip the 10/100/1000 s and record-subset runs")
    parser.add_argument("--compare", nargs="+", metavar="LABEL",
                        help="print a markdown table of these labels from the results file, run nothing")
    parser.add_argument("--worker", nargs=2, metavar=("ENGINE", "FD"), help=argparse.SUPPRESS)
    parser.add_argument("--memory-probe", type=float, metavar="STOP", help=argparse.SUPPRESS)
    parser.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    return parser, args


def main(argv=None):
    parser, args = parse_arguments(argv)
    if args.worker:
        return worker(args.worker[0], int(args.worker[1]))
    if args.memory_probe:
        return memory_probe(args.memory_probe, args.trace)
    if args.compare:
        if not Path(args.out).is_file():
            parser.error(f"--out {args.out}: no such results file to compare runs from")
        return compare(Path(args.out), args.compare)
    try:
        output_file(args.out)  # before minutes of runs, not after
    except OutputError as error:
        parser.error(str(error))
    return benchmark(args)


def benchmark(args):
    """Every measurement, printed, then stored under ``args.label``."""
    stop = get_case(CASE).stop_time
    steps = number_of_steps(0.0, stop, STEP_SIZE)
    build_missing_fmus()
    figures = dict(label=args.label, commit=git_commit(), date=time.strftime("%Y-%m-%d %H:%M:%S"),
                   machine=dict(cpus=os.cpu_count(), python=platform.python_version(), platform=platform.platform(),
                                load_average_before=os.getloadavg()),
                   case=CASE, simulated_s=stop, steps=steps, repeats=args.repeats)
    scratch = tempfile.TemporaryDirectory(prefix="bench_cosim_")
    tmp = Path(scratch.name)

    # minutes of work: a bar of the stages on a terminal (cosim/progress.py), the lines printed above it
    stages = progress.bar(total=6 + bool(args.engine_children) + 2 * (not args.skip_growth) + bool(args.profile),
                          desc="bench: trivial FMUs", unit="stage")
    progress.write(f"building the trivial FMUs of (e) in {tmp} ...")
    trivial, shimmed = build_trivial_fmus(tmp)
    figures["trivial_fmus_have_contract_layer"] = shimmed
    stages.update()

    stages.set_description_str("bench: the variants")
    variants, workers = make_variants(stop, trivial, tmp)
    table = time_variants(variants, stop, steps, args.repeats)
    figures["variants"] = table
    figures["per_step"] = per_step_costs(table, steps)
    stages.update()
    stages.set_description_str("bench: unzipping")
    figures["unzip_three_fmus_s"] = time_unzipping(tmp, args.repeats)
    stages.update()
    if args.engine_children:
        stages.set_description_str("bench: the engines' child processes")
        figures["engines_child_process_path"] = time_engine_children(workers, stop, args.repeats)
        stages.update()
    for w in workers.values():
        w.close()
    stages.set_description_str("bench: run.py processes")
    figures["run_py_process"] = time_run_py(tmp / "run_out", args.repeats)
    progress.write("timed the whole run.py process")
    stages.update()
    stages.set_description_str("bench: memory")
    figures["memory_a"] = probe(stop)
    progress.write("measured the peak memory")
    stages.update()
    stages.set_description_str("bench: instantiations")
    figures["instances"] = time_instances(args.repeats)
    progress.write("timed the instantiations")
    stages.update()
    if not args.skip_growth:
        stages.set_description_str("bench: growth")
        figures["growth"] = time_growth(args.repeats)
        stages.update()
        stages.set_description_str("bench: record subsets")
        figures["record_subsets"] = time_record_subsets(stop, steps)
        progress.write("timed the record subsets")
        stages.update()
    if args.profile:
        stages.set_description_str("bench: profiles")
        figures["profile"] = profile_all(stop, trivial)
        stages.update()
    stages.close()
    figures["machine"]["load_average_after"] = os.getloadavg()
    figures["targets"] = targets(figures)
    report(figures)
    store(Path(args.out), args.label, figures)
    scratch.cleanup()
    return 0


def build_missing_fmus():
    """Build the FMUs and SSPs the variants run if any is missing (FMI 2.0 and 3.0)."""
    missing = [p for p in list(fmu_paths().values()) + [BUILD_DIR / PLANAR.ssp, BUILD_DIR / f"{CASE}.ssp"] if not p.exists()]
    if missing:
        print(f"building the FMUs ({', '.join(p.name for p in missing)} missing)", file=sys.stderr)
        from cosim import assembly

        assembly.build_all(BUILD_DIR, quiet=True, readmes=False)  # the FMUs go to BUILD_DIR/fmus
    if not all(p.exists() for p in fmu_paths(FMU3_DIR).values()):
        print("building the FMI 3.0 FMUs (build/fmus3)", file=sys.stderr)
        from cosim import assembly

        assembly.build_all3(BUILD_DIR, quiet=True)


def make_variants(stop, trivial, log_dir):
    """``({key: (what, run)}, {key: engine worker})``: (a), (b), (e), (f) in this
    process, (c) and (d) in their warm workers when the engine is available."""
    variants = {
        "a": ("fmpy master, three FMUs (Gauss-Seidel, loading included)", lambda: timed(run_master, fmu_paths(), stop)),
        "b": ("pure models in-process", lambda: timed(run_pure, stop)),
        "e": ("fmpy master, three trivial pythonfmu FMUs", lambda: timed(run_master, trivial, stop)),
        "f": ("fmpy master, the three FMI 3.0 FMUs (build/fmus3, loading included)",
              lambda: timed(run_master, fmu_paths(FMU3_DIR), stop)),
    }
    workers = {}
    for key, engine in (("c", "libcosim"), ("d", "ecos")):
        w = Worker(engine, log_dir)
        if w.error:
            print(f"{engine} is not available: {w.error}", file=sys.stderr)
            w.close()
            continue
        workers[key] = w
        variants[key] = (f"{engine} ({'case2.ssp' if engine == 'libcosim' else 'QuadPayload.ssp, set case2'}, "
                         "in a warm worker process)", (lambda w=w: w.run(stop)))
    return variants, workers


def time_variants(variants, stop, steps, repeats):
    """Every variant ``repeats`` times, round-robin (one of each per round),
    after one cold run of each; their medians, spreads and RTFs by key."""
    # The first run of each in this process: unzipping (once per process and
    # file), importing the FMUs' code.  Recorded, not counted in the medians.
    cold = {}
    for key in ("a", "e", "f"):
        cold[key] = variants[key][1]()["wall"]
    variants["b"][1]()

    samples = {key: [] for key in variants}
    order = [k for k in "abcdef" if k in variants]
    for round_ in range(repeats):
        for key in order:
            run = variants[key][1]()
            assert run["rows"] == steps + 1, (key, run)
            samples[key].append(run)
        progress.write(f"round {round_ + 1}/{repeats}: " +
                       "  ".join(f"({k}) {samples[k][-1]['wall']:.3f} s" for k in order))

    table = {}
    for key in order:
        walls = [s["wall"] for s in samples[key]]
        table[key] = dict(what=variants[key][0], median_s=median(walls), min_s=min(walls), max_s=max(walls),
                          median_cpu_s=median(s["cpu"] for s in samples[key]), walls_s=walls,
                          rtf=stop / median(walls), others_cpus=median(s["others"] for s in samples[key]))
    for key in ("a", "e", "f"):
        table[key]["cold_first_run_s"] = cold[key]
    return table


def per_step_costs(table, steps):
    """The costs per communication step (us): (a), (b), the FMI layer (a) - (b)
    beside the floor (e), and FMI 3.0's (f) beside (a)."""
    a, b, e = (table[k]["median_s"] for k in "abe")
    per_step = dict(fmi_layer_us=(a - b) / steps * 1e6, floor_e_us=e / steps * 1e6,
                    a_us=a / steps * 1e6, b_us=b / steps * 1e6)
    per_step["ratio"] = per_step["fmi_layer_us"] / per_step["floor_e_us"]
    per_step["fmi3_f_us"] = table["f"]["median_s"] / steps * 1e6
    per_step["fmi3_minus_fmi2_us"] = per_step["fmi3_f_us"] - per_step["a_us"]
    per_step["fmi3_ratio"] = per_step["fmi3_f_us"] / per_step["a_us"]
    return per_step


def time_unzipping(tmp, repeats):
    """Unzipping the three FMUs, which (a) does once per process and file and
    libcosim and ecos do on every run: the median (s)."""
    from fmpy import extract

    unzip = []
    for _ in range(repeats):
        start = time.perf_counter()
        for path in fmu_paths().values():
            extract(str(path), unzipdir=tempfile.mkdtemp(dir=tmp))
        unzip.append(time.perf_counter() - start)
    return median(unzip)


def time_engine_children(workers, stop, repeats):
    """The engines that have a worker, through their default child-process path."""
    from cosim.engines import run_ecos, run_libcosim

    children = {}
    for key, call in (("c", lambda: run_libcosim(BUILD_DIR / f"{CASE}.ssp", stop)),
                      ("d", lambda: run_ecos(BUILD_DIR / PLANAR.ssp, stop, CASE))):
        if key not in workers:
            continue
        walls = []
        for _ in range(repeats):
            start = time.perf_counter()
            call()
            walls.append(time.perf_counter() - start)
        children[key] = dict(median_s=median(walls), walls_s=walls)
    return children


def time_run_py(out, repeats):
    """The whole command, as a user runs it, and whether its CSV is results/'s."""
    process = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, str(ROOT / "cosim" / "run.py"), CASE, "--no-plot", "--out", str(out)],
                       check=True, capture_output=True, text=True, cwd=ROOT)
        process.append(time.perf_counter() - start)
    reference = ROOT / "results" / f"{CASE}.csv"
    return dict(
        command=f"python cosim/run.py {CASE} --no-plot", median_s=median(process), walls_s=process,
        # None: no results/ CSV to compare with (a fresh checkout has none)
        csv_identical_to_results=(out / f"{CASE}.csv").read_bytes() == reference.read_bytes() if reference.exists()
        else None)


def time_instances(repeats):
    """bench_instances.py's first two parts."""
    instances = bench_instances()
    return dict(instantiation=instances.instantiation_costs(repeats), per_run=instances.per_run_saving())


def bench_instances():
    """benchmarks/bench_instances.py, loaded by its file: ``quadpayload bench``
    loads this script by its path, and benchmarks/ is then not on sys.path."""
    module = sys.modules.get("bench_instances")
    if module is None:
        spec = importlib.util.spec_from_file_location("bench_instances", Path(__file__).with_name("bench_instances.py"))
        module = importlib.util.module_from_spec(spec)
        sys.modules["bench_instances"] = module
        spec.loader.exec_module(module)
    return module


def time_growth(repeats):
    """(a) over 10, 100 and 1000 s simulated: wall time per step and memory."""
    growth = []
    for simulated in (10.0, 100.0, 1000.0):
        n = 3 if simulated > 100 else repeats
        walls = [timed(run_master, fmu_paths(), simulated)["wall"] for _ in range(n)]
        memory = probe(simulated, trace=True)
        growth.append(dict(simulated_s=simulated, steps=number_of_steps(0.0, simulated, STEP_SIZE), median_s=median(walls),
                           us_per_step=median(walls) / simulated * STEP_SIZE * 1e6,
                           tracemalloc_peak_bytes=memory["tracemalloc_peak_bytes"],
                           result_array_bytes=memory["result_array_bytes"],
                           peak_beyond_result_bytes=memory["tracemalloc_peak_bytes"] - memory["result_array_bytes"],
                           peak_rss_kib=memory["peak_rss_kib"]))
        progress.write(f"growth: {simulated:g} s simulated")
    return growth


def time_record_subsets(stop, steps):
    """(a) recording the first 1, 4, 8, 16 and all outputs."""
    from cosim.master import Master

    probe_master = Master(fmu_paths(), PLANAR.connections, PLANAR.order, STEP_SIZE)
    all_outputs = [f"{name}.{v.name}" for name in PLANAR.order for v in probe_master.components[name].outputs]
    recorded = []
    for count in (1, 4, 8, 16, len(all_outputs)):
        subset = all_outputs[:count]
        walls = [timed(run_master, fmu_paths(), stop, record=subset)["wall"] for _ in range(3)]
        recorded.append(dict(recorded=count, first=subset[-1], median_s=median(walls),
                             us_per_step=median(walls) / steps * 1e6))
    return recorded


def profile_all(stop, trivial):
    """``--profile``: the instrumented loops of (a) and (e), our FMUs stepped
    alone, and pyinstrument's profiles of (a) and (b) if it is installed."""
    figures = dict(instrumented_a=op_breakdown(fmu_paths(), stop), instrumented_e=op_breakdown(trivial, stop),
                   do_step_alone_a=step_alone(stop))
    try:
        figures["pyinstrument"] = {"a": profile("(a) the fmpy master", run_master, fmu_paths(), stop),
                                   "b": profile("(b) the pure models", run_pure, stop)}
    except ImportError:
        print("pyinstrument is not installed (pip install pyinstrument): no sampling profile", file=sys.stderr)
    report_profile(figures)
    return figures


def targets(figures):
    """Each target: ``[figure, met]`` (``None``: no engine to compare with)."""
    table, per_step, stop = figures["variants"], figures["per_step"], figures["simulated_s"]
    a = table["a"]["median_s"]
    fastest_engine = min((table[k]["median_s"] for k in "cd" if k in table), default=None)
    process_s = figures["run_py_process"]["median_s"]
    return {
        "fmi_layer_ratio <= 1.5": [round(per_step["ratio"], 3), per_step["ratio"] <= TARGETS["fmi_layer_ratio"]],
        "speedup of (a) over the faster engine >= 1.5": (
            [round(fastest_engine / a, 3), fastest_engine / a >= TARGETS["speedup_vs_engines"]]
            if fastest_engine else None),
        "rtf of (a) >= 100": [round(stop / a, 1), stop / a >= TARGETS["rtf"]],
        "run.py process <= 1.25 s": [round(process_s, 3), process_s <= TARGETS["process_s"]],
    }


def store(out_file, label, figures):
    """``figures`` as ``runs[label]`` of the results file, the other labels kept."""
    stored = json.loads(out_file.read_text()) if out_file.exists() else {}
    stored.setdefault("runs", {})[label] = figures
    write_text(out_file, json.dumps(stored, indent=1) + "\n")
    print(f"\nwrote {out_file} (label {label!r})")


def report(f):
    t, p = f["variants"], f["per_step"]
    print(f"\ncase 2, {f['simulated_s']:g} s simulated, {f['steps']} steps; median of {f['repeats']} runs "
          f"({f['machine']['cpus']} CPUs, load average {f['machine']['load_average_before'][0]:.2f} before)")
    print(f"{'':4}{'variant':<74}{'median s':>9}{'min s':>8}{'RTF':>8}{'others':>8}")
    for key, row in t.items():
        print(f"({key}) {row['what']:<74}{row['median_s']:>9.3f}{row['min_s']:>8.3f}{row['rtf']:>8.0f}"
              f"{row['others_cpus']:>8.2f}")
    print("    (others: CPUs that other processes kept busy during the runs, median)")
    print(f"first run in the process: (a) {t['a']['cold_first_run_s']:.3f} s, (e) {t['e']['cold_first_run_s']:.3f} s; "
          f"unzipping the three FMUs {f['unzip_three_fmus_s'] * 1e3:.1f} ms")
    print(f"per step: (a) {p['a_us']:.1f} us, (b) {p['b_us']:.1f} us, FMI layer (a)-(b) {p['fmi_layer_us']:.1f} us, "
          f"floor (e) {p['floor_e_us']:.1f} us, ratio {p['ratio']:.2f}")
    if "fmi3_f_us" in p:
        print(f"FMI 3.0 per step: (f) {p['fmi3_f_us']:.1f} us beside FMI 2.0 (a) {p['a_us']:.1f} us: "
              f"{p['fmi3_minus_fmi2_us']:+.1f} us ({p['fmi3_f_us'] / p['a_us'] - 1:+.1%})")
    if "engines_child_process_path" in f:
        print("engines through the child-process path: " + ", ".join(
            f"({k}) {v['median_s']:.3f} s" for k, v in f["engines_child_process_path"].items()))
    r = f["run_py_process"]
    print(f"{r['command']} as a process: median {r['median_s']:.3f} s "
          f"(CSV identical to results/{CASE}.csv: "
          f"{ {True: 'yes', False: 'no', None: 'no such file to compare with'}[r['csv_identical_to_results']]})")
    m = f["memory_a"]
    print(f"memory of (a) in a fresh process: {m['rss_before_run_kib'] / 1024:.1f} MiB after the imports, "
          f"peak {m['peak_rss_kib'] / 1024:.1f} MiB")
    if "instances" in f:
        bench_instances().report(f["instances"])
    if "growth" in f:
        print("growth:  simulated s   wall s   us/step   tracemalloc peak   of it the result array")
        for g in f["growth"]:
            print(f"         {g['simulated_s']:>10g} {g['median_s']:>8.3f} {g['us_per_step']:>9.1f} "
                  f"{g['tracemalloc_peak_bytes'] / 1024:>15.0f} KiB {g['result_array_bytes'] / 1024:>15.0f} KiB")
        print("recorded variables:  " + "  ".join(f"{r['recorded']}: {r['us_per_step']:.1f} us/step"
                                                   for r in f["record_subsets"]))
    print("targets:")
    for name, value in f["targets"].items():
        print(f"  {name:<48} {'n/a' if value is None else f'{value[0]:<8} ' + ('met' if value[1] else 'NOT met')}")
    note = busy_note(f["machine"], f["targets"])
    if note:
        print(note)


#: A load average above this share of the CPUs means other work shared them during the run.
BUSY_LOAD_PER_CPU = 0.5


def busy_note(machine, targets):
    """The line that says a missed target may be the machine's load, or None.

    Parameters
    ----------
    machine : dict
        The run's ``machine`` figures: ``cpus``, ``load_average_before`` and
        (when measured) ``load_average_after``, as :func:`os.getloadavg` gives them.
    targets : dict
        Target name -> ``(value, met)`` or None.

    Returns
    -------
    str or None
        None if every target was met or the machine was quiet (1-minute load
        average at most :data:`BUSY_LOAD_PER_CPU` per CPU before and after).
    """
    missed = [name for name, value in targets.items() if value is not None and not value[1]]
    loads = [machine[key][0] for key in ("load_average_before", "load_average_after") if machine.get(key)]
    cpus = machine.get("cpus") or os.cpu_count() or 1
    if not missed or not loads or max(loads) <= BUSY_LOAD_PER_CPU * cpus:
        return None
    return (f"{len(missed)} target(s) not met while the machine was busy: load average {max(loads):.2f} on "
            f"{cpus} CPUs (other processes shared them, and the timings count their time); run it again on a "
            f"quiet machine before reading the misses as the code's")


def compare(path, labels):
    """The key figures of earlier runs side by side, as a markdown table."""
    runs = json.loads(path.read_text())["runs"]
    missing = [label for label in labels if label not in runs]
    if missing:
        print(f"error: {path} has no run labelled {', '.join(missing)}; it has {', '.join(runs)}", file=sys.stderr)
        return 2
    def variant(r, key):
        v = r["variants"].get(key)
        return f"{v['median_s']:.3f} ({v['rtf']:.0f})" if v else "n/a"

    def speedup(r):
        engines = [r["variants"][k]["median_s"] for k in "cd" if k in r["variants"]]
        return f"{min(engines) / r['variants']['a']['median_s']:.1f}x" if engines else "n/a"

    def children(r):
        path = r.get("engines_child_process_path", {})
        return " / ".join(f"{v['median_s']:.2f}" for v in path.values()) or "not run"

    rows = [("commit", lambda r: r["commit"] or "?"), ("date", lambda r: r["date"])]
    rows += [(f"({key}) median s (RTF)", lambda r, key=key: variant(r, key)) for key in "abcdef"]
    rows += [
        ("(a) - (b) per step, us", lambda r: f"{r['per_step']['fmi_layer_us']:.1f}"),
        ("(e) per step, us", lambda r: f"{r['per_step']['floor_e_us']:.1f}"),
        ("(f) - (a) per step, us: FMI 3.0 beside 2.0",
         lambda r: f"{r['per_step']['fmi3_minus_fmi2_us']:+.1f}" if "fmi3_minus_fmi2_us" in r["per_step"] else "n/a"),
        ("ratio ((a) - (b)) / (e), target <= 1.5", lambda r: f"{r['per_step']['ratio']:.3f}"),
        ("(a) faster than the faster engine, target >= 1.5", speedup),
        ("engines, child-process path: (c) / (d) s", children),
        ("run.py case2 --no-plot process, s, target <= 1.25", lambda r: f"{r['run_py_process']['median_s']:.3f}"),
        ("peak RSS of (a), MiB", lambda r: f"{r['memory_a']['peak_rss_kib'] / 1024:.1f}"),
        ("other processes' CPUs during (a), median", lambda r: f"{r['variants']['a'].get('others_cpus', 0.0):.2f}"),
    ]
    print("| | " + " | ".join(labels) + " |")
    print("|---|" + "---|" * len(labels))
    for name, cell in rows:
        print(f"| {name} | " + " | ".join(str(cell(runs[label])) for label in labels) + " |")
    return 0


def report_profile(p):
    a, e = p["instrumented_a"], p["instrumented_e"]
    if a is None:
        return
    print("\nper step in the loop, us (instrumented)   (a) our FMUs   (e) trivial   stepped alone")
    for key in a:
        alone = p["do_step_alone_a"].get(key.split(".")[0]) if key.endswith(".step") else None
        print(f"  {key:<40} {a[key]:>10.2f} {e.get(key, float('nan')):>13.2f}"
              + (f" {alone:>15.2f}" if alone is not None else ""))


if __name__ == "__main__":
    sys.exit(_entry.run(main))
