"""FMU state (fmi2GetFMUstate, fmi2SetFMUstate, serialization) on every
component: the state saved is the whole internal state (the component's
declaration, fmus/fmu_state.py), so that stepping on from a restored state
repeats the original run to the bit.

Each run drives the FMU's Real inputs with signals that change every step
(the plant's thrust goes negative for a while, so that its cable goes slack
and snaps taut between the two points), with the sensor and wind noise on."""

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmus import build
from helpers import input_waves, real_outputs

COMPONENTS = list(build.COMPONENTS)
T1_STEPS, T2_STEPS, H = 10, 60, 0.01


def inputs_at(k, md):
    """Input values for step k: each input its start plus a wave of its own
    (:func:`helpers.input_waves`), and a plant's thrust pushing down for a while."""
    values = input_waves(k, md)
    if md.coSimulation.modelIdentifier.startswith("QuadPayloadPlant"):
        thrust = next(v.valueReference for v in md.modelVariables if v.name in ("u1", "f_z") and v.causality == "input")
        if 15 <= k < 25:
            values[thrust] = -5.0  # pushing down: the cable goes slack
    return values


class Run:
    def __init__(self, path, unzipped, md):
        self.md = md
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName="state")
        self.slave.instantiate(loggingOn=False)
        self.outputs = [v.valueReference for v in real_outputs(md)]
        self.booleans = [v.valueReference for v in md.modelVariables
                         if v.causality == "output" and v.type == "Boolean"]

    def initialize(self):
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if self.md.coSimulation.modelIdentifier.startswith("ReferenceTrajectory"):
            # it reads its inputs (the start position) at the start only: set them before it ends
            values = inputs_at(0, self.md)
            self.slave.setReal(list(values), list(values.values()))
        self.slave.exitInitializationMode()

    def step(self, k):
        values = inputs_at(k, self.md)
        if values:
            self.slave.setReal(list(values), list(values.values()))
        self.slave.doStep(k * H, H)
        reals = np.array(self.slave.getReal(self.outputs))
        flags = self.slave.getBoolean(self.booleans) if self.booleans else []
        return reals.tobytes() + bytes(flags)

    def steps(self, first, last):
        return [self.step(k) for k in range(first, last)]

    def free(self):
        self.slave.freeInstance()


@pytest.fixture(scope="module")
def built(fmu_dir, tmp_path_factory):
    where = tmp_path_factory.mktemp("state")
    out = {}
    for component, (identifier, _) in build.COMPONENTS.items():
        path = fmu_dir / f"{identifier}.fmu"
        out[component] = (path, extract(str(path), unzipdir=str(where / identifier)), read_model_description(str(path)))
    return out


@pytest.mark.parametrize("component", COMPONENTS)
def test_a_restored_state_repeats_the_run_to_the_bit(built, component):
    path, unzipped, md = built[component]
    run = Run(path, unzipped, md)
    try:
        run.initialize()
        run.steps(0, T1_STEPS)
        saved = run.slave.getFMUstate()
        first = run.steps(T1_STEPS, T2_STEPS)
        run.slave.setFMUstate(saved)
        again = run.steps(T1_STEPS, T2_STEPS)
        run.slave.freeFMUstate(saved)
    finally:
        run.free()
    assert len(set(first)) > 1, "the outputs must change over the steps compared"
    assert again == first


@pytest.mark.parametrize("component", COMPONENTS)
def test_a_serialized_state_repeats_the_run_in_another_instance(built, component):
    path, unzipped, md = built[component]
    run = Run(path, unzipped, md)
    try:
        run.initialize()
        run.steps(0, T1_STEPS)
        saved = run.slave.getFMUstate()
        data = run.slave.serializeFMUstate(saved)
        run.slave.freeFMUstate(saved)
        first = run.steps(T1_STEPS, T2_STEPS)
    finally:
        run.free()
    other = Run(path, unzipped, md)
    try:
        # a fresh instance, never initialized: the state carries the state machine's state too
        state = other.slave.deSerializeFMUstate(data)
        other.slave.setFMUstate(state)
        other.slave.freeFMUstate(state)
        again = other.steps(T1_STEPS, T2_STEPS)
    finally:
        other.free()
    assert again == first


def test_the_plant_state_carries_the_cable_through_a_slack_episode(built):
    """Saved while the cable is slack, restored after it snapped taut: the
    run repeats, the slack flags included (the cable's mode and guards are
    in the state)."""
    path, unzipped, md = built["plant"]
    slack = next(v.valueReference for v in md.modelVariables if v.name == "cable_slack")
    run = Run(path, unzipped, md)
    try:
        run.initialize()
        flags = []
        for k in range(0, 20):
            run.step(k)
            flags.append(run.slave.getBoolean([slack])[0])
        assert flags[-1], "the cable must be slack where the state is saved"
        saved = run.slave.getFMUstate()
        first = run.steps(20, T2_STEPS)
        later = run.slave.getBoolean([slack])[0]
        run.slave.setFMUstate(saved)
        again = run.steps(20, T2_STEPS)
    finally:
        run.free()
    assert not later, "the cable must be taut again at the end"
    assert again == first


def test_bytes_that_are_no_state_are_refused_with_the_reason():
    """The serialized bytes come back from the host: a slave reads them as
    its declared layout or refuses them, saying why (fmus/fmu_state.py); a
    pickle is no state (tests/fmi/test_state_security.py tries the exploits)."""
    import os
    import pickle

    from fmus.fmi_slave import slave_of
    from fmus.registry import component_class

    slave = slave_of(component_class("QuadPayloadPlant"))
    exploit = pickle.dumps((os.system, "touch /tmp/x" + " " * 200))
    assert slave._fmu_state_from_bytes(exploit) == "not a state of a quadpayload-fmi FMU (wrong magic)"
    assert slave._fmu_state_from_bytes(b"") == "0 bytes are too few for a state's header (116)"


@pytest.mark.parametrize("component", COMPONENTS)
def test_state_round_trips_in_a_c_host_with_an_empty_environment(built, component, tmp_path):
    """In a C process without Python: the state saved at t1, serialized, the
    run to t2; the state set back, the run to t2 again; a second instance
    deserializing the bytes, the run to t2 a third time.  All three are
    fmpy's run of the same calls, to the bit."""
    from test_fmi_contract import Script, run_script
    from helpers import C_SOURCES, GCC, compile_c

    if GCC is None:
        pytest.skip("gcc is not installed: the C host cannot be compiled")
    host = compile_c(C_SOURCES / "script_host.c", tmp_path / "script_host")
    path, unzipped, md = built[component]
    script = Script(path, unzipped)
    outputs = [v.valueReference for v in real_outputs(md)]
    read = f"call {{i}} fmi2GetReal {len(outputs)} {' '.join(map(str, outputs))}"

    def steps(i, first, last):
        lines = []
        for k in range(first, last):
            values = inputs_at(k, md)
            if values:
                lines.append(f"call {i} fmi2SetReal {len(values)} {' '.join(map(str, values))} "
                             f"{' '.join(repr(v) for v in values.values())}")
            lines += [f"call {i} fmi2DoStep {k * H!r} {H!r}", read.format(i=i)]
        return lines

    start = []  # as Run.initialize: the trajectory's start position set in initialization
    if md.coSimulation.modelIdentifier.startswith("ReferenceTrajectory"):
        values = inputs_at(0, md)
        start = [f"call 0 fmi2SetReal {len(values)} {' '.join(map(str, values))} "
                 f"{' '.join(repr(v) for v in values.values())}"]
    lines = [*script.lines, "new 0 0", "call 0 fmi2SetupExperiment", "call 0 fmi2EnterInitializationMode",
             *start, "call 0 fmi2ExitInitializationMode", *steps(0, 0, T1_STEPS), "call 0 fmi2GetFMUstate 0",
             "call 0 fmi2SerializeFMUstate 0", *steps(0, T1_STEPS, T2_STEPS), "call 0 fmi2SetFMUstate 0",
             *steps(0, T1_STEPS, T2_STEPS), "free 0", "new 1 0", "call 1 fmi2DeSerializeFMUstate 0",
             "call 1 fmi2SetFMUstate 0", *steps(1, T1_STEPS, T2_STEPS), "call 1 fmi2FreeFMUstate 0", "free 1"]
    done = run_script(host, script.binary, lines, tmp_path, component)
    assert all(line.endswith(" OK") for line in done.stdout.splitlines() if line.startswith("status ")), \
        done.stderr[-2000:]
    values = [np.array([float.fromhex(x) for x in line.split()[1:]]).tobytes()
              for line in done.stdout.splitlines() if line.startswith("values")]
    n = T2_STEPS - T1_STEPS
    first, again, other = values[T1_STEPS:T1_STEPS + n], values[T1_STEPS + n:T1_STEPS + 2 * n], values[-n:]
    run = Run(path, unzipped, md)
    try:
        run.initialize()
        run.steps(0, T1_STEPS)
        reference = []
        for k in range(T1_STEPS, T2_STEPS):
            run.step(k)
            reference.append(np.array(run.slave.getReal(run.outputs)).tobytes())
    finally:
        run.free()
    assert len(values) == T1_STEPS + 3 * n
    assert first == again == other
    assert first == reference
