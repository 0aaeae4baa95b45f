"""Everything checked before any worker starts (``plan``: the sweep's
spec against the case, the system and the FMUs' modelDescriptions), and
what makes two sweeps the same sweep (``definition``, sweep.json)."""
import hashlib
import math
import numbers
import sys
from pathlib import Path
from typing import Dict, NamedTuple, Optional, Sequence, Tuple

from cosim.assembly import ensure_fmus, system_connections
from cosim.cases import GENERIC_METRICS, Case, get_case
from quadpayload_util.errors import ConfigurationError
from cosim.master import Master, number_of_steps
from cosim.options import merge
from quadpayload_util.files import output_folder
from cosim.roles import check_swaps, check_swaps_exist
from cosim.spec import API, SweepSpec
from cosim.sweeps.draws import SEED_PARAMETER, Sweep, check_vary, nested
from cosim.system import FMU3_DIR, FMU_DIR, STEP_SIZE, System, get_system


#: the longest --connect-timeout, s: a scheduler answers in milliseconds, and
#: a socket's timeout has a ceiling of its own (about 9.2e9 s)
MAX_CONNECT_TIMEOUT = 3600.0


class Plan(NamedTuple):
    """A sweep checked against its case, system and FMUs: what the execution,
    the definition in sweep.json and the report need."""
    #: the sweep, as given
    spec: SweepSpec
    #: the case swept (cosim/cases.py)
    case: Case
    #: the case's system
    system: System
    #: the estimator variant chosen (the run's, or the system's default)
    estimator: str
    #: the run's fixed parameters, ``{instance: {name: value}}``
    fixed: Dict[str, Dict[str, object]]
    #: what every run varies, by its index
    sweep: Sweep
    #: the FMU file of each instance (the swaps applied)
    fmus: Dict[str, Path]
    #: the system's wiring, read from its SSD
    connections: Sequence
    #: simulated seconds per run (the run's stop time, or the case's)
    stop_time: float
    #: the metrics of each row: the case's, or the generic ones with a stop time of the run's own
    metrics: Tuple
    #: the outputs kept in series.h5 (``save_series``), or None
    record: Optional[Sequence[str]]
    #: the sweep's folder
    out: Path
    #: the folder of the FMUs, resolved
    fmu_dir: Path


def plan(spec: SweepSpec, voice=API) -> Plan:
    """Everything checked before any worker starts.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    voice : cosim.spec.Voice
        How the messages name the options (keywords, or the command line's flags).

    Returns
    -------
    Plan

    Raises
    ------
    ConfigurationError
        What is wrong, in ``voice``, before anything in the folder is touched.
    """
    run = spec.run
    case = get_case(run.case)
    system = get_system(case.system)
    estimator = system.variant(run.estimator, run.plant)[0][1]
    fixed = {instance: dict(values) for instance, values in run.parameters.items()}
    def where(target):
        return f"{voice('vary')} {target}"

    varies = [check_vary(target, distribution, where(target)) for target, distribution in spec.vary.items()]
    for name in ("runs", "workers"):
        value = getattr(spec, name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
            raise ConfigurationError(f"{voice(name)} must be a whole number, got {value!r}")
        if value is not None and value < 1:
            raise ConfigurationError(f"{voice(name)} must be at least 1, got {value!r}")
    if isinstance(spec.seed, bool) or not isinstance(spec.seed, numbers.Integral) or spec.seed < 0:
        raise ConfigurationError(f"{voice('seed')} must be a whole number >= 0 (numpy's SeedSequence), got {spec.seed!r}")
    timeout = spec.connect_timeout
    if isinstance(timeout, bool) or not (isinstance(timeout, (int, float)) and 0 < timeout <= MAX_CONNECT_TIMEOUT):
        raise ConfigurationError(f"{voice('connect_timeout')} must be a number of seconds > 0 and at most "
                                 f"{MAX_CONNECT_TIMEOUT:g}, got {timeout!r}")
    if spec.workers is not None and spec.scheduler:
        raise ConfigurationError(f"{voice('workers')} starts a local cluster; {voice('scheduler')} uses an "
                                 "existing one: not both")
    if run.master not in ("fmpy", "python"):
        raise ConfigurationError(f"{voice('master')} {run.master}: a sweep runs on the fmpy master or the "
                                 "python one (the pure models)")
    targets = [v.target for v in varies]
    fixed_targets = {f"{i}.{n}" for i, values in fixed.items() for n in values}
    both = sorted(fixed_targets & set(targets))
    if both:
        raise ConfigurationError(f"{', '.join(both)}: both {voice('parameters')} and {voice('vary')}")
    stop_time = case.stop_time if run.stop_time is None else run.stop_time
    number_of_steps(0.0, stop_time, STEP_SIZE)
    if run.record is not None and not spec.save_series:
        raise ConfigurationError(f"{voice('record')} chooses the outputs {voice('save_series')} keeps: use it "
                                 f"with {voice('save_series')}")
    fmu_dir = Path(FMU_DIR if run.fmus is None else run.fmus).resolve()
    if run.fmi == 3 and fmu_dir == FMU_DIR:
        fmu_dir = FMU3_DIR
    files = sorted(set(system.fmu_files(estimator, run.plant).values()))
    ensure_fmus(fmu_dir, system, files)
    swaps = check_swaps_exist(run.swaps, list(system.fmus), voice)
    fmus = dict(system.fmu_paths(fmu_dir, estimator, run.plant), **swaps)
    # each swapped FMU against its role (cosim/roles.py), as run.py checks it: optional inputs it lacks unwired
    roles = check_swaps(system, swaps, estimator, run.plant)
    for line in roles.skipped:
        print(f"note: {line}", file=sys.stderr)
    connections = [c for c in system_connections(fmu_dir, system, estimator, run.plant)
                   if tuple(c) not in set(roles.dropped)]
    checker = Master(fmus, connections, system.order, STEP_SIZE, run.algorithm)  # reads the modelDescriptions only
    if run.master == "python":
        from cosim.runner import Runner

        Runner(fmus, connections, system.order, STEP_SIZE, run.algorithm)  # the project's components only
    variables = {name: component.variables for name, component in checker.components.items()}
    for vary in varies:
        instance, name = vary.target.split(".", 1)
        v = variables.get(instance, {}).get(name)
        if v is not None and v.type in ("Integer", "Enumeration"):
            values = vary.values if vary.kind == "grid" else vary.args
            if vary.kind in ("uniform", "normal") or any(float(x) != int(x) for x in values):
                raise ConfigurationError(f"{where(vary.target)}: an Integer parameter takes whole numbers: "
                                         "use choice or a grid of whole numbers")
    seed_targets = [f"{name}.{SEED_PARAMETER}" for name in system.order
                    if SEED_PARAMETER in variables[name] and f"{name}.{SEED_PARAMETER}" not in set(targets) | fixed_targets]
    sweep = Sweep(varies, spec.seed, spec.runs, seed_targets)
    if sweep.runs > 1 and not sweep.random and not seed_targets:
        raise ConfigurationError(f"{voice('runs')} {sweep.runs}: nothing varies from run to run (no random "
                                 f"{voice('vary')}, and no {SEED_PARAMETER} left to vary): the runs would all be the same")
    sample = merge(merge(case.parameters, fixed), nested(sweep.values(0)))
    checker.check_parameters(sample)
    record = None
    if spec.save_series:
        outputs = [f"{name}.{v.name}" for name in system.order for v in checker.components[name].outputs]
        record = list(run.record) if run.record else outputs
        missing = [r for r in record if r not in outputs]
        if missing:
            raise ConfigurationError(f"{voice('record')}: {', '.join(missing)}: not an output of any instance")
    metrics = case.metrics if run.stop_time is None else GENERIC_METRICS
    out = output_folder(spec.out or f"results/sweep-{run.case}", voice("out"))
    return Plan(spec=spec, case=case, system=system, estimator=estimator, fixed=fixed, sweep=sweep, fmus=fmus,
                connections=connections, stop_time=stop_time, metrics=metrics, record=record, out=out,
                fmu_dir=fmu_dir)


def definition(p: Plan):
    """What makes two sweeps the same sweep (checked by a resume): the
    SweepSpec's data (:meth:`cosim.spec.SweepSpec.to_dict`), the estimator
    it resolves to, the stop time and the FMUs' SHA-256 digests."""
    digests = {name: hashlib.sha256(Path(path).read_bytes()).hexdigest() for name, path in p.fmus.items()}
    data = p.spec.to_dict()
    data["run"].update(estimator=p.estimator, stop_time=p.stop_time)
    return dict(data, fmus=digests, record=p.record)
