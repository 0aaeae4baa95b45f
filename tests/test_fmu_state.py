"""FMU state (fmi2GetFMUstate, fmi2SetFMUstate, serialization) on every
component: the state saved is the whole internal state, so that stepping on
from a restored state repeats the original run to the bit.

Each run drives the FMU's Real inputs with signals that change every step
(the plant's thrust goes negative for a while, so that its cable goes slack
and snaps taut between the two points), with the sensor and wind noise on."""
import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import build_fmus

COMPONENTS = list(build_fmus.COMPONENTS)
T1_STEPS, T2_STEPS, H = 10, 60, 0.01


def inputs_at(k, md):
    """Input values for step k: each input its start plus a wave of its own."""
    values = {}
    for i, v in enumerate(x for x in md.modelVariables if x.causality == "input" and x.type == "Real"):
        start = float(v.start or 0.0)
        values[v.valueReference] = start + (0.2 + 0.1 * abs(start)) * math.sin(0.37 * k + i)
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
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.booleans = [v.valueReference for v in md.modelVariables
                         if v.causality == "output" and v.type == "Boolean"]

    def initialize(self):
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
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
    for component, (identifier, _) in build_fmus.COMPONENTS.items():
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


def test_an_unpickler_refuses_what_no_state_holds():
    """The serialized bytes come back from the host: unpickling them must not
    be a way to run code (a state holds builtins, numpy and the FMU's classes)."""
    import os
    import pickle

    from fmus.fmi_slave import ComponentSlave

    assert ComponentSlave._fmu_state_from_bytes(pickle.dumps(os.system)) is None
    state = {"x": np.arange(3.0), "rng": np.random.default_rng(3), "n": {1, 2}}
    back = ComponentSlave._fmu_state_from_bytes(ComponentSlave._fmu_state_to_bytes(state))
    assert back["x"].tolist() == [0.0, 1.0, 2.0] and back["n"] == {1, 2}
    assert back["rng"].random() == np.random.default_rng(3).random()
