"""Everything checked before any worker starts (``plan``: the command
line against the case, the system and the FMUs' modelDescriptions), and
what makes two sweeps the same sweep (``definition``, sweep.json)."""
import hashlib
import math
import numbers
import sys
from pathlib import Path
from typing import Dict, NamedTuple, Optional, Sequence, Tuple

from cosim.cases import GENERIC_METRICS, Case, get_case
from cosim.master import ConfigurationError, Master, number_of_steps
from quadpayload_util.files import output_folder
from cosim.api import ensure_fmus, merge, parse_record, parse_set, parse_swap, system_connections
from cosim.roles import check_swaps
from cosim.sweeps.spec import SEED_PARAMETER, Sweep, nested, parse_vary
from cosim.system import STEP_SIZE, System, get_system


#: the longest --connect-timeout, s: a scheduler answers in milliseconds, and
#: a socket's timeout has a ceiling of its own (about 9.2e9 s)
MAX_CONNECT_TIMEOUT = 3600.0


class Plan(NamedTuple):
    """A sweep checked against its case, system and FMUs: what the execution,
    the definition in sweep.json and the report need besides the command line."""
    #: the case swept (cosim/cases.py)
    case: Case
    #: the case's system
    system: System
    #: the estimator variant chosen (--estimator, or the system's default)
    estimator: str
    #: the parameters of --set, ``{instance: {name: value}}``
    fixed: Dict[str, Dict[str, object]]
    #: what every run varies, by its index
    sweep: Sweep
    #: the FMU file of each instance (--swap applied)
    fmus: Dict[str, Path]
    #: the system's wiring, read from its SSD
    connections: Sequence
    #: simulated seconds per run (--stop-time, or the case's)
    stop_time: float
    #: the metrics of each row: the case's, or the generic ones with --stop-time
    metrics: Tuple
    #: the outputs kept in series.h5 (--save-series), or None
    record: Optional[Sequence[str]]
    #: the sweep's folder (--out)
    out: Path
    #: the folder of the FMUs (--fmus), resolved
    fmu_dir: Path


def plan(args) -> Plan:
    """Everything checked before any worker starts (ConfigurationError otherwise)."""
    case = get_case(args.case)
    system = get_system(case.system)
    estimator = system.variant(args.estimator, args.plant)[0][1]
    fixed = parse_set(args.set)
    varies = [parse_vary(item) for item in args.vary]
    if args.runs is not None and args.runs < 1:
        raise ConfigurationError(f"--runs must be at least 1, got {args.runs}")
    if args.workers is not None and args.workers < 1:
        raise ConfigurationError(f"--workers must be at least 1, got {args.workers}")
    if isinstance(args.seed, bool) or not isinstance(args.seed, numbers.Integral) or args.seed < 0:
        raise ConfigurationError(f"--seed must be a whole number >= 0 (numpy's SeedSequence), got {args.seed!r}")
    timeout = args.connect_timeout
    if isinstance(timeout, bool) or not (isinstance(timeout, (int, float)) and 0 < timeout <= MAX_CONNECT_TIMEOUT):
        raise ConfigurationError(f"--connect-timeout must be a number of seconds > 0 and at most "
                                 f"{MAX_CONNECT_TIMEOUT:g}, got {timeout!r}")
    if args.workers is not None and args.scheduler:
        raise ConfigurationError("--workers starts a local cluster; --scheduler uses an existing one: not both")
    targets = [v.target for v in varies]
    twice = sorted({t for t in targets if targets.count(t) > 1})
    if twice:
        raise ConfigurationError(f"--vary {', '.join(twice)}: varied twice")
    fixed_targets = {f"{i}.{n}" for i, values in fixed.items() for n in values}
    both = sorted(fixed_targets & set(targets))
    if both:
        raise ConfigurationError(f"{', '.join(both)}: both --set and --vary")
    stop_time = case.stop_time if args.stop_time is None else args.stop_time
    number_of_steps(0.0, stop_time, STEP_SIZE)
    if args.record is not None and not args.save_series:
        raise ConfigurationError("--record chooses the outputs --save-series keeps: use it with --save-series")
    fmu_dir = Path(args.fmus).resolve()
    files = sorted(set(system.fmu_files(estimator, args.plant).values()))
    ensure_fmus(fmu_dir, system, files)
    swaps = parse_swap(args.swap, list(system.fmus))
    fmus = dict(system.fmu_paths(fmu_dir, estimator, args.plant), **swaps)
    # each swapped FMU against its role (cosim/roles.py), as run.py checks it: optional inputs it lacks unwired
    roles = check_swaps(system, swaps, estimator, args.plant)
    for line in roles.skipped:
        print(f"note: {line}", file=sys.stderr)
    connections = [c for c in system_connections(fmu_dir, system, estimator, args.plant)
                   if tuple(c) not in set(roles.dropped)]
    checker = Master(fmus, connections, system.order, STEP_SIZE, args.algorithm)  # reads the modelDescriptions only
    variables = {name: component.variables for name, component in checker.components.items()}
    for vary in varies:
        instance, name = vary.target.split(".", 1)
        v = variables.get(instance, {}).get(name)
        if v is not None and v.type in ("Integer", "Enumeration"):
            values = vary.values if vary.kind == "grid" else vary.args
            if vary.kind in ("uniform", "normal") or any(float(x) != int(x) for x in values):
                raise ConfigurationError(f"--vary {vary.target}: an Integer parameter takes whole numbers: "
                                         "use choice or a grid of whole numbers")
    seed_targets = [f"{name}.{SEED_PARAMETER}" for name in system.order
                    if SEED_PARAMETER in variables[name] and f"{name}.{SEED_PARAMETER}" not in set(targets) | fixed_targets]
    sweep = Sweep(varies, args.seed, args.runs, seed_targets)
    if sweep.runs > 1 and not sweep.random and not seed_targets:
        raise ConfigurationError(f"--runs {sweep.runs}: nothing varies from run to run (no random --vary, and no "
                                 f"{SEED_PARAMETER} left to vary): the runs would all be the same")
    sample = merge(merge(case.parameters, fixed), nested(sweep.values(0)))
    checker.check_parameters(sample)
    record = None
    if args.save_series:
        outputs = [f"{name}.{v.name}" for name in system.order for v in checker.components[name].outputs]
        record = parse_record(args.record) if args.record else outputs
        missing = [r for r in record if r not in outputs]
        if missing:
            raise ConfigurationError(f"--record: {', '.join(missing)}: not an output of any instance")
    metrics = case.metrics if args.stop_time is None else GENERIC_METRICS
    out = output_folder(args.out or f"results/sweep-{args.case}")
    return Plan(case=case, system=system, estimator=estimator, fixed=fixed, sweep=sweep, fmus=fmus,
                connections=connections, stop_time=stop_time, metrics=metrics, record=record, out=out,
                fmu_dir=fmu_dir)


def definition(args, p: Plan):
    """What makes two sweeps the same sweep (checked by --resume)."""
    digests = {name: hashlib.sha256(Path(path).read_bytes()).hexdigest() for name, path in p.fmus.items()}
    return dict(case=args.case, vary=args.vary, seed=args.seed, runs=p.sweep.runs, set=args.set,
                stop_time=p.stop_time, estimator=p.estimator, plant=args.plant, algorithm=args.algorithm,
                fmus=digests, record=p.record)


