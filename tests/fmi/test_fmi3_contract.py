"""The FMI 3.0 contract every FMI 3.0 FMU of the build keeps, whatever the
host does (fmus/native/contract3.c), checked against a table of the
standard's co-simulation state machine written here from the standard.

The table is FMI 3.0.2, section 4.3 (the co-simulation state machine: which
function may be called in which state), restricted to the states an FMU
without event mode, early return, clocks or structural parameters can be
in: instantiated, initialization mode, step mode, terminated, and the error
state ("fmi3Error: ... only fmi3Get{VariableType} for debugging,
fmi3GetFMUState/fmi3SetFMUState and their relatives, fmi3Reset and
fmi3FreeInstance").  Event mode is entered only by an importer that
instantiated with eventModeUsed, configuration and reconfiguration mode only
by one that sets structural parameters, intermediate update mode only from
an intermediate-update callback: none is reachable, so the functions that
are allowed only there (fmi3EnterStepMode, fmi3ExitConfigurationMode,
fmi3UpdateDiscreteStates, fmi3EnterEventMode without eventModeUsed) are
allowed nowhere in this table.
"""
import ctypes
import math
import subprocess

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

from fmus import build
from helpers import (ERROR, ERROR_STATE, GCC, INITIALIZATION, INSTANTIATED, OK, TERMINATED, Predicted, RawCalls,
                     StateTable, random_calls, reference_run)

STEP_MODE = "stepMode"
STATES = (INSTANTIATED, INITIALIZATION, STEP_MODE, TERMINATED, ERROR_STATE)
_ALL = set(STATES)
_GETTERS = {INITIALIZATION, STEP_MODE, TERMINATED, ERROR_STATE}
_SETTERS = {INSTANTIATED, INITIALIZATION, STEP_MODE}

#: FMI 3.0.2, section 4.3: the states in which each function may be called.
ALLOWED = {
    "fmi3SetDebugLogging": _ALL,
    "fmi3EnterInitializationMode": {INSTANTIATED},
    "fmi3ExitInitializationMode": {INITIALIZATION},
    "fmi3EnterEventMode": set(),  # step mode, with eventModeUsed only
    "fmi3Terminate": {STEP_MODE},  # and event mode
    "fmi3Reset": _ALL,
    "fmi3GetFloat64": _GETTERS, "fmi3GetInt32": _GETTERS, "fmi3GetBoolean": _GETTERS, "fmi3GetFloat32": _GETTERS,
    "fmi3SetFloat64": _SETTERS, "fmi3SetInt32": _SETTERS, "fmi3SetBoolean": _SETTERS,
    "fmi3GetFMUState": _ALL, "fmi3SetFMUState": _ALL, "fmi3FreeFMUState": _ALL,
    "fmi3SerializedFMUStateSize": _ALL, "fmi3SerializeFMUState": _ALL, "fmi3DeserializeFMUState": _ALL,
    "fmi3GetDirectionalDerivative": _GETTERS,
    "fmi3GetOutputDerivatives": {STEP_MODE, TERMINATED, ERROR_STATE},
    "fmi3EnterConfigurationMode": {INSTANTIATED, STEP_MODE},
    "fmi3ExitConfigurationMode": set(),  # configuration and reconfiguration mode only
    "fmi3EnterStepMode": set(),  # event mode only
    "fmi3UpdateDiscreteStates": set(),  # event mode only
    "fmi3DoStep": {STEP_MODE},
}

#: Allowed where the table says, but not provided: providesDirectionalDerivatives
#: is false, maxOutputDerivativeOrder is 0, there are no structural parameters
#: (configuration mode is for them), and no variable is a Float32.
NOT_PROVIDED = {"fmi3GetDirectionalDerivative", "fmi3GetOutputDerivatives", "fmi3EnterConfigurationMode",
                "fmi3GetFloat32"}
GETTERS = {"fmi3GetFloat64", "fmi3GetInt32", "fmi3GetBoolean", "fmi3GetFloat32"}

COMPONENTS = list(build.COMPONENTS)
IDENTIFIERS = {c: identifier for c, (identifier, _) in build.COMPONENTS.items()}
H = 0.01


TABLE = StateTable(ALLOWED, GETTERS, NOT_PROVIDED)


def expected_status(function, state, came_from=STEP_MODE):
    """The table's status (helpers.StateTable.status)."""
    return TABLE.status(function, state, came_from)


@pytest.fixture(scope="module")
def unzipped(fmu_dir, tmp_path_factory):
    where = tmp_path_factory.mktemp("fmi3_contract")
    fmu3_dir = fmu_dir.parent / "fmus3"
    return {c: (fmu3_dir / f"{i}.fmu", extract(str(fmu3_dir / f"{i}.fmu"), unzipdir=str(where / i)))
            for c, i in IDENTIFIERS.items()}


class Raw(RawCalls):
    """One FMI 3.0 instance called through its C functions (fmpy's ctypes
    prototypes, without fmpy's checks), every status returned as it is."""

    PREFIX = "fmi3"
    DRIVE = {INSTANTIATED: [], INITIALIZATION: ["enter"], STEP_MODE: ["enter", "exit", "step"],
             TERMINATED: ["enter", "exit", "step", "terminate"],
             ERROR_STATE: ["enter", "exit", "step", "bad step"]}

    def __init__(self, path, unzipped, logging_on=True):
        self.md = read_model_description(str(path))
        self.messages = []
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=unzipped,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="contract")
        self.slave.instantiate(loggingOn=logging_on, logMessage=lambda env, status, category, message:
                               self.messages.append((status, message.decode())))
        self.c = self.slave.component
        self.f = self.slave._functions
        self.t = 0.0
        variables = self.md.modelVariables
        self.parameter = next((v for v in variables if v.causality == "parameter" and v.type == "Float64"), None)
        self.input = next((v for v in variables if v.causality == "input" and v.type == "Float64"), None)
        self.output = next(v for v in variables if v.causality == "output" and v.type == "Float64")
        self.by_type = {t: next((v for v in variables if v.type == t and v.causality != "output"), None)
                        for t in ("Int32", "Boolean")}
        self.vr = {v.name: v.valueReference for v in variables}

    # drive_to: helpers.RawCalls, with DRIVE
    def legal(self, step):
        if step == "enter":
            return self.call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)
        if step == "exit":
            return self.call("fmi3ExitInitializationMode")
        if step == "step":
            status = self.step(self.t, H)
            self.t += H
            return status
        if step == "bad step":
            return self.step(self.t, -1.0)
        if step == "terminate":
            return self.call("fmi3Terminate")
        raise ValueError(step)

    def step(self, t, h):
        flags = [ctypes.c_bool() for _ in range(3)]
        last = ctypes.c_double()
        return self.call("fmi3DoStep", t, h, True, *(ctypes.byref(f) for f in flags), ctypes.byref(last))

    def get(self, kind, variables, n_values=None):
        c_type = {"Float64": ctypes.c_double, "Int32": ctypes.c_int32, "Boolean": ctypes.c_bool}[kind]
        n = len(variables)
        values = (c_type * max(n, 1))()
        status = self.call(f"fmi3Get{kind}", (ctypes.c_uint * max(n, 1))(*variables), n, values,
                           n if n_values is None else n_values)
        return status, list(values)[:n]

    def set(self, kind, variables, values, n_values=None):
        c_type = {"Float64": ctypes.c_double, "Int32": ctypes.c_int32, "Boolean": ctypes.c_bool}[kind]
        n = len(variables)
        return self.call(f"fmi3Set{kind}", (ctypes.c_uint * max(n, 1))(*variables), n,
                         (c_type * max(n, 1))(*values), n if n_values is None else n_values)

    def exercise(self, function, state):
        if function == "fmi3SetDebugLogging":
            return self.call(function, True, 0, None)
        if function == "fmi3EnterInitializationMode":
            return self.call(function, False, 0.0, 0.0, False, 0.0)
        if function in ("fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset", "fmi3EnterEventMode",
                        "fmi3EnterStepMode", "fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode"):
            return self.call(function)
        if function == "fmi3DoStep":
            return self.step(self.t, H)
        if function == "fmi3GetFloat64":
            return self.get("Float64", [self.output.valueReference])[0]
        if function == "fmi3GetFloat32":
            return self.call(function, (ctypes.c_uint * 1)(self.output.valueReference), 1, (ctypes.c_float * 1)(), 1)
        if function == "fmi3SetFloat64":
            variable = (self.parameter or self.input) if state in (INSTANTIATED, INITIALIZATION) else self.input
            if variable is None:
                return self.set("Float64", [], [])
            return self.set("Float64", [variable.valueReference], [float(variable.start or 0.0)])
        for kind in ("Int32", "Boolean"):
            if function in (f"fmi3Get{kind}", f"fmi3Set{kind}"):
                variable = self.by_type[kind]
                settable = variable is not None and (variable.causality == "input" or (
                    variable.causality == "parameter" and state in (INSTANTIATED, INITIALIZATION)))
                if variable is None or (function.startswith("fmi3Set") and not settable):
                    return self.get(kind, [])[0] if function.startswith("fmi3Get") else self.set(kind, [], [])
                if function.startswith("fmi3Get"):
                    return self.get(kind, [variable.valueReference])[0]
                start = str(variable.start).lower() in ("true", "1") if kind == "Boolean" else int(variable.start)
                return self.set(kind, [variable.valueReference], [start])
        state_pointer = ctypes.c_void_p()
        if function == "fmi3GetFMUState":
            return self.call(function, ctypes.byref(state_pointer))
        if function in ("fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
                        "fmi3DeserializeFMUState"):
            assert self.call("fmi3GetFMUState", ctypes.byref(state_pointer)) == OK, self.messages
            if function == "fmi3SetFMUState":
                return self.call(function, state_pointer)
            if function == "fmi3FreeFMUState":
                return self.call(function, ctypes.byref(state_pointer))
            size = ctypes.c_size_t()
            status = self.call("fmi3SerializedFMUStateSize", state_pointer, ctypes.byref(size))
            if function == "fmi3SerializedFMUStateSize":
                return status
            data = (ctypes.c_uint8 * size.value)()
            status = self.call("fmi3SerializeFMUState", state_pointer, data, size)
            if function == "fmi3SerializeFMUState":
                return status
            other = ctypes.c_void_p()
            return self.call(function, data, size, ctypes.byref(other))
        if function == "fmi3GetDirectionalDerivative":
            return self.call(function, None, 0, None, 0, None, 0, None, 0)
        if function == "fmi3GetOutputDerivatives":
            return self.call(function, None, 0, None, None, 0)
        if function == "fmi3UpdateDiscreteStates":
            flags = [ctypes.c_bool() for _ in range(5)]
            return self.call(function, *(ctypes.byref(f) for f in flags), ctypes.byref(ctypes.c_double()))
        raise ValueError(function)


@pytest.mark.parametrize("component", COMPONENTS)
def test_every_function_from_every_state_returns_what_the_standard_says(unzipped, component):
    path, where = unzipped[component]
    wrong = []
    for function in ALLOWED:
        for state in STATES:
            raw = Raw(path, where)
            try:
                raw.drive_to(state)
                status = raw.exercise(function, state)
            finally:
                raw.free()
            if status != expected_status(function, state):
                wrong.append(f"{function} in {state}: {status}, expected {expected_status(function, state)} "
                             f"({raw.messages[-1:] if raw.messages else ''})")
    assert not wrong, "\n".join(wrong)


def test_a_refused_call_names_the_function_and_the_state_and_reaches_no_model(unzipped):
    path, where = unzipped["plant"]
    raw = Raw(path, where, logging_on=False)
    try:
        assert raw.step(0.0, H) == ERROR
        assert raw.messages == [(ERROR, "fmi3DoStep: not allowed in state instantiated")]
        # from the error state, only what it allows
        assert raw.call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0) == ERROR
        assert raw.call("fmi3Reset") == OK
        raw.drive_to(STEP_MODE)
    finally:
        raw.free()


@pytest.mark.parametrize("logging_on", [True, False], ids=["logging-on", "logging-off"])
def test_a_rejected_parameter_is_fmi3Error_at_initialization_with_logging_on_or_off(unzipped, logging_on):
    path, where = unzipped["plant"]
    raw = Raw(path, where, logging_on=logging_on)
    try:
        assert raw.legal("enter") == OK
        assert raw.set("Float64", [raw.vr["m_l"]], [-0.3]) == OK
        assert raw.call("fmi3ExitInitializationMode") == ERROR
        assert any(status == ERROR and "m_l" in text and "-0.3" in text for status, text in raw.messages), raw.messages
        assert raw.step(0.0, H) == ERROR
    finally:
        raw.free()


@pytest.mark.parametrize("logging_on", [True, False], ids=["logging-on", "logging-off"])
def test_a_nan_input_is_fmi3Error_naming_it(unzipped, logging_on):
    path, where = unzipped["estimator"]
    raw = Raw(path, where, logging_on=logging_on)
    try:
        raw.drive_to(STEP_MODE)
        assert raw.set("Float64", [raw.vr["phi_l_meas"]], [math.nan]) == OK
        assert raw.step(raw.t, H) == ERROR
        assert any(status == ERROR and "phi_l_meas" in text and "nan" in text for status, text in raw.messages)
    finally:
        raw.free()


@pytest.mark.parametrize("t_offset, h, says", [
    (0.0, 0.0, "must be finite and > 0, got 0 s"),
    (0.0, -0.01, "must be finite and > 0, got -0.01 s"),
    (0.0, math.nan, "must be finite and > 0, got nan s"),
    (0.0, math.inf, "must be finite and > 0, got inf s"),
    (0.0, 0.02, "0.02 s is longer than the largest step this FMU takes, 0.01 s"),
    (0.005, H, "is not where the previous step ended"),
    (-H, H, "is not where the previous step ended"),
])
def test_a_step_that_is_not_the_next_one_or_too_long_is_refused(unzipped, t_offset, h, says):
    path, where = unzipped["controller"]
    raw = Raw(path, where)
    try:
        raw.drive_to(STEP_MODE)
        assert raw.step(raw.t + t_offset, h) == ERROR
        assert says in raw.messages[-1][1]
    finally:
        raw.free()


def test_a_shorter_step_is_taken_and_the_start_time_reaches_the_model(unzipped):
    path, where = unzipped["plant"]
    raw = Raw(path, where)
    try:
        assert raw.call("fmi3EnterInitializationMode", False, 0.0, 5.0, False, 0.0) == OK
        assert raw.call("fmi3ExitInitializationMode") == OK
        assert raw.get("Float64", [raw.vr["time"]]) == (OK, [5.0])
        assert raw.step(0.0, H) == ERROR, "the first step starts at the start time"
    finally:
        raw.free()
    raw = Raw(path, where)
    try:
        assert raw.call("fmi3EnterInitializationMode", False, 0.0, 5.0, False, 0.0) == OK
        assert raw.call("fmi3ExitInitializationMode") == OK
        assert raw.step(5.0, 0.004) == OK and raw.step(5.004, 0.006) == OK
        assert raw.get("Float64", [raw.vr["time"]]) == (OK, [5.01])
    finally:
        raw.free()


def test_bad_value_references_types_and_counts_are_refused_and_set_nothing(unzipped):
    path, where = unzipped["estimator"]
    raw = Raw(path, where)
    try:
        raw.legal("enter")
        g, l = raw.vr["g"], raw.vr["l"]
        checks = [
            (lambda: raw.set("Float64", [g, 9999], [1.0, 2.0]), "unknown value reference 9999"),
            (lambda: raw.set("Int32", [g], [1]), "value reference 0 is the Float64 variable 'g', not an Int32"),
            (lambda: raw.set("Float64", [g, l], [1.0, 2.0], n_values=3), "nValues is 3"),
            (lambda: raw.set("Float64", [raw.vr["phi_l_hat"]], [1.0]), "'phi_l_hat' (value reference"),
            (lambda: raw.set("Float64", [raw.vr["time"]], [1.0]), "it is the independent variable"),
        ]
        for call, says in checks:
            assert call() == ERROR
            assert says in raw.messages[-1][1], (says, raw.messages[-1])
            # out of the error state, into initialization mode again
            assert raw.call("fmi3Reset") == OK and raw.legal("enter") == OK
        assert raw.get("Float64", [g, l]) == (OK, [9.81, 0.75]), "a refused set changes nothing"
        raw.legal("exit")
        assert raw.set("Float64", [g], [1.0]) == ERROR
        assert "a fixed parameter can be set only before fmi3ExitInitializationMode" in raw.messages[-1][1]
    finally:
        raw.free()


@pytest.mark.parametrize("corrupt", ["truncated", "flipped", "other FMU", "empty"])
def test_a_corrupt_serialized_state_is_refused_before_the_model_sees_it(unzipped, corrupt):
    path, where = unzipped["estimator"]
    other_path, other_where = unzipped["eso"]
    source = Raw(other_path if corrupt == "other FMU" else path, other_where if corrupt == "other FMU" else where)
    try:
        source.drive_to(STEP_MODE)
        state = ctypes.c_void_p()
        assert source.call("fmi3GetFMUState", ctypes.byref(state)) == OK
        size = ctypes.c_size_t()
        assert source.call("fmi3SerializedFMUStateSize", state, ctypes.byref(size)) == OK
        data = (ctypes.c_uint8 * size.value)()
        assert source.call("fmi3SerializeFMUState", state, data, size) == OK
        data = bytearray(data)
    finally:
        source.free()
    if corrupt == "truncated":
        data = data[:-7]
    elif corrupt == "flipped":
        data[-3] ^= 0x40
    elif corrupt == "empty":
        data = bytearray()
    raw = Raw(path, where)
    try:
        raw.drive_to(STEP_MODE)
        buffer = (ctypes.c_uint8 * max(len(data), 1)).from_buffer_copy(bytes(data) or b"\0")
        out = ctypes.c_void_p()
        assert raw.call("fmi3DeserializeFMUState", buffer, len(data), ctypes.byref(out)) == ERROR
        assert "fmi3DeserializeFMUState" in raw.messages[-1][1]
        assert not raw.messages[-1][1].startswith("Fatal"), "refused before the model"
    finally:
        raw.free()


def test_a_state_pointer_the_fmu_did_not_make_is_refused(unzipped):
    path, where = unzipped["estimator"]
    raw = Raw(path, where)
    try:
        raw.drive_to(STEP_MODE)
        alien = ctypes.c_void_p(ctypes.addressof(ctypes.create_string_buffer(64)))
        assert raw.call("fmi3SetFMUState", alien) == ERROR
        assert "not a state of this instance" in raw.messages[-1][1]
    finally:
        raw.free()


def test_instantiation_refuses_what_the_fmu_does_not_provide(unzipped):
    path, where = unzipped["wind"]
    md = read_model_description(str(path))
    messages = []
    log = fmi3LogMessageCallback(lambda env, status, category, message: messages.append(message.decode()))
    lib = ctypes.CDLL(f"{where}/binaries/x86_64-linux/WindField.so")
    instantiate = lib.fmi3InstantiateCoSimulation
    instantiate.restype = ctypes.c_void_p
    resources = f"{where}/resources/".encode()
    for token, event_mode, says in ((b"not-the-token", False, "is not this FMU's"),
                                    (md.guid.encode(), True, "eventModeUsed must be false")):
        assert instantiate(b"x", token, resources, False, False, event_mode, False, None, ctypes.c_size_t(0), None,
                           log, None) is None
        assert says in messages[-1]
    me = lib.fmi3InstantiateModelExchange
    me.restype = ctypes.c_void_p
    assert me(b"x", md.guid.encode(), resources, False, False, None, log) is None
    assert "co-simulation FMU only" in messages[-1]


RANDOM_CALLS = 3000


#: The state the table says an instance is in after each call (helpers.Predicted).
TRANSITIONS = {"fmi3EnterInitializationMode": INITIALIZATION, "fmi3ExitInitializationMode": STEP_MODE,
               "fmi3Terminate": TERMINATED, "fmi3Reset": INSTANTIATED}


def _outputs(raw):
    outputs = [v.valueReference for v in raw.md.modelVariables if v.causality == "output" and v.type == "Float64"]
    status, values = raw.get("Float64", outputs)
    assert status == OK, raw.messages[-2:]
    return np.array(values).tobytes()


@pytest.mark.parametrize("component", COMPONENTS)
def test_random_call_sequences_keep_the_table_and_the_legal_steps_give_the_reference_run(unzipped, component):
    """3,000 calls, legal and illegal mixed (seeded).  Every status is the
    table's; fmi3SetFMUState is left out (it may jump to any saved state), and
    every output after a legal step is that of a clean instance that only
    stepped, at the same time since the last fmi3Reset."""
    path, where = unzipped[component]
    rng = np.random.default_rng(20261216)
    functions = [f for f in ALLOWED if f != "fmi3SetFMUState"]
    ref_outputs = reference_run(Raw(path, where), _outputs)
    # three calls in four are drawn from those the table allows in the state
    # the instance should be in, so that runs reach every state; the fourth
    # from all of them (one illegal call sends an instance to the error state)
    legal = {state: [f for f in functions if expected_status(f, state) == OK] for state in STATES}

    def pick(state, steps):
        pool = legal[state] if rng.random() < 0.75 else functions
        function = pool[rng.integers(len(pool))]
        if state == STEP_MODE and rng.random() < 0.5:
            function = "fmi3DoStep"  # runs of steps, to compare with the reference run
        return function

    wrong, visited, compared = random_calls(Raw(path, where), Predicted(TRANSITIONS), expected_status, pick,
                                            RANDOM_CALLS, ref_outputs, _outputs, h=H)
    assert not wrong, wrong
    assert visited == set(STATES), f"the calls reached only {sorted(visited)}"
    assert compared >= 60, f"only {compared} steps compared with the reference run"


# -- the same in a C host with an empty environment ------------------------------------------

@pytest.fixture(scope="module")
def script_host3(tmp_path_factory):
    if GCC is None:
        pytest.skip("no gcc")
    target = tmp_path_factory.mktemp("script_host3") / "script_host3"
    source = build.ROOT / "tests" / "data" / "c" / "script_host3.c"
    done = subprocess.run([GCC, "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(build.fmi3_headers()),
                           str(source), "-o", str(target), "-ldl"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return target


def run_script(host, where, md, lines, tmp_path):
    script = tmp_path / "script.txt"
    script.write_text("\n".join([f"fmu {where}/resources/ {md.guid}", *lines, ""]))
    binary = f"{where}/binaries/x86_64-linux/{md.coSimulation.modelIdentifier}.so"
    done = subprocess.run([str(host), binary, str(script)], capture_output=True, text=True, env={}, timeout=300)
    assert done.returncode == 0, done.stderr
    return done


#: How the script host reaches each state (one instance per line group), and each function's arguments.
C_DRIVE = {INSTANTIATED: [], INITIALIZATION: ["fmi3EnterInitializationMode 0"],
           STEP_MODE: ["fmi3EnterInitializationMode 0", "fmi3ExitInitializationMode", "fmi3DoStep 0 0.01"],
           TERMINATED: ["fmi3EnterInitializationMode 0", "fmi3ExitInitializationMode", "fmi3DoStep 0 0.01",
                        "fmi3Terminate"],
           ERROR_STATE: ["fmi3EnterInitializationMode 0", "fmi3ExitInitializationMode", "fmi3DoStep 0 0.01",
                         "fmi3DoStep 0.01 -1"]}
C_FUNCTIONS = ["fmi3SetDebugLogging 1", "fmi3EnterInitializationMode 0", "fmi3ExitInitializationMode", "fmi3Terminate",
               "fmi3Reset", "fmi3EnterEventMode", "fmi3EnterStepMode", "fmi3EnterConfigurationMode",
               "fmi3ExitConfigurationMode", "fmi3DoStep {t} 0.01", "fmi3GetFloat64 1 {out}", "fmi3GetFloat32 1 {out}",
               "fmi3GetFMUState 0", "fmi3GetDirectionalDerivative", "fmi3GetOutputDerivatives",
               "fmi3UpdateDiscreteStates"]


@pytest.mark.parametrize("component", COMPONENTS)
def test_the_state_table_in_a_c_host_with_an_empty_environment(unzipped, component, script_host3, tmp_path):
    """No Python in the process: the FMU finds its libpython and numpy itself."""
    path, where = unzipped[component]
    md = read_model_description(str(path))
    out = next(v.valueReference for v in md.modelVariables if v.causality == "output")
    lines, expected = [], []
    for entry in C_FUNCTIONS:
        function = entry.split()[0]
        for state in STATES:
            t = 0.01 if state in (STEP_MODE, TERMINATED, ERROR_STATE) else 0.0
            lines += ["new 0 0", *(f"call 0 {d}" for d in C_DRIVE[state]),
                      f"call 0 {entry.format(t=t, out=out)}", "free 0"]
            expected.append((function, state, "OK" if expected_status(function, state) == OK else "Error"))
    done = run_script(script_host3, where, md, lines, tmp_path)
    statuses = [line.split()[1:] for line in done.stdout.splitlines() if line.startswith("status ")]
    news = [line for line in done.stdout.splitlines() if line.startswith("new ")]
    assert news and all(line == "new 0 ok" for line in news), done.stderr[-2000:]
    # the last status after each "new" is the function's; the ones before drive to the state
    per_instance = done.stdout.split("new 0 ok")[1:]
    got = [[line.split()[2] for line in chunk.splitlines() if line.startswith("status ")][-1] for chunk in per_instance]
    wrong = [f"{f} in {s}: {g}, expected {e}" for (f, s, e), g in zip(expected, got) if g != e]
    assert len(got) == len(expected) and not wrong, "\n".join(wrong)
    assert statuses


@pytest.mark.parametrize("component", COMPONENTS)
def test_state_round_trips_in_a_c_host_repeat_the_fmi2_run(unzipped, fmu_dir, component, script_host3, tmp_path):
    """Save at t = 0.05 s, step to 0.2 s, restore, step again, and
    deserialize into a fresh instance: every output after every step equal
    to the FMI 2.0 FMU's uninterrupted run with the same inputs (fmpy)."""
    path, where = unzipped[component]
    md = read_model_description(str(path))
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Float64"]

    def inputs_at(k):
        return [float(v.start or 0.0) + 0.1 * math.sin(0.37 * k + i) for i, v in enumerate(inputs)]

    def steps(instance, first, last):
        lines = []
        for k in range(first, last):
            if inputs:
                lines.append(f"call {instance} fmi3SetFloat64 {len(inputs)} "
                             + " ".join(str(v.valueReference) for v in inputs) + " "
                             + " ".join(repr(x) for x in inputs_at(k)))
            lines += [f"call {instance} fmi3DoStep {k * H!r} {H!r}",
                      f"call {instance} fmi3GetFloat64 {len(outputs)} " + " ".join(map(str, outputs))]
        return lines

    # the wind with turbulence on (it is calm by default): an Int32 parameter through the host too
    integers = {v.valueReference: 2 for v in md.modelVariables if v.name == "turbulence_level"}
    set_integers = [f"call 0 fmi3SetInt32 1 {vr} {value}" for vr, value in integers.items()]
    # the trajectory commanded away from its start (it stays at rest by default)
    reals = {v.valueReference: 1.0 for v in md.modelVariables if v.name == "x_ref"}
    set_integers += [f"call 0 fmi3SetFloat64 1 {vr} {value!r}" for vr, value in reals.items()]
    lines = ["new 0 0", "call 0 fmi3EnterInitializationMode 0", *set_integers, "call 0 fmi3ExitInitializationMode",
             *steps(0, 0, 5),
             "call 0 fmi3GetFMUState 0", "call 0 fmi3SerializeFMUState 0", *steps(0, 5, 20),
             "call 0 fmi3SetFMUState 0", *steps(0, 5, 20), "call 0 fmi3FreeFMUState 0",
             "new 1 0", "call 1 fmi3DeserializeFMUState 0", "call 1 fmi3SetFMUState 0", *steps(1, 5, 20),
             "free 1", "free 0"]
    done = run_script(script_host3, where, md, lines, tmp_path)
    assert all(line.endswith(" OK") for line in done.stdout.splitlines() if line.startswith("status ")), done.stderr
    values = [[float.fromhex(x) for x in line.split()[1:]] for line in done.stdout.splitlines()
              if line.startswith("values")]
    assert len(values) == 5 + 3 * 15

    md2 = read_model_description(str(fmu_dir / path.name))
    slave = FMU2Slave(guid=md2.guid, unzipDirectory=extract(str(fmu_dir / path.name), unzipdir=str(tmp_path / "two")),
                      modelIdentifier=md2.coSimulation.modelIdentifier, instanceName="reference")
    slave.instantiate(loggingOn=False)
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        if integers:
            slave.setInteger(list(integers), list(integers.values()))
        if reals:
            slave.setReal(list(reals), list(reals.values()))
        slave.exitInitializationMode()
        reference = []
        for k in range(20):
            if inputs:
                slave.setReal([v.valueReference for v in inputs], inputs_at(k))
            slave.doStep(k * H, H)
            reference.append(slave.getReal(outputs))
    finally:
        slave.fmi2FreeInstance(slave.component)
    expected = reference[:5] + reference[5:] * 3
    assert np.array_equal(np.array(values), np.array(expected), equal_nan=True)
    assert len({tuple(r) for r in reference}) > 1, "the outputs must change over the steps compared"
