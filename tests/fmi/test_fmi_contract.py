"""The FMI 2.0 contract every FMU of the build keeps, whatever the host does
(fmus/native/contract.c), checked against a table of the standard's
co-simulation state machine written here from the standard.

The table is FMI 2.0.4, section 4.2.4 ("State Machine of Calling Sequence
from Master to Slave"), the table of which function may be called in which
state, read column by column; it is not taken from contract.c.  (It agrees
with the Modelica Reference-FMUs' ``MASK_fmi2*`` in ``src/fmi2Functions.c``,
whose masks leave out the error column: the standard allows getters,
fmi2GetFMUstate/fmi2SetFMUstate and their relatives, fmi2Reset and
fmi2FreeInstance there, "retrieved values are usable for debugging only".)
stepInProgress and stepCanceled follow fmi2Pending, stepFailed follows
fmi2Discard; no FMU of ours returns either, so those states cannot be
reached and are not in the table.
"""
import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmus import build
from cosim.container import CLOSED_LOOP_FMU
from helpers import (ERROR, ERROR_STATE, INITIALIZATION, INSTANTIATED, OK, STATUS_NAMES, TERMINATED, Predicted,
                     RawCalls, StateTable, keeping_callbacks, random_calls, reference_run)

STEP_COMPLETE = "stepComplete"
STATES = (INSTANTIATED, INITIALIZATION, STEP_COMPLETE, TERMINATED, ERROR_STATE)
_ALL = set(STATES)
_GETTERS = {INITIALIZATION, STEP_COMPLETE, TERMINATED, ERROR_STATE}
_SETTERS = {INSTANTIATED, INITIALIZATION, STEP_COMPLETE}

#: FMI 2.0.4, section 4.2.4: the states in which each function may be called.
ALLOWED = {
    "fmi2SetDebugLogging": _ALL,
    "fmi2SetupExperiment": {INSTANTIATED},
    "fmi2EnterInitializationMode": {INSTANTIATED},
    "fmi2ExitInitializationMode": {INITIALIZATION},
    "fmi2Terminate": {STEP_COMPLETE},  # and stepFailed
    "fmi2Reset": _ALL,
    "fmi2GetReal": _GETTERS, "fmi2GetInteger": _GETTERS, "fmi2GetBoolean": _GETTERS, "fmi2GetString": _GETTERS,
    "fmi2SetReal": _SETTERS, "fmi2SetInteger": _SETTERS, "fmi2SetBoolean": _SETTERS, "fmi2SetString": _SETTERS,
    "fmi2GetFMUstate": _ALL, "fmi2SetFMUstate": _ALL, "fmi2FreeFMUstate": _ALL,
    "fmi2SerializedFMUstateSize": _ALL, "fmi2SerializeFMUstate": _ALL, "fmi2DeSerializeFMUstate": _ALL,
    "fmi2GetDirectionalDerivative": _GETTERS,
    "fmi2SetRealInputDerivatives": _SETTERS,
    "fmi2GetRealOutputDerivatives": {STEP_COMPLETE, TERMINATED, ERROR_STATE},
    "fmi2DoStep": {STEP_COMPLETE},
    "fmi2CancelStep": set(),  # stepInProgress only
    # and stepInProgress, stepFailed:
    "fmi2GetStatus": {STEP_COMPLETE, TERMINATED}, "fmi2GetRealStatus": {STEP_COMPLETE, TERMINATED},
    "fmi2GetIntegerStatus": {STEP_COMPLETE, TERMINATED}, "fmi2GetBooleanStatus": {STEP_COMPLETE, TERMINATED},
    "fmi2GetStringStatus": {STEP_COMPLETE, TERMINATED},
}

#: Allowed where the table says, but not provided: the modelDescription says
#: providesDirectionalDerivative = false, canInterpolateInputs = false,
#: maxOutputDerivativeOrder = 0, and the status kinds asked here (fmi2DoStepStatus,
#: fmi2PendingStatus) exist only after fmi2Pending; there is no integer status kind.
NOT_PROVIDED = {"fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
                "fmi2GetStatus", "fmi2GetIntegerStatus", "fmi2GetStringStatus"}
FMU_STATE_FUNCTIONS = {"fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
                       "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"}

FMUS = [f"{identifier}.fmu" for identifier, _ in build.COMPONENTS.values()] + [CLOSED_LOOP_FMU]


GETTERS = {"fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"}


TABLE = StateTable(ALLOWED, GETTERS, NOT_PROVIDED)


def expected_status(fmu, function, state, came_from=STEP_COMPLETE):
    """The table's status (helpers.StateTable.status); the container cannot save its state."""
    status = TABLE.status(function, state, came_from)
    if status == OK and function in FMU_STATE_FUNCTIONS and not Raw.can_save_state(fmu):
        return ERROR
    return status


class Raw(RawCalls):
    """One FMU instance called through its C functions (fmpy's ctypes
    prototypes, without fmpy's checks), every status returned as it is."""

    PREFIX = "fmi2"
    DRIVE = {
        INSTANTIATED: [],
        INITIALIZATION: ["setup", "enter"],
        STEP_COMPLETE: ["setup", "enter", "exit", "step"],
        TERMINATED: ["setup", "enter", "exit", "step", "terminate"],
        ERROR_STATE: ["setup", "enter", "exit", "step", "bad step"],
    }
    _descriptions = {}

    def __init__(self, path, unzipped, logging_on=True):
        self.md = Raw.description(path)
        self.messages = []
        callbacks = self._callbacks = keeping_callbacks(self.messages, _calloc, _free)
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="contract")
        self.slave.instantiate(callbacks=callbacks, loggingOn=logging_on)
        self.c = self.slave.component
        self.f = self.slave._functions
        self.t = 0.0
        variables = self.md.modelVariables
        self.real_parameter = next((v for v in variables if v.causality == "parameter" and v.type == "Real"), None)
        self.real_input = next((v for v in variables if v.causality == "input" and v.type == "Real"), None)
        self.real_output = next(v for v in variables if v.causality == "output" and v.type == "Real")
        self.by_type = {t: next((v for v in variables if v.type == t), None) for t in ("Integer", "Boolean", "String")}

    @staticmethod
    def description(path):
        if path not in Raw._descriptions:
            Raw._descriptions[path] = read_model_description(str(path))
        return Raw._descriptions[path]

    @staticmethod
    def can_save_state(fmu):
        return fmu != CLOSED_LOOP_FMU

    # -- the states (drive_to: helpers.RawCalls, with DRIVE) ----------------------------------
    def legal(self, step):
        if step == "setup":
            return self.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
        if step == "enter":
            return self.call("fmi2EnterInitializationMode")
        if step == "exit":
            return self.call("fmi2ExitInitializationMode")
        if step == "step":
            status = self.call("fmi2DoStep", self.t, 0.01, 1)
            self.t += 0.01
            return status
        if step == "bad step":
            return self.call("fmi2DoStep", self.t, -1.0, 1)
        if step == "terminate":
            return self.call("fmi2Terminate")
        raise ValueError(step)

    # -- each function, called with arguments that are right for the state ---------------------
    def exercise(self, function, state):
        n0 = (ctypes.c_uint * 1)()
        if function == "fmi2SetDebugLogging":
            return self.call(function, 1, 0, None)
        if function == "fmi2SetupExperiment":
            return self.call(function, 0, 0.0, 0.0, 0, 0.0)
        if function in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset",
                        "fmi2CancelStep"):
            return self.call(function)
        if function == "fmi2DoStep":
            return self.call(function, self.t, 0.01, 1)
        if function in ("fmi2GetReal", "fmi2SetReal"):
            if function == "fmi2GetReal":
                variable = self.real_output
            elif state in (INSTANTIATED, INITIALIZATION):
                variable = self.real_parameter or self.real_input
            else:
                variable = self.real_input
            if variable is None:
                return self.call(function, n0, 0, (ctypes.c_double * 1)())
            values = (ctypes.c_double * 1)(float(variable.start or 0.0))
            return self.call(function, (ctypes.c_uint * 1)(variable.valueReference), 1, values)
        for kind, ctype in (("Integer", ctypes.c_int), ("Boolean", ctypes.c_int), ("String", ctypes.c_char_p)):
            if function in (f"fmi2Get{kind}", f"fmi2Set{kind}"):
                variable = self.by_type[kind]
                settable = variable is not None and (variable.causality == "input" or (
                    variable.causality == "parameter" and state in (INSTANTIATED, INITIALIZATION)))
                if variable is None or (function.startswith("fmi2Set") and not settable):
                    return self.call(function, n0, 0, (ctype * 1)())
                start = variable.start
                if kind == "String":
                    value = (ctype * 1)((start or "").encode())
                elif kind == "Boolean":
                    value = (ctype * 1)(int(str(start).lower() in ("true", "1")))
                else:
                    value = (ctype * 1)(int(start or 0))
                return self.call(function, (ctypes.c_uint * 1)(variable.valueReference), 1, value)
        if function in FMU_STATE_FUNCTIONS:
            return self.exercise_state(function)
        if function == "fmi2GetDirectionalDerivative":
            return self.call(function, None, 0, None, 0, None, None)
        if function in ("fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives"):
            return self.call(function, None, 0, None, None)
        if function == "fmi2GetStatus":
            return self.call(function, 0, ctypes.byref(ctypes.c_int()))  # fmi2DoStepStatus
        if function == "fmi2GetRealStatus":
            return self.call(function, 2, ctypes.byref(ctypes.c_double()))  # fmi2LastSuccessfulTime
        if function == "fmi2GetIntegerStatus":
            return self.call(function, 0, ctypes.byref(ctypes.c_int()))
        if function == "fmi2GetBooleanStatus":
            return self.call(function, 3, ctypes.byref(ctypes.c_int()))  # fmi2Terminated
        if function == "fmi2GetStringStatus":
            return self.call(function, 1, ctypes.byref(ctypes.c_char_p()))  # fmi2PendingStatus
        raise ValueError(function)

    def exercise_state(self, function):
        """The FMU state function, after the calls it needs (each of which the
        table allows in every state, so only the last status is checked)."""
        state = ctypes.c_void_p()
        status = self.call("fmi2GetFMUstate", ctypes.byref(state))
        if function == "fmi2GetFMUstate":
            self.call("fmi2FreeFMUstate", ctypes.byref(state))
            return status
        if function == "fmi2SetFMUstate":
            return self.call(function, state)
        if function == "fmi2FreeFMUstate":
            return self.call(function, ctypes.byref(state))
        size = ctypes.c_size_t()
        size_status = self.call("fmi2SerializedFMUstateSize", state, ctypes.byref(size))
        if function == "fmi2SerializedFMUstateSize":
            return size_status
        data = (ctypes.c_char * max(size.value, 1))()
        serialize_status = self.call("fmi2SerializeFMUstate", state, data, size.value)
        if function == "fmi2SerializeFMUstate":
            return serialize_status
        copy = ctypes.c_void_p()
        return self.call("fmi2DeSerializeFMUstate", data, size.value, ctypes.byref(copy))


_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


def _calloc(n, size):
    return _libc.calloc(n, size)


def _free(pointer):
    _libc.free(pointer)


@pytest.fixture(scope="module")
def unzipped(fmu_dir, tmp_path_factory):
    where = tmp_path_factory.mktemp("contract")
    return {fmu: (fmu_dir / fmu, extract(str(fmu_dir / fmu), unzipdir=str(where / Path(fmu).stem))) for fmu in FMUS}


# -- every function from every state ---------------------------------------------------------

@pytest.mark.parametrize("fmu", FMUS)
def test_every_function_from_every_state_returns_what_the_standard_says(unzipped, fmu):
    path, where = unzipped[fmu]
    wrong = []
    for state in STATES:
        for function in ALLOWED:
            raw = Raw(path, where)
            try:
                raw.drive_to(state)
                status = raw.exercise(function, state)
                if status != expected_status(fmu, function, state):
                    wrong.append(f"{function} in {state}: {status}, expected {expected_status(fmu, function, state)}"
                                 f" ({raw.messages[-1:]})")
                if status == ERROR and not any(s == ERROR for s, _ in raw.messages):
                    wrong.append(f"{function} in {state}: fmi2Error without a message")
            finally:
                raw.free()
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("fmu", FMUS)
def test_after_fmi2Error_only_what_the_error_state_allows_succeeds(unzipped, fmu):
    """A call refused for its state puts the instance in the error state:
    a step is then refused too, a getter and fmi2Reset are not, and after
    the reset the instance runs again."""
    path, where = unzipped[fmu]
    raw = Raw(path, where)
    try:
        raw.drive_to(STEP_COMPLETE)
        assert raw.call("fmi2EnterInitializationMode") == ERROR
        assert "fmi2EnterInitializationMode: not allowed in state step complete" in raw.messages[-1][1]
        assert raw.call("fmi2DoStep", raw.t, 0.01, 1) == ERROR
        assert "not allowed in state error" in raw.messages[-1][1]
        assert raw.exercise("fmi2GetReal", ERROR_STATE) == OK
        assert raw.call("fmi2Reset") == OK
        raw.t = 0.0
        for step in ("setup", "enter", "exit", "step", "step", "terminate"):
            assert raw.legal(step) == OK, (step, raw.messages[-3:])
    finally:
        raw.free()


# -- the five findings of the issue, each a test that failed before the contract layer ---------

PLANT = "QuadPayloadPlant.fmu"


@pytest.mark.parametrize("logging_on", [True, False], ids=["logging-on", "logging-off"])
def test_finding_1_a_rejected_parameter_is_fmi2Error_with_logging_off(unzipped, logging_on):
    raw = Raw(*unzipped[PLANT], logging_on=logging_on)
    try:
        vr = next(v.valueReference for v in raw.md.modelVariables if v.name == "m_l")
        assert raw.legal("setup") == OK and raw.legal("enter") == OK
        assert raw.call("fmi2SetReal", (ctypes.c_uint * 1)(vr), 1, (ctypes.c_double * 1)(-1.0)) == OK
        assert raw.call("fmi2ExitInitializationMode") == ERROR
        # the error reaches the host's logger either way, as the Reference-FMUs' errors do
        assert any(s == ERROR and "m_l must be >= 0, got -1.0" in m for s, m in raw.messages), raw.messages
    finally:
        raw.free()


@pytest.mark.parametrize("logging_on", [True, False], ids=["logging-on", "logging-off"])
def test_finding_1_a_nan_input_is_fmi2Error_not_discard(unzipped, logging_on):
    raw = Raw(*unzipped[PLANT], logging_on=logging_on)
    try:
        raw.drive_to(STEP_COMPLETE)
        vr = next(v.valueReference for v in raw.md.modelVariables if v.name == "tau_y")
        assert raw.call("fmi2SetReal", (ctypes.c_uint * 1)(vr), 1, (ctypes.c_double * 1)(math.nan)) == OK
        assert raw.call("fmi2DoStep", raw.t, 0.01, 1) == ERROR
    finally:
        raw.free()


def test_finding_1_through_fmpy_simulate_fmu_raises(unzipped):
    import fmpy
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException) as info:
        fmpy.simulate_fmu(str(unzipped[PLANT][0]), stop_time=0.05, start_values={"m_l": -1.0})
    assert info.value.status == ERROR


@pytest.mark.parametrize("fmu", FMUS)
def test_finding_2_calls_in_the_wrong_state_are_refused(unzipped, fmu):
    path, where = unzipped[fmu]
    cases = [
        (TERMINATED, lambda r: r.call("fmi2DoStep", r.t, 0.01, 1)),
        (INSTANTIATED, lambda r: r.call("fmi2ExitInitializationMode")),
        (INITIALIZATION, lambda r: r.call("fmi2EnterInitializationMode")),
        (STEP_COMPLETE, lambda r: r.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)),
        (STEP_COMPLETE, lambda r: r.call("fmi2SetReal", (ctypes.c_uint * 1)(r.real_output.valueReference), 1,
                                         (ctypes.c_double * 1)(1.0))),
    ]
    for state, call in cases:
        raw = Raw(path, where)
        try:
            raw.drive_to(state)
            assert call(raw) == ERROR, (state, raw.messages[-1:])
        finally:
            raw.free()


@pytest.mark.parametrize("fmu", [f for f in FMUS if f != CLOSED_LOOP_FMU])
def test_finding_2_a_fixed_parameter_set_after_initialization_is_refused_and_unchanged(unzipped, fmu):
    path, where = unzipped[fmu]
    raw = Raw(path, where)
    try:
        raw.drive_to(STEP_COMPLETE)
        p = raw.real_parameter
        vr = (ctypes.c_uint * 1)(p.valueReference)
        before = (ctypes.c_double * 1)()
        assert raw.call("fmi2GetReal", vr, 1, before) == OK
        assert raw.call("fmi2SetReal", vr, 1, (ctypes.c_double * 1)(before[0] + 1.0)) == ERROR
        assert f"'{p.name}'" in raw.messages[-1][1] and "fixed parameter" in raw.messages[-1][1]
        after = (ctypes.c_double * 1)()
        assert raw.call("fmi2GetReal", vr, 1, after) == OK
        assert after[0] == before[0]
    finally:
        raw.free()


@pytest.mark.parametrize("fmu", FMUS)
@pytest.mark.parametrize("t_offset, h", [(0.0, -0.01), (0.0, 0.0), (0.0, math.nan), (0.0, math.inf),
                                         (-0.005, 0.01), (0.02, 0.01), (math.nan, 0.01), (0.0, 10.0), (0.0, 1e6)])
def test_finding_3_a_step_that_is_not_the_next_one_is_refused(unzipped, fmu, t_offset, h):
    if fmu == CLOSED_LOOP_FMU and h in (10.0, 1e6):
        pytest.skip("the container takes any number of its 0.01 s steps in one call (tested below)")
    path, where = unzipped[fmu]
    raw = Raw(path, where)
    try:
        raw.drive_to(STEP_COMPLETE)
        assert raw.call("fmi2DoStep", raw.t + t_offset, h, 1) == ERROR
        assert "fmi2DoStep" in raw.messages[-1][1]
    finally:
        raw.free()


def test_finding_3_the_largest_step_is_named(unzipped):
    raw = Raw(*unzipped[PLANT])
    try:
        raw.drive_to(STEP_COMPLETE)
        assert raw.call("fmi2DoStep", raw.t, 10.0, 1) == ERROR
        assert "longer than the largest step this FMU takes, 0.01 s" in raw.messages[-1][1]
    finally:
        raw.free()


@pytest.mark.parametrize("h", [0.005, 0.0025])
def test_a_shorter_step_is_taken(unzipped, h):
    """Steps up to 0.01 s are accepted (canHandleVariableCommunicationStepSize)."""
    raw = Raw(*unzipped[PLANT])
    try:
        raw.drive_to(STEP_COMPLETE)
        for _ in range(4):
            assert raw.call("fmi2DoStep", raw.t, h, 1) == OK
            raw.t += h
    finally:
        raw.free()


def test_the_container_holds_its_outputs_between_its_steps(unzipped):
    """The container steps its FMUs at 0.01 s: five calls of 0.002 s give,
    at t = 0.01 s, the outputs of one 0.01 s call, held in between; one call of
    0.03 s gives those of three (fmuCheck steps at 0.002 s by default)."""
    path, where = unzipped[CLOSED_LOOP_FMU]

    def run(steps):
        raw = Raw(path, where)
        try:
            raw.drive_to(INITIALIZATION)
            assert raw.legal("exit") == OK
            t, seen = 0.0, []
            for h in steps:
                assert raw.call("fmi2DoStep", t, h, 1) == OK, raw.messages[-1:]
                t += h
                values = (ctypes.c_double * 1)()
                assert raw.call("fmi2GetReal", (ctypes.c_uint * 1)(raw.real_output.valueReference), 1, values) == OK
                seen.append(values[0])
            return seen
        finally:
            raw.free()

    fine, coarse, once = run([0.002] * 10), run([0.01] * 3), run([0.03])
    assert fine[4] == coarse[0] and fine[9] == coarse[1]
    assert fine[:4] == [fine[0]] * 4 and fine[5:9] == [fine[5]] * 4  # held between its steps
    assert fine[0] != fine[4] != fine[9]
    assert once[0] == coarse[2]


@pytest.mark.parametrize("fmu", FMUS)
def test_finding_4_a_bad_value_reference_or_type_is_refused_without_a_crash(unzipped, fmu):
    path, where = unzipped[fmu]
    real = Raw.description(path).modelVariables
    output_vr = next(v.valueReference for v in real if v.causality == "output" and v.type == "Real")
    calls = [
        ("fmi2GetReal", 9999, ctypes.c_double, "unknown value reference 9999"),
        ("fmi2GetReal", 100, ctypes.c_double, "value reference 100"),
        ("fmi2GetInteger", output_vr, ctypes.c_int, "not an Integer"),
        ("fmi2GetBoolean", output_vr, ctypes.c_int, "not a Boolean"),
        ("fmi2SetReal", 2 ** 32 - 1, ctypes.c_double, "unknown value reference 4294967295"),
    ]
    for function, vr, ctype, message in calls:
        if function == "fmi2GetReal" and vr == 100 and any(v.valueReference == 100 and v.type == "Real" for v in real):
            continue
        raw = Raw(path, where)
        try:
            raw.drive_to(STEP_COMPLETE)
            assert raw.call(function, (ctypes.c_uint * 1)(vr), 1, (ctype * 1)()) == ERROR
            assert message in raw.messages[-1][1], raw.messages[-1]
            assert raw.call("fmi2Reset") == OK  # the instance, and the process, go on
        finally:
            raw.free()


@pytest.mark.parametrize("fmu", [f for f in FMUS if f != CLOSED_LOOP_FMU])
def test_finding_5_fmu_state_is_declared_and_restores_the_whole_state(unzipped, fmu):
    md = Raw.description(unzipped[fmu][0])
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    # restoring the whole state: test_fmu_state.py, on every component


def test_the_container_declares_no_fmu_state_and_refuses_it(unzipped):
    md = Raw.description(unzipped[CLOSED_LOOP_FMU][0])
    assert not md.coSimulation.canGetAndSetFMUstate
    raw = Raw(*unzipped[CLOSED_LOOP_FMU])
    try:
        raw.drive_to(STEP_COMPLETE)
        assert raw.call("fmi2GetFMUstate", ctypes.byref(ctypes.c_void_p())) == ERROR
        assert "canGetAndSetFMUstate is false" in raw.messages[-1][1]
    finally:
        raw.free()


def test_a_state_pointer_the_fmu_did_not_make_is_refused(unzipped):
    raw = Raw(*unzipped[PLANT])
    try:
        raw.drive_to(STEP_COMPLETE)
        junk = ctypes.create_string_buffer(64)
        assert raw.call("fmi2SetFMUstate", ctypes.cast(junk, ctypes.c_void_p)) == ERROR
        assert "not a state of this instance" in raw.messages[-1][1]
    finally:
        raw.free()


@pytest.mark.parametrize("corrupt", ["truncated", "flipped", "other FMU"])
def test_corrupt_serialized_state_is_refused_before_the_model_sees_it(unzipped, corrupt):
    raw = Raw(*unzipped[PLANT])
    other = Raw(*unzipped["CableAngleCDKF.fmu"])
    try:
        for r in (raw, other):
            r.drive_to(STEP_COMPLETE)
        source = other if corrupt == "other FMU" else raw
        state, size = ctypes.c_void_p(), ctypes.c_size_t()
        assert source.call("fmi2GetFMUstate", ctypes.byref(state)) == OK
        assert source.call("fmi2SerializedFMUstateSize", state, ctypes.byref(size)) == OK
        data = (ctypes.c_char * size.value)()
        assert source.call("fmi2SerializeFMUstate", state, data, size.value) == OK
        blob = bytearray(data.raw)
        if corrupt == "truncated":
            blob = blob[:-10]
        elif corrupt == "flipped":
            blob[-5] ^= 0xFF
        buffer = (ctypes.c_char * len(blob)).from_buffer(blob)
        assert raw.call("fmi2DeSerializeFMUstate", buffer, len(blob), ctypes.byref(ctypes.c_void_p())) == ERROR
        assert "serialized state" in raw.messages[-1][1]
    finally:
        raw.free()
        other.free()


# -- random call sequences -----------------------------------------------------------------------

RANDOM_CALLS = 10_000


#: The state machine of the table above, as the reference for random calls (helpers.Predicted).
TRANSITIONS = {"fmi2EnterInitializationMode": INITIALIZATION, "fmi2ExitInitializationMode": STEP_COMPLETE,
               "fmi2Terminate": TERMINATED, "fmi2Reset": INSTANTIATED}


@pytest.mark.parametrize("fmu", FMUS)
def test_random_call_sequences_keep_the_table_and_the_legal_steps_give_the_reference_run(unzipped, fmu):
    """10,000 calls, legal and illegal mixed (seeded).  Every status is the
    table's; fmi2SetFMUstate is left out (it may jump to any saved state),
    and every output after a legal step is that of a clean instance that only
    stepped (the reference run) at the same time since the last fmi2Reset."""
    path, where = unzipped[fmu]
    rng = np.random.default_rng(20261216)
    functions = [f for f in ALLOWED if f != "fmi2SetFMUstate"]
    ref_outputs = reference_run(Raw(path, where), _outputs)
    # legal calls weigh more, so that runs reach every state
    weights = np.array([6.0 if f in ("fmi2DoStep", "fmi2Reset", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
                                     "fmi2ExitInitializationMode") else 1.0 for f in functions])
    weights /= weights.sum()

    def pick(state, steps):
        return functions[rng.choice(len(functions), p=weights)]

    wrong, _, _ = random_calls(Raw(path, where), Predicted(TRANSITIONS),
                               lambda function, state, came_from: expected_status(fmu, function, state, came_from),
                               pick, RANDOM_CALLS, ref_outputs, _outputs, h=0.01)
    assert not wrong, wrong


def _outputs(raw):
    outputs = [v.valueReference for v in raw.md.modelVariables if v.causality == "output" and v.type == "Real"]
    values = (ctypes.c_double * len(outputs))()
    assert raw.call("fmi2GetReal", (ctypes.c_uint * len(outputs))(*outputs), len(outputs), values) == OK
    return bytes(values)


# -- the same in a C host with an empty environment ----------------------------------------------

class Script:
    """The calls of :meth:`Raw.exercise` as a script for tests/data/c/script_host.c."""

    def __init__(self, path, unzipped):
        self.md = Raw.description(path)
        variables = self.md.modelVariables
        self.real_parameter = next((v for v in variables if v.causality == "parameter" and v.type == "Real"), None)
        self.real_input = next((v for v in variables if v.causality == "input" and v.type == "Real"), None)
        self.real_output = next(v for v in variables if v.causality == "output" and v.type == "Real")
        self.by_type = {t: next((v for v in variables if v.type == t), None) for t in ("Integer", "Boolean", "String")}
        self.binary = Path(unzipped) / "binaries" / "linux64" / f"{self.md.coSimulation.modelIdentifier}.so"
        self.uri = (Path(unzipped) / "resources").as_uri()
        self.lines = [f"fmu {self.uri} {self.md.guid}"]

    def drive_to(self, state):
        calls = {INSTANTIATED: [], INITIALIZATION: ["fmi2SetupExperiment", "fmi2EnterInitializationMode"]}
        calls[STEP_COMPLETE] = calls[INITIALIZATION] + ["fmi2ExitInitializationMode", "fmi2DoStep 0 0.01"]
        calls[TERMINATED] = calls[STEP_COMPLETE] + ["fmi2Terminate"]
        calls[ERROR_STATE] = calls[STEP_COMPLETE] + ["fmi2DoStep 0.01 -1"]
        return [f"call 0 {c}" for c in calls[state]]

    def exercise(self, function, state):
        t = "0.01" if state in (STEP_COMPLETE, TERMINATED, ERROR_STATE) else "0"
        if function == "fmi2SetDebugLogging":
            return [f"call 0 {function} 1"]
        if function == "fmi2DoStep":
            return [f"call 0 {function} {t} 0.01"]
        if function in ("fmi2GetReal", "fmi2SetReal"):
            if function == "fmi2GetReal":
                return [f"call 0 {function} 1 {self.real_output.valueReference}"]
            v = (self.real_parameter or self.real_input) if state in (INSTANTIATED, INITIALIZATION) else self.real_input
            if v is None:
                return [f"call 0 {function} 0"]
            return [f"call 0 {function} 1 {v.valueReference} {float(v.start or 0.0)!r}"]
        for kind in ("Integer", "Boolean", "String"):
            if function in (f"fmi2Get{kind}", f"fmi2Set{kind}"):
                v = self.by_type[kind]
                settable = v is not None and (v.causality == "input" or (
                    v.causality == "parameter" and state in (INSTANTIATED, INITIALIZATION)))
                if v is None or (function.startswith("fmi2Set") and not settable):
                    return [f"call 0 {function} 0"]
                if function.startswith("fmi2Get"):
                    return [f"call 0 {function} 1 {v.valueReference}"]
                value = int(str(v.start).lower() in ("true", "1")) if kind == "Boolean" else v.start
                return [f"call 0 {function} 1 {v.valueReference} {value}"]
        if function in FMU_STATE_FUNCTIONS:
            before = {"fmi2GetFMUstate": [], "fmi2SetFMUstate": ["fmi2GetFMUstate 0"],
                      "fmi2FreeFMUstate": ["fmi2GetFMUstate 0"], "fmi2SerializedFMUstateSize": ["fmi2GetFMUstate 0"],
                      "fmi2SerializeFMUstate": ["fmi2GetFMUstate 0"],
                      "fmi2DeSerializeFMUstate": ["fmi2GetFMUstate 0", "fmi2SerializeFMUstate 0"]}[function]
            target = "1" if function == "fmi2DeSerializeFMUstate" else "0"
            return [f"call 0 {c}" for c in before] + [f"call 0 {function} {target}"]
        kinds = {"fmi2GetStatus": 0, "fmi2GetRealStatus": 2, "fmi2GetIntegerStatus": 0, "fmi2GetBooleanStatus": 3,
                 "fmi2GetStringStatus": 1}
        if function in kinds:
            return [f"call 0 {function} {kinds[function]}"]
        return [f"call 0 {function}"]


@pytest.fixture(scope="module")
def script_host(tmp_path_factory):
    from helpers import C_SOURCES, GCC, compile_c

    if GCC is None:
        pytest.skip("gcc is not installed: the C host cannot be compiled")
    return compile_c(C_SOURCES / "script_host.c", tmp_path_factory.mktemp("script_host") / "script_host")


def run_script(script_host, binary, lines, tmp_path, name, env=None):
    import subprocess

    path = tmp_path / f"{name}.script"
    path.write_text("\n".join(lines) + "\n")
    done = subprocess.run([str(script_host), str(binary), str(path)], capture_output=True, text=True,
                          env={} if env is None else env, timeout=600)
    assert done.returncode == 0, f"exit status {done.returncode}\n{done.stderr[-3000:]}"
    return done


@pytest.mark.parametrize("fmu", FMUS)
def test_every_function_from_every_state_in_a_c_host_with_an_empty_environment(unzipped, fmu, script_host,
                                                                               tmp_path):
    """The table test above, in one C process without Python and with an
    empty environment: every status the last call of each block returns is
    the table's, the calls that lead there return fmi2OK, the process ends with 0."""
    path, where = unzipped[fmu]
    script = Script(path, where)
    lines, blocks = list(script.lines), []
    for state in STATES:
        for function in ALLOWED:
            drive, exercise = script.drive_to(state), script.exercise(function, state)
            lines += ["new 0 0", *drive, *exercise, "free 0"]
            blocks.append((state, function, len(drive), len(exercise)))
    done = run_script(script_host, script.binary, lines, tmp_path, Path(fmu).stem)
    statuses = [line.split() for line in done.stdout.splitlines() if line.startswith("status ")]
    assert done.stdout.count("new 0 ok") == len(blocks), done.stderr[-2000:]
    wrong, k = [], 0
    for state, function, n_drive, n_exercise in blocks:
        drive, exercise = statuses[k:k + n_drive], statuses[k + n_drive:k + n_drive + n_exercise]
        k += n_drive + n_exercise
        for i, (_, name, status) in enumerate(drive):
            want = ERROR if (state == ERROR_STATE and i == n_drive - 1) else OK
            if STATUS_NAMES[status] != want:
                wrong.append(f"driving to {state}: {name} returned {status}")
        got, want = STATUS_NAMES[exercise[-1][2]], expected_status(fmu, function, state)
        if got != want:
            wrong.append(f"{function} in {state}: {got}, expected {want}")
    assert k == len(statuses)
    assert not wrong, "\n".join(wrong)


#: A host's plain environment: a PATH on which "python3" may be the system's
#: Python, another standard library than the libpython the FMU loads.
PLAIN_PATH = {"PATH": "/usr/bin:/bin"}


@pytest.mark.parametrize("fmu", FMUS)
def test_every_fmu_runs_in_a_c_host_whose_path_finds_another_python(unzipped, fmu, script_host, tmp_path):
    """fmuCheck and fmusim under ``env -i PATH=/usr/bin:/bin`` failed with
    "No module named '_struct'": the embedded interpreter took its home from
    the system's python3 on PATH.  The FMU gives Python its build's home."""
    import shutil

    system_python = shutil.which("python3", path=PLAIN_PATH["PATH"])
    path, where = unzipped[fmu]
    script = Script(path, where)
    lines = [*script.lines, "new 0 1", *script.drive_to(STEP_COMPLETE), script.exercise("fmi2GetReal", STEP_COMPLETE)[0],
             "call 0 fmi2Terminate", "free 0"]
    done = run_script(script_host, script.binary, lines, tmp_path, Path(fmu).stem, env=PLAIN_PATH)
    statuses = [line.split()[-1] for line in done.stdout.splitlines() if line.startswith("status ")]
    assert "new 0 ok" in done.stdout and statuses == ["OK"] * 6, (system_python, done.stdout, done.stderr[-2000:])


def test_the_containers_chatter_reaches_the_host_as_information(unzipped):
    """The container logs "Solver configure...." with status error while it
    succeeds; fmuCheck counted those as the FMU's warnings and errors.  A
    message logged during a call that returns fmi2OK reaches the host with
    status OK; an error of a failed call keeps its status."""
    raw = Raw(*unzipped[CLOSED_LOOP_FMU], logging_on=True)
    try:
        raw.drive_to(STEP_COMPLETE)
        assert any("Solver configure" in m for _, m in raw.messages), raw.messages
        assert all(status == OK for status, _ in raw.messages), raw.messages
        assert raw.call("fmi2DoStep", raw.t, -1.0, 1) == ERROR
        assert raw.messages[-1][0] == ERROR
    finally:
        raw.free()
