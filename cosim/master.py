"""A fixed-step co-simulation master for FMI 2.0 and FMI 3.0 co-simulation FMUs, on fmpy.

Usage::

    master = Master({"plant": "Plant.fmu", ...}, connections, order)
    result = master.run(stop_time, parameters={"plant": {"m_l": 0.3}})

The master knows nothing of the components but what their modelDescription
says: before anything is instantiated it checks every connection (the port
exists, is an output or input as it should be, and the two ends agree on type
and unit) and every parameter it is asked to set.  Results are kept in a
preallocated array, one column per output of every FMU, so a run that fails
still returns every communication point it completed.

fmpy loads and initializes the FMUs; the communication steps bypass its
convenience methods (which build new ctypes arrays and lists on every call):
each run prebuilds, per instance, the value-reference and value arrays of
every fmi2Set*/fmi2Get* call and calls the FMU's foreign functions with them
directly (see :mod:`cosim.exchange`), checking each status as fmpy does.  A step
thus costs little more than the FMUs' own calls: see benchmarks/README.md.
"""
import ctypes
import time

import numpy as np
from fmpy.fmi1 import FMICallException

from cosim import progress, validate
from quadpayload_util import interrupt
from quadpayload_util.errors import ConfigurationError, CosimError  # noqa: F401  (part of the master's API)
from cosim.exchange import FMI2, FMI3, Exchange, by_kind
from cosim.loading import FMUInstance, LoadError
from cosim.results import Result  # noqa: F401  (part of the master's API)

ALGORITHMS = ("gauss-seidel", "jacobi")
_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
#: the progress bar of a run moves once per this many communication steps
#: (under a tenth of a second of a run's wall time) and shows once a run has lasted
#: PROGRESS_DELAY seconds (a shorter run never imports tqdm: cosim/progress.py)
PROGRESS_STEPS = 1000
PROGRESS_DELAY = 3.0


def number_of_steps(start_time, stop_time, step_size):
    """How many communication steps run from ``start_time`` to ``stop_time``."""
    try:
        return validate.number_of_steps(start_time, stop_time, step_size)
    except ValueError as error:
        raise ConfigurationError(str(error)) from None


def _allocate(rows, columns):
    """The result array, NaN-filled; ConfigurationError, with the size, if
    it would not fit in memory (checked before any FMU is loaded)."""
    problem = validate.result_size_problem(rows, columns)
    if problem is None:
        try:
            return np.full((rows, columns), np.nan)
        except MemoryError:
            problem = f"the results of {rows} x {columns} values ({8 * rows * columns / 2**30:.4g} GiB) do not fit in memory"
    raise ConfigurationError(problem)


def _split(port):
    try:
        return validate.split_port(port)
    except ValueError as error:
        raise ConfigurationError(str(error)) from None


class Master:
    """Fixed-step master over named FMU instances."""

    def __init__(self, fmus, connections, order=None, step_size=0.01, algorithm="gauss-seidel",
                 reuse_instances=False):
        """``reuse_instances``: keep each instance after a run that ended well
        and start the next run with fmi2Reset instead of freeing it and
        instantiating again (the results are the same: tests/cosim/test_instances.py;
        call ``close()`` when done)."""
        if algorithm not in ALGORITHMS:
            raise ConfigurationError(f"unknown algorithm {algorithm!r}; use one of {', '.join(ALGORITHMS)}")
        if not step_size > 0:
            raise ConfigurationError(f"step size must be > 0, got {step_size!r}")
        self.step_size = float(step_size)
        self.algorithm = algorithm
        self.reuse_instances = bool(reuse_instances)
        self.order = list(order or fmus)
        if sorted(self.order) != sorted(fmus):
            raise ConfigurationError(f"the order {self.order} must name each instance of {sorted(fmus)} once")
        self.components = {name: FMUInstance(name, path) for name, path in fmus.items()}
        self.connections = [tuple(c) for c in connections]
        self.check_connections()
        self.messages = []

    # -- checks done before anything runs ------------------------------------------
    def _tables(self):
        return ({name: c.variables for name, c in self.components.items()},
                {name: c.path for name, c in self.components.items()})

    def check_connections(self):
        problems = validate.connection_problems(*self._tables(), self.connections)
        if problems:
            raise ConfigurationError("the FMUs do not fit the system's connections:\n  " + "\n  ".join(problems))

    def check_parameters(self, parameters):
        problems = validate.parameter_problems(*self._tables(), parameters)
        if problems:
            raise ConfigurationError("cannot set:\n  " + "\n  ".join(problems))

    # -- the run --------------------------------------------------------------------
    def _log(self, _env, instance, status, _category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        who = instance.decode("utf-8", "replace") if isinstance(instance, bytes) else str(instance)
        self.messages.append((who, int(status), text))

    def run(self, stop_time, parameters=None, start_time=0.0, record=None, timings=None):
        """Run from ``start_time`` to ``stop_time``; always returns a Result.

        ``record`` optionally limits the recorded outputs to a list of
        ``instance.variable`` names (default: every output of every FMU).
        Outputs that are neither recorded nor connected are then not read
        at all.  ``timings``: a dict that, if given, receives the seconds
        spent in each instance's ``write``, ``step`` and ``read`` of the
        communication steps, as ``"<instance>.<op>"`` (each timed call adds
        a timer of its own, some 0.1 us).
        """
        parameters = parameters or {}
        self.check_parameters(parameters)
        n_steps = number_of_steps(start_time, stop_time, self.step_size)
        self.messages = []
        wall_start = time.perf_counter()
        plan = _RunLayout(self, record)
        data = _allocate(n_steps + 1, len(plan.columns))
        #: where the run is, for the message if an FMU fails: phase, instance, t
        where = _Where()
        rows, error = 0, None
        # Ctrl-C must not reach the FMUs' Python (quadpayload_util/interrupt.py): it is
        # held until the next communication point, where the run stops.
        with interrupt.deferred() as sigint:
            try:
                for name in self.order:
                    where.instance = name
                    self.components[name].load(self._log)
                    if sigint.pending:
                        break
                else:
                    clock = ctypes.c_double(start_time)  # the t_k every fmi2DoStep of a step gets
                    exchanges = {name: plan.exchange(name, clock, timings) for name in self.order}
                    where.phase = "initialization"
                    initialize = (self._initialize_jacobi if self.algorithm == "jacobi"
                                  else self._initialize_gauss_seidel)
                    initialize(parameters, start_time, stop_time, exchanges, plan, where)
                    data[:, 0] = start_time + np.arange(n_steps + 1) * self.step_size
                    data[0, 1:] = plan.current[plan.keep]
                    rows = 1
                    where.phase = "step"
                    rows = self._step(exchanges, plan, data, clock, start_time, n_steps, where, sigint)
                    if not sigint.pending:
                        where.phase = "termination"
                        for name in self.order:
                            where.instance = name
                            self.components[name].slave.terminate()
                        for comp in self.components.values():
                            comp.reusable = True
            except (FMICallException, LoadError) as exc:
                error = self._describe_failure(getattr(exc, "instance", where.instance), where, exc)
                rows = where.rows if where.phase == "step" else rows
            finally:
                for comp in self.components.values():
                    comp.release(self.reuse_instances and comp.reusable)
        result = Result(plan.columns, data[:rows], error, time.perf_counter() - wall_start,
                        [f"{w}: {_STATUS[s]}: {m}" for w, s, m in self.messages])
        # (taken either way: a failed run is reported as failed, and the flag
        # must not stop the next run)
        if interrupt.take() and error is None:
            raise interrupt.Interrupted(result)
        return result

    def _step(self, exchanges, plan, data, clock, start_time, n_steps, where, sigint):
        """The communication steps: prebuilt calls only (cosim/exchange.py).
        Returns the number of rows recorded; ``where`` follows along; a
        Ctrl-C (``sigint.pending``) ends the loop at the next step."""
        h, current, keep = self.step_size, plan.current, plan.keep
        # a view made once; fancy indexing and one assignment cost a third of np.take(out=) per row
        rows = data[:, 1:]
        steps = [(x.write, x.step, x.read) for x in (exchanges[name] for name in self.order)]
        where.rows = 1
        jacobi = self.algorithm == "jacobi"
        # A bar on a terminal for a run that lasts (cosim/progress.py), moved
        # once per PROGRESS_STEPS steps: the steps themselves stay as they were.
        with progress.bar(total=n_steps, desc="simulating", unit="step", delay=PROGRESS_DELAY) as bar:
            for first in range(0, n_steps, PROGRESS_STEPS):
                last = min(first + PROGRESS_STEPS, n_steps)
                if jacobi:  # every input from the previous communication point
                    for k in range(first, last):
                        if sigint.pending:
                            break
                        where.t = clock.value = start_time + k * h
                        for write_inputs, _, _ in steps:
                            write_inputs()
                        for _, do_step, _ in steps:
                            do_step()
                        for _, _, read_outputs in steps:
                            read_outputs()
                        where.rows = k + 2
                        rows[k + 1] = current[keep]
                else:
                    for k in range(first, last):
                        if sigint.pending:
                            break
                        where.t = clock.value = start_time + k * h
                        for write_inputs, do_step, read_outputs in steps:
                            write_inputs()
                            do_step()
                            read_outputs()
                        where.rows = k + 2
                        rows[k + 1] = current[keep]
                bar.update(where.rows - 1 - bar.n)
                if sigint.pending:
                    break
        return where.rows

    def _enter_initialization(self, name, parameters, start_time, stop_time, where):
        where.instance = name
        comp = self.components[name]
        comp.enter_initialization(start_time, stop_time)
        comp.set(parameters.get(name, {}).items())
        return comp

    def _initialize_gauss_seidel(self, parameters, start_time, stop_time, exchanges, plan, where):
        """Each FMU leaves initialization in turn, with the inputs from the
        ones before it (the same order as the steps)."""
        initialized = set()
        for name in self.order:
            comp = self._enter_initialization(name, parameters, start_time, stop_time, where)
            ready = [(target, source) for source, target in self.connections
                     if _split(target)[0] == name and _split(source)[0] in initialized]
            if ready:
                comp.set((_split(target)[1], plan.current[plan.slots[source]]) for target, source in ready)
            comp.slave.exitInitializationMode()
            exchanges[name].read()
            initialized.add(name)

    def _initialize_jacobi(self, parameters, start_time, stop_time, exchanges, plan, where):
        """As libcosim and ecos do: all FMUs enter initialization mode, the
        connected values are exchanged once while all are in it, then all
        leave it.  An FMU that computes its outputs on leaving initialization
        (ours do) thus passes its start values at t = 0."""
        for name in self.order:
            self._enter_initialization(name, parameters, start_time, stop_time, where)
        for name in self.order:
            where.instance = name
            exchanges[name].read()
        snapshot = plan.current.copy()
        for name in self.order:
            where.instance = name
            exchanges[name].write(snapshot)
        for name in self.order:
            where.instance = name
            self.components[name].slave.exitInitializationMode()
        for name in self.order:
            where.instance = name
            exchanges[name].read()

    def _describe_failure(self, who, where, exc):
        # pythonfmu adds a generic 'Fatal py exception' line after the model's
        # own error message; the model's message is the one that explains.
        own = [m for w, s, m in self.messages if w == who and s >= 2 and not m.startswith("Fatal py exception")]
        when = f"at t = {where.t:.6g} s" if where.phase == "step" else f"during {where.phase}"
        if isinstance(exc, LoadError):  # what failed, and all the FMU said about it
            logged = [m for w, s, m in self.messages if w == who] or ["nothing"]
            return f"{who} failed {when}: {exc}; the FMU logged: {'; '.join(logged)}"
        detail = "; ".join(own) if own else str(exc)
        who, detail = validate.non_finite_source(who, detail, self.connections)  # blame the value's maker
        return f"{who} failed {when}: {detail}"

    def close(self):
        for comp in self.components.values():
            comp.close()


class _Where:
    """Where a run is: what the message of a failed FMU call says."""

    def __init__(self):
        self.phase, self.instance, self.t, self.rows = "loading", None, 0.0, 0


class _RunLayout:
    """The layout of one run: its columns, the array of current values (each
    instance's outputs of one FMI type side by side, so that fmi2GetReal
    writes straight into it) and each instance's connected inputs."""

    def __init__(self, master, record):
        components, order = master.components, master.order
        columns = ["time"] + [f"{name}.{v.name}" for name in order for v in components[name].outputs]
        if record is not None:
            known = set(columns[1:])
            missing = [r for r in record if r not in known]
            if missing:
                raise ConfigurationError(f"cannot record {', '.join(missing)}: not an output of any instance")
            columns = ["time"] + list(record)
        needed = set(columns[1:]) | {source for source, _ in master.connections}
        self.slots, self.layout = {}, {}
        for name in order:
            outputs = [v for v in components[name].outputs if f"{name}.{v.name}" in needed]
            self.layout[name] = by_kind(outputs)
            for _, variables in self.layout[name]:
                for v in variables:
                    self.slots[f"{name}.{v.name}"] = len(self.slots)
        self.columns = columns
        self.current = np.zeros(len(self.slots))
        self.keep = np.array([self.slots[c] for c in columns[1:]], dtype=np.intp)
        self.inputs = {name: [] for name in order}
        for source, target in master.connections:
            t_inst, t_var = _split(target)
            self.inputs[t_inst].append((components[t_inst].variables[t_var], self.slots[source]))
        self.components, self.h = components, master.step_size

    def exchange(self, name, clock, timings=None):
        component = self.components[name]
        return Exchange(name, component.slave, self.current, self.slots, self.layout[name],
                        by_kind(self.inputs[name], key=lambda vs: vs[0]), clock, self.h, timings,
                        FMI3 if component.fmi3 else FMI2)
