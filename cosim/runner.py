"""One runner over the pure models: any system of :mod:`cosim.system`, no FMI.

It takes the same arguments and returns the same :class:`~cosim.results.Result`
as :class:`cosim.master.Master`, and steps the components
(``fmus/<name>/component.py``) exactly as the master steps their FMUs: the
same initialization (Gauss-Seidel: each component leaves initialization with
the outputs of the ones before it; Jacobi: all with every output's start
value), the same order, the inputs held over each step, the values passed as
FMI passes them (Reals as floats, Integers as ints, Booleans as bools).  So
its numbers are the FMU co-simulation's (tests/cosim/test_runner.py, to the bit),
at the cost of the models alone: ``run.py --master python``.

It runs only the project's own components: an FMU from elsewhere has no
Python class to run (swap it in with the fmpy master).
"""
import math
import operator
import struct
import time
from pathlib import Path

import numpy as np

from cosim import validate
from quadpayload_util.errors import ConfigurationError
from cosim.results import Result
from fmus.checks import ModelInputError
from fmus.component import STEP_SIZE, WARNING, check_input_values, check_parameter_values
from fmus.registry import component_class

ALGORITHMS = ("gauss-seidel", "jacobi")
_CAST = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class _Failure(Exception):
    def __init__(self, instance, when, detail):
        super().__init__(f"{instance} failed {when}: {detail}")


class Runner:
    """Fixed-step runner over named component instances (``fmus``: instance -> FMU file)."""

    def __init__(self, fmus, connections, order=None, step_size=STEP_SIZE, algorithm="gauss-seidel", classes=None):
        """``classes``: instance -> a component class to run in place of the
        FMU file's (a prototype with the same ports)."""
        if algorithm not in ALGORITHMS:
            raise ConfigurationError(f"unknown algorithm {algorithm!r}; use one of {', '.join(ALGORITHMS)}")
        if not step_size > 0:
            raise ConfigurationError(f"step size must be > 0, got {step_size!r}")
        self.step_size, self.algorithm = float(step_size), algorithm
        self.order = list(order or fmus)
        if sorted(self.order) != sorted(fmus):
            raise ConfigurationError(f"the order {self.order} must name each instance of {sorted(fmus)} once")
        self.classes, self.paths = {}, {}
        for name, fmu in fmus.items():
            if classes and name in classes:
                self.classes[name], self.paths[name] = classes[name], Path(fmu).name
                continue
            try:
                self.classes[name] = component_class(Path(fmu).stem)
            except KeyError as error:
                raise ConfigurationError(f"{name}: the python master runs the project's components only: "
                                         f"{error.args[0]}; run this one with --master fmpy") from None
            self.paths[name] = Path(fmu).name
        self.variables = {name: {p.name: p for p in cls.PORTS} for name, cls in self.classes.items()}
        #: instance -> ((column, port, FMI's conversion), ...) of its outputs
        self._outputs = {name: tuple((f"{name}.{p.name}", p.name, _CAST[p.type]) for p in cls.ports("output"))
                         for name, cls in self.classes.items()}
        self.connections = [tuple(c) for c in connections]
        problems = validate.connection_problems(self.variables, self.paths, self.connections)
        if problems:
            raise ConfigurationError("the components do not fit the system's connections:\n  " + "\n  ".join(problems))

    def run(self, stop_time, parameters=None, start_time=0.0, record=None, observe=None, before=None):
        """Run from ``start_time`` to ``stop_time``; always returns a Result.
        ``observe(k, models)``, if given, is called after each step ``k``
        with the component objects by instance (what no port shows: the
        plant's smallest tension within the step, say).  ``before(name,
        models, values)``, if given, is called before each instance starts
        and steps, with the latest output values by ``instance.port`` (to feed
        a component what no port carries: a reference's true disturbance)."""
        parameters = parameters or {}
        problems = validate.parameter_problems(self.variables, self.paths, parameters)
        if problems:
            raise ConfigurationError("cannot set:\n  " + "\n  ".join(problems))
        try:
            n_steps = validate.number_of_steps(start_time, stop_time, self.step_size)
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        columns = ["time"] + [f"{name}.{p.name}" for name in self.order for p in self.classes[name].ports("output")]
        if record is not None:
            missing = [r for r in record if r not in set(columns[1:])]
            if missing:
                raise ConfigurationError(f"cannot record {', '.join(missing)}: not an output of any instance")
            columns = ["time"] + list(record)
        # The fmpy master's check (cosim/master.py, _allocate): the results
        # are one array allocated up front, so a run too long for the memory
        # is refused with its size before anything runs.
        problem = validate.result_size_problem(n_steps + 1, len(columns))
        if problem is None:
            try:
                data = np.full((n_steps + 1, len(columns)), np.nan)
            except MemoryError:
                problem = (f"the results of {n_steps + 1} x {len(columns)} values "
                           f"({8 * (n_steps + 1) * len(columns) / 2**30:.4g} GiB) do not fit in memory")
        if problem is not None:
            raise ConfigurationError(problem)
        wall_start = time.perf_counter()
        self.messages, current = [], {}
        data[:, 0] = start_time + np.arange(n_steps + 1) * self.step_size
        rows, error = 0, None
        wires = {name: [(validate.split_port(t)[1], s) for s, t in self.connections if t.startswith(name + ".")]
                 for name in self.order}
        try:
            self._before = before
            models, inputs = self._initialize(parameters, start_time, current, wires)
            data[0, 1:] = [current[c] for c in columns[1:]]
            rows = 1
            h, jacobi = self.step_size, self.algorithm == "jacobi"
            progress = [rows]  # the rows written, kept up to date for a failure or Ctrl-C
            try:
                if before is None:
                    self._compiled(models, inputs, wires, columns[1:], jacobi, observe is not None)(
                        n_steps, start_time, h, data, current, models, observe, progress)
                else:
                    self._hooked_loop(models, inputs, wires, columns[1:], jacobi, n_steps, start_time, h, data,
                                      current, observe, before, progress)
            finally:
                rows = progress[0]
        except _Failure as failure:
            error = str(failure)
        except KeyboardInterrupt:
            # No FMU to protect here: Ctrl-C stops the run where it is, with
            # every completed communication point (quadpayload_util/interrupt.py).
            from quadpayload_util.interrupt import Interrupted

            raise Interrupted(Result(columns, data[:rows], None, time.perf_counter() - wall_start,
                                     self.messages)) from None
        return Result(columns, data[:rows], error, time.perf_counter() - wall_start, self.messages)

    def _hooked_loop(self, models, inputs, wires, keys, jacobi, n_steps, start_time, h, data, current, observe,
                     before, progress):
        """The loop with a ``before`` hook (which sees every value by
        ``instance.port`` before each instance steps): values in one dict."""
        plan = [(name, models[name], inputs[name], wires[name], self._outputs[name],
                 self.classes[name].ports("real input names")) for name in self.order]
        row = (operator.itemgetter(*keys) if len(keys) > 1 else
               (lambda values: (values[keys[0]],)) if keys else (lambda values: ()))  # record=[]: the time alone
        isfinite = math.isfinite
        for k in range(n_steps):
            t = start_time + k * h
            if jacobi:
                snapshot = dict(current)
                for _, _, ins, wire, _, _ in plan:
                    for port, source in wire:
                        ins[port] = snapshot[source]
            for name, model, ins, wire, outs, reals in plan:
                if not jacobi:
                    for port, source in wire:
                        ins[port] = current[source]
                before(name, models, current)
                try:
                    for port in reals:
                        if not isfinite(ins[port]):
                            check_input_values(self.classes[name], ins, t)  # raises, naming the input
                    outputs = model.step(t, h, dict(ins))
                except ModelInputError as failure:
                    self._step_failed(name, t, failure)
                finally:
                    if "_messages" in model.__dict__:
                        self._collect(name, model)
                for key, port, cast in outs:
                    current[key] = cast(outputs[port])
            data[k + 1, 1:] = row(current)
            progress[0] = k + 2
            if observe is not None:
                observe(k, models)

    def _compiled(self, models, inputs, wires, keys, jacobi, observing):
        """The loop over the communication steps, generated for this system:
        every output a local variable, every instance's inputs a dict literal
        of them, its step a bound method.  The runner's cost per step is then
        little more than the components' own (a loop over tables of ports
        cost as much as the plant); the numbers are those of
        :meth:`_hooked_loop`, which does the same in dicts.

        Measured in instructions per step (callgrind) the loop's own work was
        mostly three things, each done here the cheaper way: reading the
        outputs one subscript at a time (one ``itemgetter`` call instead),
        casting every output (a Real only where it feeds an input: the
        recorded row is packed as C doubles, which converts a Real as FMI
        does; Integers and Booleans always), and assigning the row through
        numpy's sequence path (``struct.pack_into`` into the array's buffer,
        a quarter of the cost)."""
        variables = {key: f"v{j}" for j, key in enumerate(k for name in self.order for k, _, _ in self._outputs[name])}
        fed = {source for name in self.order for _, source in wires[name]}
        env = {"isfinite": math.isfinite, "ModelInputError": ModelInputError, "check": check_input_values,
               "failed": self._step_failed, "collect": self._collect, "pack": struct.Struct(f"{len(keys)}d").pack_into}
        body = []
        for i, name in enumerate(self.order):
            cls, wired = self.classes[name], dict(wires[name])
            env[f"step{i}"], env[f"d{i}"], env[f"cls{i}"], env[f"model{i}"] = (
                models[name].step, models[name].__dict__, cls, models[name])
            entries = []
            for j, port in enumerate(cls.ports("input")):
                if port.name in wired:
                    entries.append((port, variables[wired[port.name]]))
                else:  # not connected: its start or given value, held
                    env[f"c{i}_{j}"] = inputs[name][port.name]
                    entries.append((port, f"c{i}_{j}"))
            literal = "{" + ", ".join(f"{p.name!r}: {value}" for p, value in entries) + "}"
            # One call for all Real inputs: a sum of finite floats is finite
            # unless it overflows, and then check() looks at each one.
            reals = [value for p, value in entries if p.type == "Real"]
            finite = f"isfinite({' + '.join(reals)})" if reals else "True"
            outs = self._outputs[name]
            if outs:
                env[f"get{i}"] = operator.itemgetter(*(port for _, port, _ in outs))
            names = [variables[key] for key, _, _ in outs]
            outputs = ([f"{', '.join(names)}, = get{i}(o)" if len(outs) > 1 else f"{names[0]} = get{i}(o)"]
                       if outs else [])
            outputs += [f"{variables[key]} = {cast.__name__}({variables[key]})" for key, _, cast in outs
                        if key in fed or cast is not float]
            body.append((i, name, literal, finite, outputs))
        lines = ["def loop(n_steps, start_time, h, data, current, models, observe, progress):"]
        lines += [f"    {name} = env[{name!r}]" for name in env]
        lines += [f"    {variable} = current[{key!r}]" for key, variable in variables.items()]
        lines += ["    buffer = memoryview(data).cast('B')", f"    row_bytes = {8 * (len(keys) + 1)}",
                  "    try:", "        for k in range(n_steps):", "            t = start_time + k * h"]
        if jacobi:  # every input from the previous communication point
            lines += [f"            in{i} = {literal}" for i, _, literal, _, _ in body]
        for i, name, literal, finite, outputs in body:
            lines += [f"            ins = {'in' + str(i) if jacobi else literal}",
                      "            try:",
                      f"                if not {finite}:",
                      f"                    check(cls{i}, ins, t)  # raises, naming the input",
                      f"                o = step{i}(t, h, ins)",
                      "            except ModelInputError as failure:",
                      f"                failed({name!r}, t, failure)",
                      "            finally:",
                      f"                if '_messages' in d{i}:",
                      f"                    collect({name!r}, model{i})"]
            lines += [f"            {line}" for line in outputs]
        row = ", ".join(variables[key] for key in keys)
        lines += [f"            pack(buffer, (k + 1) * row_bytes + 8, {row})", "            progress[0] = k + 2"]
        if observing:
            lines += ["            observe(k, models)"]
        lines += ["    finally:", "        buffer.release()"]
        namespace = {"env": env}
        exec(compile("\n".join(lines) + "\n", "<cosim.runner loop>", "exec"), namespace)  # our own template
        return namespace["loop"]

    # -- the parts of a run --------------------------------------------------------------
    def _initialize(self, parameters, t0, current, wires):
        models, inputs = {}, {}
        for name in self.order:
            cls = self.classes[name]
            given = parameters.get(name, {})
            inputs[name] = {p.name: _CAST[p.type](given.get(p.name, p.start)) for p in cls.ports("input")}
            if self.algorithm == "jacobi":  # outputs as read in initialization mode: their start values
                for p in cls.ports("output"):
                    current[f"{name}.{p.name}"] = _CAST[p.type](p.start)
        if self.algorithm == "jacobi":
            snapshot = dict(current)
            for name in self.order:
                self._write(name, inputs[name], wires[name], snapshot)
        for name in self.order:
            cls = self.classes[name]
            given = parameters.get(name, {})
            values = {p.name: _CAST[p.type](given.get(p.name, p.start)) for p in cls.ports("parameter")}
            if self.algorithm != "jacobi":  # the inputs from the components initialized before this one
                self._write(name, inputs[name], [(port, s) for port, s in wires[name] if s in current], current)
            try:
                check_parameter_values(cls, values)
            except ModelInputError as error:
                self._fail(name, "during initialization", str(error))
            try:
                models[name] = model = cls(**values)
                if self._before is not None:
                    self._before(name, models, current)
                outputs = model.start(t0, dict(inputs[name]))
            except ModelInputError as error:
                self._fail(name, "during initialization", f"invalid parameter or initial value: {error}")
            finally:
                self._collect(name, models.get(name))
            self._read(name, outputs, current)
        return models, inputs

    def _write(self, name, inputs, wires, values):
        for port, source in wires:
            inputs[port] = values[source]

    def _read(self, name, outputs, current):
        for key, port, cast in self._outputs[name]:
            current[key] = cast(outputs[port])

    def _collect(self, name, model):
        if model is not None:
            self.messages += [f"{name}: {'warning' if level == WARNING else 'ok'}: {text}"
                              for level, text in model.messages()]

    def _step_failed(self, name, t, failure):
        text = str(failure)  # an input's message already says where the step starts
        if text.startswith("input "):
            name, text = validate.non_finite_source(name, text, self.connections)  # blame the value's maker
        else:
            text = f"{text} (step from t = {t:.6g} s)"
        self._fail(name, f"at t = {t:.6g} s", text)

    def _fail(self, name, when, detail):
        self.messages.append(f"{name}: error: {detail}")
        raise _Failure(name, when, detail)
