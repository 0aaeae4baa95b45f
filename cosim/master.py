"""The fixed-step co-simulation master, over FMUs or over the pure components.

Usage::

    master = Master({"plant": "Plant.fmu", ...}, connections, order)
    result = master.run(stop_time, parameters={"plant": {"m_l": 0.3}})

The master knows nothing of the instances but what their back-end says of
their ports: before anything is instantiated it checks every connection (the
port exists, is an output or input as it should be, and the two ends agree on
type and unit) and every parameter it is asked to set.  Results are kept in a
preallocated array, one column per output of every instance, so a run that
fails still returns every communication point it completed.

Everything a run does is written here once: the order and step checks, the
record check, the size of the results, Gauss-Seidel and Jacobi
initialization and stepping, recording, the failure message and Ctrl-C.  A
back-end supplies only the instances and the few things its fast path needs:

- ``FMUS`` (:class:`cosim.loading.FMUBackend`, the default): FMU files
  through fmpy, each communication step as prebuilt ctypes calls into the
  FMUs' libraries (:mod:`cosim.exchange`), which write into one float array
  of current values.  A step thus costs little more than the FMUs' own
  calls: see benchmarks/README.md.
- :class:`cosim.runner.ComponentBackend`: the project's pure components
  (``fmus/<name>/component.py``), no FMI, stepped exactly as their FMUs are
  (:class:`cosim.runner.Runner`; ``run.py --master python``), to the bit.

An instance of a back-end has ``variables`` (name -> port or model variable),
``outputs``, ``path``, ``load(log)``, ``enter_initialization(start, stop)``,
``set(names_values)``, ``exit_initialization()``, ``terminate()``,
``release(reuse)``, ``close()``, ``output_groups(outputs, fed)`` and
``exchange(current, slots, groups, inputs, clock, h)``, whose ``write()``,
``step()`` and ``read()`` are one communication step (an exchange may also
have ``cycle()``, the three at once, which a Gauss-Seidel step then calls).
"""
import time

import numpy as np

from cosim import progress, validate
from quadpayload_util import interrupt
from quadpayload_util.errors import ConfigurationError, CosimError, LoadError  # noqa: F401  (part of the master's API)
from cosim.results import Result  # noqa: F401  (part of the master's API)

ALGORITHMS = ("gauss-seidel", "jacobi")
_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
#: the progress bar of a run moves once per this many communication steps
#: (under a tenth of a second of a run's wall time) and shows once a run has lasted
#: PROGRESS_DELAY seconds (a shorter run never imports tqdm: cosim/progress.py)
PROGRESS_STEPS = 1000
PROGRESS_DELAY = 3.0


def number_of_steps(start_time, stop_time, step_size):
    """How many communication steps run from ``start_time`` to ``stop_time``.

    Raises
    ------
    ConfigurationError
        If the times do not make a whole number of steps of ``step_size``.
    """
    try:
        return validate.number_of_steps(start_time, stop_time, step_size)
    except ValueError as error:
        raise ConfigurationError(str(error)) from None


def _allocate(rows, columns):
    """The result array, NaN-filled; ConfigurationError, with the size, if
    it would not fit in memory (checked before any instance is loaded)."""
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


def _fmu_backend():
    # imported here: the pure back-end runs where fmpy is not even installed
    from cosim.loading import FMUS

    return FMUS


class Master:
    """Fixed-step master over named instances.

    Parameters
    ----------
    fmus : dict
        Instance name -> FMU file.
    connections : sequence of (str, str)
        ``(source output, target input)``, each as ``"instance.variable"``.
    order : sequence of str, optional
        The stepping order, each instance once (default: that of ``fmus``).
    step_size : float
        The communication step, seconds.
    algorithm : {"gauss-seidel", "jacobi"}
        Gauss-Seidel: each instance steps with the outputs of the ones before
        it in ``order``; Jacobi: every instance with the outputs of the
        previous communication point.
    reuse_instances : bool
        Keep each instance after a run that ended well and start the next
        run with fmi2Reset instead of instantiating again (the results are
        the same: tests/cosim/test_instances.py; call :meth:`close` when done).
    backend : object, optional
        What runs the instances (default: the FMUs through fmpy,
        :class:`cosim.loading.FMUBackend`; the pure components:
        :class:`cosim.runner.ComponentBackend`).

    Raises
    ------
    ConfigurationError
        An unknown algorithm, a step size that is not positive, an order
        that does not name each instance once, or connections that do not
        fit the instances' ports.
    """

    def __init__(self, fmus, connections, order=None, step_size=0.01, algorithm="gauss-seidel",
                 reuse_instances=False, backend=None):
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
        self.backend = _fmu_backend() if backend is None else backend
        self.components = self.backend.instances(fmus)
        self.connections = [tuple(c) for c in connections]
        self.check_connections()
        self.messages = []

    # -- checks done before anything runs ------------------------------------------
    def _tables(self):
        return ({name: c.variables for name, c in self.components.items()},
                {name: c.path for name, c in self.components.items()})

    def check_connections(self):
        """Raise ConfigurationError, naming each misfit, unless every connection fits the instances' ports."""
        problems = validate.connection_problems(*self._tables(), self.connections)
        if problems:
            raise ConfigurationError(f"the {self.backend.noun} do not fit the system's connections:\n  "
                                     + "\n  ".join(problems))

    def check_parameters(self, parameters):
        """Raise ConfigurationError, naming each, unless every parameter names a settable variable."""
        problems = validate.parameter_problems(*self._tables(), parameters)
        if problems:
            raise ConfigurationError("cannot set:\n  " + "\n  ".join(problems))

    # -- the run --------------------------------------------------------------------
    def _log(self, _env, instance, status, _category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        who = instance.decode("utf-8", "replace") if isinstance(instance, bytes) else str(instance)
        self.messages.append((who, int(status), text))

    def run(self, stop_time, parameters=None, start_time=0.0, record=None, timings=None, observe=None):
        """Run from ``start_time`` to ``stop_time``.

        Parameters
        ----------
        stop_time : float
            Where the run ends, seconds (a whole number of steps from ``start_time``).
        parameters : dict, optional
            ``{instance: {name: value}}``, set in initialization.
        start_time : float
            Where the run starts, seconds.
        record : list of str, optional
            The recorded outputs as ``instance.variable`` (default: every
            output of every instance).  Outputs neither recorded nor
            connected are then not read at all.
        timings : dict, optional
            Receives the seconds spent in each instance's ``write``, ``step``
            and ``read`` of the communication steps, as ``"<instance>.<op>"``
            (each timed call adds a timer of its own, some 0.1 us).
        observe : callable, optional
            ``observe(k)``, called after each communication step ``k``
            (what no port shows: :class:`cosim.runner.Runner` passes the
            component objects).

        Returns
        -------
        Result
            ``time`` and the recorded outputs at every communication point
            completed; ``error`` says why an instance failed (None if none did).

        Raises
        ------
        ConfigurationError
            Unknown parameters or recorded names, times that do not make
            whole steps, or results too large for the memory: before
            anything is loaded.
        quadpayload_util.interrupt.Interrupted
            Ctrl-C: at the next communication point, carrying the Result
            of the rows completed.
        """
        parameters = parameters or {}
        self.check_parameters(parameters)
        n_steps = number_of_steps(start_time, stop_time, self.step_size)
        self.messages = []
        wall_start = time.perf_counter()
        plan = _RunLayout(self, record)
        data = _allocate(n_steps + 1, len(plan.columns))
        #: where the run is, for the message if an instance fails: phase, instance, t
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
                    clock = self.backend.clock(start_time)  # the t_k every instance's step of a step gets
                    exchanges = {name: plan.exchange(name, clock) for name in self.order}
                    record_row = self.backend.recorder(data, plan.current, plan.keep)
                    where.phase = "initialization"
                    initialize = (self._initialize_jacobi if self.algorithm == "jacobi"
                                  else self._initialize_gauss_seidel)
                    initialize(parameters, start_time, stop_time, exchanges, plan, where)
                    data[:, 0] = start_time + np.arange(n_steps + 1) * self.step_size
                    record_row(0)
                    rows = 1
                    where.phase = "step"
                    steps = [_timed(exchanges[name], name, timings) for name in self.order]
                    if timings is None and all(hasattr(x, "cycle") for x in exchanges.values()):
                        # a back-end's own write-step-read: one call per instance and Gauss-Seidel step
                        steps = [(exchanges[name].cycle,) + steps[i] for i, name in enumerate(self.order)]
                    rows = self._step(steps, record_row, clock, start_time, n_steps, where, sigint, observe)
                    if not sigint.pending:
                        where.phase = "termination"
                        for name in self.order:
                            where.instance = name
                            self.components[name].terminate()
                        for comp in self.components.values():
                            comp.reusable = True
            except self.backend.errors as exc:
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

    def _step(self, steps, record_row, clock, start_time, n_steps, where, sigint, observe):
        """The communication steps: each instance's prebuilt ``(write, step,
        read)`` only (or ``(cycle, write, step, read)``: a Gauss-Seidel step
        then calls the cycle, the three at once).  Returns the number of rows recorded; ``where`` follows
        along; a Ctrl-C (``sigint.pending``) ends the loop at the next step."""
        h = self.step_size
        where.rows = 1
        jacobi = self.algorithm == "jacobi"
        cycles = [s[0] for s in steps] if steps and len(steps[0]) == 4 else None
        steps = [s[-3:] for s in steps]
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
                        record_row(k + 1)
                        if observe is not None:
                            observe(k)
                elif cycles is not None:
                    for k in range(first, last):
                        if sigint.pending:
                            break
                        where.t = clock.value = start_time + k * h
                        for cycle in cycles:
                            cycle()
                        where.rows = k + 2
                        record_row(k + 1)
                        if observe is not None:
                            observe(k)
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
                        record_row(k + 1)
                        if observe is not None:
                            observe(k)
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
        """Each instance leaves initialization in turn, with the inputs from the
        ones before it (the same order as the steps)."""
        initialized = set()
        for name in self.order:
            comp = self._enter_initialization(name, parameters, start_time, stop_time, where)
            ready = [(target, source) for source, target in self.connections
                     if _split(target)[0] == name and _split(source)[0] in initialized]
            if ready:
                comp.set((_split(target)[1], plan.current[plan.slots[source]]) for target, source in ready)
            comp.exit_initialization()
            exchanges[name].read()
            initialized.add(name)

    def _initialize_jacobi(self, parameters, start_time, stop_time, exchanges, plan, where):
        """As libcosim and ecos do: all instances enter initialization mode, the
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
            self.components[name].exit_initialization()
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
        """Free every instance a run kept (``reuse_instances``)."""
        for comp in self.components.values():
            comp.close()


def _timed(exchange, name, totals, clock=time.perf_counter):
    """The ``(write, step, read)`` of one instance; with ``totals``, each one
    adding the seconds it takes to ``totals["<name>.<op>"]``."""
    if totals is None:
        return exchange.write, exchange.step, exchange.read

    def timer(function, key):
        totals[key] = 0.0

        def timed(*args):
            start = clock()
            function(*args)
            totals[key] += clock() - start
        return timed
    return tuple(timer(getattr(exchange, op), f"{name}.{op}") for op in ("write", "step", "read"))


class _Where:
    """Where a run is: what the message of a failed instance says."""

    def __init__(self):
        self.phase, self.instance, self.t, self.rows = "loading", None, 0.0, 0


class _RunLayout:
    """The layout of one run: its columns, the back-end's container of
    current values (each instance's needed outputs in consecutive slots, in
    the groups its back-end reads them by) and each instance's connected
    inputs."""

    def __init__(self, master, record):
        components, order = master.components, master.order
        columns = ["time"] + [f"{name}.{v.name}" for name in order for v in components[name].outputs]
        if record is not None:
            known = set(columns[1:])
            missing = [r for r in record if r not in known]
            if missing:
                raise ConfigurationError(f"cannot record {', '.join(missing)}: not an output of any instance")
            columns = ["time"] + list(record)
        fed = {source for source, _ in master.connections}
        needed = set(columns[1:]) | fed
        self.slots, self.layout = {}, {}
        for name in order:
            outputs = [v for v in components[name].outputs if f"{name}.{v.name}" in needed]
            self.layout[name] = components[name].output_groups(outputs, fed) if outputs else []
            for _, variables in self.layout[name]:
                for v in variables:
                    self.slots[f"{name}.{v.name}"] = len(self.slots)
        self.columns = columns
        self.current = master.backend.values(len(self.slots))
        self.keep = [self.slots[c] for c in columns[1:]]
        self.inputs = {name: [] for name in order}
        for source, target in master.connections:
            t_inst, t_var = _split(target)
            self.inputs[t_inst].append((components[t_inst].variables[t_var], self.slots[source]))
        self.components, self.h = components, master.step_size

    def exchange(self, name, clock):
        return self.components[name].exchange(self.current, self.slots, self.layout[name], self.inputs[name],
                                              clock, self.h)
