"""The master's back-end of the pure components: any system of
:mod:`cosim.system` over the models, no FMI.

:class:`Runner` is :class:`cosim.master.Master` over this back-end: the same
arguments, the same checks, initialization, stepping, recording, failure
messages and Ctrl-C (written once, in cosim/master.py), and the same
:class:`~cosim.results.Result`.  Each instance is a component
(``fmus/<name>/component.py``) stepped as its FMU's adapter steps it: the
inputs held over each step, the values passed as FMI passes them (Reals as
floats, Integers as ints, Booleans as bools), the FMU's messages on a
failure.  So its numbers are the FMU co-simulation's (tests/cosim/test_runner.py,
to the bit), at the cost of the models alone: ``run.py --master python``.

It runs only the project's own components: an FMU from elsewhere has no
Python class to run (swap it in with the fmpy master).
"""
import math
import operator
import struct
from pathlib import Path

from quadpayload_util.errors import ConfigurationError, CosimError
from cosim.master import Master
from fmus.checks import ModelInputError
from fmus.component import STEP_SIZE, WARNING, check_input_values, check_parameter_values
from fmus.registry import component_class

#: how FMI passes a value of each type
_CAST = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
_ERROR = 3  # the status of a failed call, as an FMU logs it (fmi2Error)


class ComponentFailure(CosimError):
    """A component refused a parameter, an initial value or an input; its
    message is logged, as an FMU logs it."""

    def __init__(self, instance, detail):
        super().__init__(detail)
        self.instance = instance


class _Clock:
    """t_k, shared by every instance's step of a communication step."""
    __slots__ = ("value",)

    def __init__(self, value):
        self.value = value


def _getter(indices):
    """``get(values) -> tuple`` of the values at ``indices``, in one call
    (``operator.itemgetter`` returns a bare value for one index)."""
    if len(indices) > 1:
        return operator.itemgetter(*indices)
    if indices:
        index = indices[0]
        return lambda values: (values[index],)
    return lambda values: ()


class ComponentBackend:
    """The pure components as the master's instances.

    Parameters
    ----------
    classes : dict, optional
        Instance -> a component class to run in place of the FMU file's
        (a prototype with the same ports, or more).
    """
    noun = "components"
    errors = (ComponentFailure,)

    def __init__(self, classes=None):
        self.classes = dict(classes or {})

    def instances(self, fmus):
        instances = {}
        for name, fmu in fmus.items():
            cls = self.classes.get(name)
            if cls is None:
                try:
                    cls = component_class(Path(fmu).stem)
                except KeyError as error:
                    raise ConfigurationError(f"{name}: the python master runs the project's components only: "
                                             f"{error.args[0]}; run this one with --master fmpy") from None
            instances[name] = ComponentInstance(name, cls, Path(fmu).name)
        return instances

    def values(self, size):
        # a list: its items are the Python values the components return and take
        return [0.0] * size

    def clock(self, start_time):
        return _Clock(start_time)

    def recorder(self, data, current, keep):
        """``record(row)``: the recorded current values packed as C doubles
        into ``data[row, 1:]`` (the conversion FMI makes of a Real; a quarter
        of the cost of numpy's assignment from a sequence)."""
        pack = struct.Struct(f"{len(keep)}d").pack_into
        buffer, width = memoryview(data).cast("B"), 8 * data.shape[1]
        if list(keep) == list(range(len(current))):  # every output recorded: the values are the row
            def record(row):
                pack(buffer, row * width + 8, *current)
        else:
            get = _getter(keep)

            def record(row):
                pack(buffer, row * width + 8, *get(current))
        return record


class ComponentInstance:
    """One instance of a component class, with the life of an FMU instance:
    parameters and inputs set in initialization, built and started on
    leaving it, then stepped."""

    def __init__(self, name, cls, path):
        self.name, self.cls, self.path = name, cls, path
        self.variables = {p.name: p for p in cls.PORTS}
        self.outputs = list(cls.ports("output"))
        self.model, self.reusable, self._exchange, self._log, self._fed = None, False, None, None, set()

    # -- the instance's life ---------------------------------------------------------------
    def load(self, log):
        self._log, self.model = log, None

    def enter_initialization(self, start_time, stop_time):
        self._start_time, self._given = start_time, {}

    def set(self, names_values):
        self._given.update(names_values)

    def exit_initialization(self):
        """Build the model from its parameters and start it with its inputs
        (their start values, or those set or connected in initialization)."""
        cls, given = self.cls, self._given
        inputs = {p.name: _CAST[p.type](given.get(p.name, p.start)) for p in cls.ports("input")}
        values = {p.name: _CAST[p.type](given.get(p.name, p.start)) for p in cls.ports("parameter")}
        self.model = None
        try:
            check_parameter_values(cls, values)
        except ModelInputError as error:
            self._fail(str(error))
        try:
            self.model = cls(**values)
            outputs = self.model.start(self._start_time, dict(inputs))
        except ModelInputError as error:
            self._fail(f"invalid parameter or initial value: {error}")
        finally:
            self.collect()
        self._exchange.started(self.model, inputs, outputs)

    def terminate(self):
        pass

    def release(self, reuse):
        self.model = None

    def close(self):
        self.model = None

    # -- messages and failures -----------------------------------------------------------------
    def collect(self):
        """Pass on the messages the model noted, as its FMU logs them."""
        if self.model is not None:
            for level, text in self.model.messages():
                self._log(None, self.name, 1 if level == WARNING else 0, None, text)

    def step_failed(self, t, failure):
        text = str(failure)  # an input's message already says where the step starts
        if not text.startswith("input "):
            text = f"{text} (step from t = {t:.6g} s)"
        self._fail(text)

    def _fail(self, detail):
        self._log(None, self.name, _ERROR, None, detail)
        raise ComponentFailure(self.name, detail)

    # -- the communication steps -------------------------------------------------------------
    def output_groups(self, outputs, fed=()):
        """One group in the ports' order: with every output recorded, the
        current values are then the recorded row itself.  ``fed``: the
        outputs an input receives (which are converted as FMI converts them)."""
        self._fed = {key.partition(".")[2] for key in fed if key.partition(".")[0] == self.name}
        return [("outputs", outputs)]

    def exchange(self, current, slots, groups, inputs, clock, h):
        self._exchange = _ComponentStep(self, current, slots, groups, inputs, clock, h)
        return self._exchange


#: ``get(values)`` of no values: an empty list, in one C call
_NONE = operator.itemgetter(slice(0, 0))


def _small_inputs(names, casts, held, whole):
    """``make(values) -> dict`` of a step's inputs for at most two connected
    inputs (``names``, each converted by its ``casts``) over the ``held``
    ones, as a dict display; None for more.  At this size ``dict(zip(...))``
    costs about twice as much, mostly its fixed cost; the dict is the
    same, its keys in the same order (the held dict's, every input's)."""
    if len(names) > 2:
        return None
    if not names:
        return (lambda values: {}) if whole else (lambda values: held.copy())
    if len(names) == 1:
        (k0,), (c0,) = names, casts
        if whole:
            return lambda values: {k0: c0(values[0])}
        return lambda values: {**held, k0: c0(values[0])}
    (k0, k1), (c0, c1) = names, casts
    if whole:
        return lambda values: {k0: c0(values[0]), k1: c1(values[1])}
    return lambda values: {**held, k0: c0(values[0]), k1: c1(values[1])}


def _zip_getter(keys):
    """``get(values)``, the values at ``keys``, for ``zip`` and ``map``
    (which stop at their shortest argument): one C call, even for a single
    key (asked for twice: ``itemgetter`` returns a bare value for one)."""
    if not keys:
        return _NONE
    return operator.itemgetter(*keys) if len(keys) > 1 else operator.itemgetter(keys[0], keys[0])


class _ComponentStep:
    """One component's part of a communication step: ``write()`` takes its
    connected inputs from the current values (beside the held ones),
    ``step()`` steps the model from t_k (``clock``) over ``h``, ``read()``
    puts the outputs the run needs into the current values, each converted
    as FMI converts it; ``cycle()`` does all three in one call.  Before the
    model starts, ``write`` sets the inputs as initialization sets them and
    ``read`` gives the outputs' start values (what an FMU in initialization
    mode reports)."""

    def __init__(self, instance, current, slots, groups, inputs, clock, h):
        self.instance, self.current, self.clock, self.h, self._slots = instance, current, clock, h, slots
        # in the ports' order: a step's inputs are ordered as the component declares them
        order = {p.name: i for i, p in enumerate(instance.cls.ports("input"))}
        inputs = sorted(inputs, key=lambda item: order[item[0].name])
        self._names = tuple(port.name for port, _ in inputs)
        self._connected = _zip_getter(tuple(slot for _, slot in inputs))
        outputs = groups[0][1] if groups else []
        first = slots[f"{instance.name}.{outputs[0].name}"] if outputs else 0
        self._span = (first, first + len(outputs))
        self._get = _zip_getter(tuple(p.name for p in outputs)) if outputs else iter
        self._casts = tuple(_CAST[p.type] for p in outputs)
        starts = {p.name: p.start for p in instance.outputs}
        self.read = lambda: self._put(starts)

    def _put(self, outputs):
        a, b = self._span
        self.current[a:b] = map(operator.call, self._casts, self._get(outputs))

    def write(self, source=None):
        """In initialization: the connected values set as inputs."""
        source = self.current if source is None else source
        self.instance._given.update(zip(self._names, self._connected(source)))

    def step(self):
        raise CosimError(f"{self.instance.name}: stepped before initialization")

    def started(self, model, inputs, outputs):
        """After the model's start: the steps' own ``write``, ``step``,
        ``read`` and ``cycle``."""
        instance, cls, put = self.instance, self.instance.cls, self._put
        names, connected, current, clock, h = self._names, self._connected, self.current, self.clock, self.h
        (a, b), get, casts, call = self._span, self._get, self._casts, operator.call
        # FMI's conversions, each where it costs least: an Integer or Boolean
        # output is converted once, where it is read (the record and every
        # input see the converted value); a Real as an input takes it (one
        # map over the connected values), and a Real only recorded by being
        # packed as a C double.
        ports = [p for p in instance.outputs if f"{instance.name}.{p.name}" in self._slots]
        fix = tuple((a + i, _CAST[p.type]) for i, p in enumerate(ports) if p.type != "Real")
        if not ports:
            mode = "none"
        elif len(ports) == 1 or 2 * len(fix) > len(ports):
            mode = "all"  # (one output: its getter gives it twice, and only map with two iterables stops at one)
        elif fix:
            mode = "some"
        else:
            mode = "raw"
        by_name = {p.name: p for p in cls.ports("input")}
        in_casts = tuple(_CAST[by_name[name].type] for name in names)
        all_real = all(c is float for c in in_casts)
        held = dict(inputs)  # the inputs nothing connects keep their values
        whole = len(names) == len(held)  # every input connected: the dict is made of them alone
        model_step, own, isfinite, check = model.step, model.__dict__, math.isfinite, check_input_values
        # One check for all Real inputs a step: a sum of finite numbers is
        # finite unless it overflows, and then check_input_values looks at
        # each one.  The held inputs are checked once, here; the connected
        # ones each step (their Integers and Booleans in the sum do no harm).
        reals = set(cls.ports("real input names"))
        held_ok = isfinite(sum(v for name, v in held.items() if name in reals and name not in names))
        numeric = all(p.type in ("Real", "Integer", "Boolean") for p in cls.ports("input"))
        last = [held, outputs]  # the inputs written, the outputs of the last step

        def write(source=current):
            ins = held.copy()
            ins.update(zip(names, map(call, in_casts, connected(source))))
            last[0] = ins

        def step():
            t, ins = clock.value, last[0]
            try:
                check(cls, ins, t)  # raises, naming a non-finite Real input
                last[1] = model_step(t, h, ins)
            except ModelInputError as failure:
                instance.step_failed(t, failure)
            finally:
                if "_messages" in own:
                    instance.collect()

        def read():
            put(last[1])

        small = _small_inputs(names, in_casts, held, whole)

        def cycle():
            values = connected(current)
            if small is not None:
                ins = small(values)
            elif whole:
                ins = (dict(zip(names, map(float, values))) if all_real
                       else dict(zip(names, map(call, in_casts, values))))
            else:
                ins = held.copy()
                ins.update(zip(names, map(float, values)) if all_real else zip(names, map(call, in_casts, values)))
            t = clock.value
            try:
                if not (held_ok and isfinite(sum(values))):
                    check(cls, ins, t)  # raises, naming the input
                o = model_step(t, h, ins)
            except ModelInputError as failure:
                instance.step_failed(t, failure)
            finally:
                if "_messages" in own:
                    instance.collect()
            if mode == "raw":
                current[a:b] = get(o)
            elif mode == "some":
                current[a:b] = get(o)
                for i, cast in fix:
                    current[i] = cast(current[i])
            elif mode == "all":
                current[a:b] = map(call, casts, get(o))
        self.write, self.step, self.read = write, step, read
        if numeric:  # (a String input would not sum)
            self.cycle = cycle


class Runner(Master):
    """:class:`cosim.master.Master` over the pure components
    (:class:`ComponentBackend`), with the master's arguments.

    Parameters
    ----------
    fmus : dict
        Instance name -> FMU file (its name says which component runs).
    connections, order, step_size, algorithm
        As :class:`cosim.master.Master`'s.
    classes : dict, optional
        Instance -> a component class to run in place of the FMU file's
        (a prototype with the same ports, or more).

    Raises
    ------
    ConfigurationError
        As the master's, and for an FMU file that is not one of the project's components.
    """

    def __init__(self, fmus, connections, order=None, step_size=STEP_SIZE, algorithm="gauss-seidel", classes=None):
        super().__init__(fmus, connections, order, step_size, algorithm, backend=ComponentBackend(classes))

    def run(self, stop_time, parameters=None, start_time=0.0, record=None, timings=None, observe=None):
        """:meth:`cosim.master.Master.run`; ``observe(k, models)``, if given, is
        called after each step ``k`` with the component objects by instance
        (what no port shows: the plant's smallest tension within the step, say)."""
        if observe is not None:
            models, view = self.components, observe

            def observe(k):
                view(k, {name: instance.model for name, instance in models.items()})
        return super().run(stop_time, parameters, start_time, record, timings, observe)
