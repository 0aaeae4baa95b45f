"""The master's hot path: one instance's part of a communication step as
prebuilt ctypes calls (fmi2Set*, fmi2DoStep, fmi2Get*, or FMI 3.0's
fmi3Set*, fmi3DoStep, fmi3Get*).

fmpy's convenience methods build new ctypes arrays and lists on every call;
these are built once per run and called with ctypes objects only, checking
each status as fmpy does.  A step thus costs little more than the FMUs' own
calls (benchmarks/README.md).
"""
import ctypes

import numpy as np
from fmpy.fmi1 import FMICallException

#: FMI 2.0's C types (fmi2TypesPlatform.h)
_VR, _REAL, _INT = ctypes.c_uint, ctypes.c_double, ctypes.c_int
_WARNING = 1  # fmi2Warning, fmi3Warning: a call that returns more has failed (fmpy's rule too)


class _Api:
    """How one FMI version's calls are named and typed: kind -> (the
    function's type suffix, the C type of its values)."""

    def __init__(self, prefix, kinds, extent, boolean_dtype):
        self.prefix, self.kinds, self.extent, self.boolean_dtype = prefix, kinds, extent, boolean_dtype

    def function(self, verb, kind):
        return f"{self.prefix}{verb}{self.kinds[kind][0]}"


#: FMI 2.0: fmi2Boolean is an int.  FMI 3.0: Float64, Int32, and fmi3Boolean
#: is C's bool; every getter and setter also takes the number of values.
FMI2 = _Api("fmi2", {"Real": ("Real", _REAL), "Integer": ("Integer", _INT), "Boolean": ("Boolean", _INT)},
            False, np.intc)
FMI3 = _Api("fmi3", {"Real": ("Float64", _REAL), "Integer": ("Int32", ctypes.c_int32),
                     "Boolean": ("Boolean", ctypes.c_bool)}, True, np.bool_)


def _kind(fmi_type):
    """How a value crosses the C interface: Real (FMI 3.0: Float64) as
    double, Boolean as the version's Boolean, anything else as its integer
    (fmi2Integer, fmi3Int32), as fmpy's getters do."""
    if fmi_type in ("Real", "Float64", "Float32"):
        return "Real"
    return "Boolean" if fmi_type == "Boolean" else "Integer"


def by_kind(items, key=lambda v: v):
    """``items`` grouped by the kind of their variable, in the order each
    kind first appears, the order of ``items`` kept within a group."""
    groups = {}
    for item in items:
        groups.setdefault(_kind(key(item).type), []).append(item)
    return list(groups.items())


def _c_function(dll, name):
    """A foreign function of its own, without argtypes: it is only ever
    called with ctypes objects, which cross without any conversion (fmpy's
    functions convert every argument on every call)."""
    function = dll[name]  # dll[name], unlike dll.name, makes a new object
    function.restype = ctypes.c_int
    return function


def _failed(instance, function, status):
    error = FMICallException(function=function, status=status)
    error.instance = instance
    return error


class Exchange:
    """One instance's part of a communication step, built once per run.

    ``write()`` copies the instance's inputs from the master's array of
    current values into prebuilt ctypes arrays and calls fmi2Set*, ``step()``
    calls fmi2DoStep from the shared ``clock`` (t_k) over ``h``, ``read()``
    calls fmi2Get* (Real outputs land in the current-values array itself,
    through a ctypes view of it).  Nothing is allocated but the temporaries
    of a numpy copy and the status integer, nothing is looked up by name,
    nothing is logged.  A call that returns more than fmi2Warning raises
    fmpy's FMICallException, as fmpy's own methods do, naming the instance.
    """

    def __init__(self, name, slave, current, slots, outputs, inputs, clock, h, api=FMI2):
        self.name = name
        component = ctypes.c_void_p(slave.component)
        self._reads, self._writes = [], []
        for kind, variables in outputs:
            n = len(variables)
            vrs = (_VR * n)(*(v.valueReference for v in variables))
            first = slots[f"{name}.{variables[0].name}"]
            c_type = api.kinds[kind][1]
            if kind == "Real":
                values = (_REAL * n).from_buffer(current, first * current.itemsize)
                post = None
            else:
                values = (c_type * n)()
                dtype = api.boolean_dtype if kind == "Boolean" else np.dtype(c_type)
                post = _int_copier(np.frombuffer(values, dtype=dtype), current[first:first + n])
            function = api.function("Get", kind)
            args = (component, vrs, ctypes.c_size_t(n), values) + ((ctypes.c_size_t(n),) if api.extent else ())
            self._reads.append((_c_function(slave.dll, function), args, function, post))
        for kind, connected in inputs:
            n = len(connected)
            vrs = (_VR * n)(*(v.valueReference for v, _ in connected))
            sources = np.array([slot for _, slot in connected], dtype=np.intp)
            values = (api.kinds[kind][1] * n)()
            fill = _filler(kind, values, sources, api.boolean_dtype)
            function = api.function("Set", kind)
            args = (component, vrs, ctypes.c_size_t(n), values) + ((ctypes.c_size_t(n),) if api.extent else ())
            self._writes.append((_c_function(slave.dll, function), args, function, fill))
        if api is FMI3:
            # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime: none
            # of them can be set by an FMU without event mode and early return
            self._flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
            self._do_step = (_c_function(slave.dll, "fmi3DoStep"),
                             (component, clock, ctypes.c_double(h), ctypes.c_bool(True),
                              *(ctypes.byref(flag) for flag in self._flags)))
        else:
            self._do_step = (_c_function(slave.dll, "fmi2DoStep"),
                             (component, clock, ctypes.c_double(h), ctypes.c_int(1)))  # noSetFMUStatePriorToCurrentPoint
        self._do_step_name = f"{api.prefix}DoStep"
        self.read, self.write, self.step = self._make_read(), self._make_write(current), self._make_step()

    def _make_read(self):
        name, calls = self.name, tuple(self._reads)

        def read():
            for function, args, function_name, post in calls:
                status = function(*args)
                if status > _WARNING:
                    raise _failed(name, function_name, status)
                if post is not None:
                    post()
        return read

    def _make_write(self, current):
        name, calls = self.name, tuple(self._writes)

        def write(source=current):
            for function, args, function_name, fill in calls:
                fill(source)
                status = function(*args)
                if status > _WARNING:
                    raise _failed(name, function_name, status)
        return write

    def _make_step(self):
        name, (function, args), function_name = self.name, self._do_step, self._do_step_name

        def step():
            status = function(*args)
            if status > _WARNING:
                raise _failed(name, function_name, status)
        return step


def _int_copier(values, target):
    """After fmi2GetInteger/fmi2GetBoolean (fmi3GetInt32/fmi3GetBoolean): the
    ints or bools into the float array."""
    def post():
        target[:] = values
    return post


def _filler(kind, values, sources, boolean_dtype=np.intc):
    """Before fmi2Set*/fmi3Set*: the connected current values into the call's
    array, converted as fmpy's setters convert them (float, bool, int)."""
    if kind == "Real":
        view = np.frombuffer(values)

        def fill(source):
            view[:] = source[sources]
    elif kind == "Boolean":
        view = np.frombuffer(values, dtype=boolean_dtype)

        def fill(source):
            view[:] = source[sources] != 0.0  # bool(x): NaN is true
    else:
        pairs = tuple(enumerate(sources.tolist()))

        def fill(source):
            for i, j in pairs:
                values[i] = int(source[j])  # int(): truncates, refuses NaN and inf
    return fill
