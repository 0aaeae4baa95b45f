"""The checks of a system against its FMUs' modelDescriptions, made once for
every consumer: the master before it instantiates anything, the SSP writer
before it writes an archive, and the step count every engine runs.

Each check returns the list of problems (empty if none), in the user's terms;
the caller raises them as its own error, so one bad system gives one message
that names everything wrong with it.
"""
import difflib
import math
import re


def split_port(port):
    """``"plant.x_Q"`` -> ``("plant", "x_Q")``; ``ValueError`` for anything else."""
    instance, dot, variable = port.partition(".")
    if not dot or not instance or not variable:
        raise ValueError(f"{port!r}: a port is named 'instance.variable'")
    return instance, variable


def number_of_steps(start_time, stop_time, step_size):
    """How many communication steps run from ``start_time`` to ``stop_time``;
    ``ValueError`` unless that is a whole number >= 1 of finite steps."""
    if not (isinstance(step_size, (int, float)) and math.isfinite(step_size) and step_size > 0):
        raise ValueError(f"step size must be a finite number > 0, got {step_size!r}")
    if isinstance(stop_time, bool) or not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time)):
        raise ValueError(f"stop time must be a finite number, got {stop_time!r}")
    if not stop_time > start_time:
        raise ValueError(f"stop time {stop_time!r} must be after the start time {start_time!r}")
    n_steps = int(round((stop_time - start_time) / step_size))
    if n_steps < 1 or abs(start_time + n_steps * step_size - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise ValueError(f"stop time {stop_time!r} is not a whole number of {step_size} s steps after {start_time!r}")
    return n_steps


def available_memory():
    """Bytes the kernel says a new allocation can get (MemAvailable), or None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def result_size_problem(rows, columns, available=None):
    """Why a result array of ``rows`` x ``columns`` doubles cannot be held
    in memory, or None.  The masters keep a run's results in one array
    allocated before the first step (so that a failed run still returns
    every row it completed), so a run too long for the memory is refused
    before it starts rather than killed by the kernel half-way."""
    needed = 8 * rows * columns
    available = available_memory() if available is None else available
    if available is None or needed <= available:
        return None
    return (f"the results of {rows} communication points x {columns} columns would need "
            f"{needed / 2**30:.4g} GiB of memory; {available / 2**30:.4g} GiB are available: "
            "shorten --stop-time (or record fewer outputs)")


#: FMI 3.0's types as the FMI 2.0 type that carries the same values: a system
#: may connect an FMI 2.0 FMU's Real to an FMI 3.0 FMU's Float64.
_AS_FMI2 = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
            "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer"}


def value_type(variable):
    """The variable's type in FMI 2.0's terms (Real, Integer, Boolean, ...)."""
    return _AS_FMI2.get(variable.type, variable.type)


def connection_problems(variables, paths, connections):
    """``variables``: instance -> {name: fmpy ModelVariable}; ``paths``:
    instance -> the FMU file (for the messages)."""
    problems = []
    targets = {}
    for source, target in connections:
        ends = []
        for port, causality in ((source, "output"), (target, "input")):
            try:
                instance, name = split_port(port)
            except ValueError as error:
                problems.append(str(error))
                ends.append(None)
                continue
            if instance not in variables:
                problems.append(f"{port}: no instance named {instance!r} (instances: {', '.join(variables)})")
                ends.append(None)
                continue
            v = variables[instance].get(name)
            if v is None:
                problems.append(f"{port}: {paths[instance]} has no variable {name!r}")
            elif v.causality != causality:
                problems.append(f"{port}: causality is {v.causality}, expected {causality}")
            ends.append(v)
        if targets.setdefault(target, source) != source:
            problems.append(f"{target}: connected twice (from {targets[target]} and {source})")
        a, b = ends
        if a is not None and b is not None:
            if value_type(a) != value_type(b):
                problems.append(f"{source} -> {target}: type {a.type} does not match {b.type}")
            elif _shape(a) != _shape(b):
                problems.append(f"{source} -> {target}: shape {_shape(a)} does not match {_shape(b)}")
            if a.unit and b.unit and a.unit != b.unit:
                problems.append(f"{source} -> {target}: unit {a.unit} does not match {b.unit}")
    return problems


def parameter_problems(variables, paths, parameters, types=None):
    """``parameters``: instance -> {name: value}; ``types``: the FMI types
    the consumer can set (None: any)."""
    problems = []
    for instance, values in parameters.items():
        if instance not in variables:
            problems.append(f"no instance named {instance!r} (instances: {', '.join(variables)})")
            continue
        for name, value in values.items():
            v = variables[instance].get(name)
            if v is None:
                close = difflib.get_close_matches(name, list(variables[instance]), n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                problems.append(f"{instance}.{name}: {paths[instance]} has no such variable{hint}")
            elif v.causality not in ("parameter", "input"):
                problems.append(f"{instance}.{name}: its causality is {v.causality}; only parameters "
                                "and inputs can be set")
            elif v.variability == "constant":
                problems.append(f"{instance}.{name}: is a constant")
            elif types is not None and value_type(v) not in types:
                problems.append(f"{instance}.{name}: is a {v.type}, which is not supported")
            elif _shape(v):
                problems.append(f"{instance}.{name}: is an array; only scalars can be set")
            elif value_type(v) in ("Integer", "Enumeration") and float(value) != int(value):
                problems.append(f"{instance}.{name}: is an Integer, got {value!r}")
            elif v.type in ("Integer", "Enumeration"):
                problem = _integer_problem(int(value), v)
                if problem:
                    problems.append(f"{instance}.{name} = {value!r}: {problem}")
    return problems


#: FMI 2.0's Integer is a 32-bit int: a larger value would wrap on its way in
INT32 = (-2**31, 2**31 - 1)


def _integer_problem(value, variable):
    """Why an Integer value cannot be set: outside 32 bits (it would wrap,
    silently: 4294967296 arrives as 0) or outside the variable's declared
    min/max; None if it fits."""
    if not INT32[0] <= value <= INT32[1]:
        return f"an FMI Integer is 32-bit, from {INT32[0]} to {INT32[1]}"
    low = None if variable.min is None else int(float(variable.min))
    high = None if variable.max is None else int(float(variable.max))
    if (low is not None and value < low) or (high is not None and value > high):
        return (f"outside its declared range, [{low if low is not None else INT32[0]}, "
                f"{high if high is not None else INT32[1]}]")
    return None


def _shape(variable):
    """An FMI 3.0 array's dimensions (their start sizes); () for a scalar."""
    return tuple(getattr(d, "start", None) for d in (getattr(variable, "dimensions", None) or []))


_NON_FINITE_INPUT = re.compile(r"input (\w+) must be finite, got (\S+) \(step from t = ([^)]+)\)")


def non_finite_source(who, detail, connections):
    """A component that failed on a non-finite input did not make that
    value: the component whose output feeds it did.  ``(who, detail)`` of
    the failure as the model reported it -> ``(producer, detail)`` naming
    the producer's output, or as given when the input is not connected."""
    found = _NON_FINITE_INPUT.fullmatch(detail.strip())
    if found is None:
        return who, detail
    port, value, t = found.groups()
    source = next((s for s, target in connections if target == f"{who}.{port}"), None)
    if source is None:
        return who, detail
    producer, output = split_port(source)
    return producer, f"its output {output} = {value} is not finite; {who} refused it: {detail.strip()}"
