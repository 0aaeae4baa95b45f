"""The FMI 3.0 contract layer's exchange (fmus/native/contract3.c;
fmus/io_blocks.py): after initialization the host's fmi3Set*/fmi3Get* of
inputs and outputs are answered in C, and a run gives, to the bit, what the
same FMU gives with the exchange switched off in its slave
(``exchange.attach`` returning None), through steps, a slack cable (the
Boolean output), an FMU state taken in step mode and restored, and
fmi3Reset.  As tests/fmi/test_exchange.py does for FMI 2.0: pythonfmu3 runs the
FMU's Python in this interpreter, so patching the FMU's own copy of fmus/
reaches its instances."""
import math
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave

import build_fmus

H = 0.01
IDENTIFIER, PACKAGE = build_fmus.COMPONENTS["plant"]


@pytest.fixture(scope="module")
def plant(fmu_dir, tmp_path_factory):
    path = fmu_dir.parent / "fmus3" / f"{IDENTIFIER}.fmu"
    unzipped = extract(str(path), unzipdir=str(tmp_path_factory.mktemp("exchange3")))
    md = read_model_description(str(path))
    Plant(unzipped, md).free()  # imports the FMU's modules into this interpreter
    return unzipped, md


def slave_module():
    """The FMU's copy of fmus/fmi3_slave.py that its instances run."""
    return sys.modules[f"{PACKAGE}_fmi3.fmi3_slave"]


class Plant:
    def __init__(self, unzipped, md):
        self.slave = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName="exchange3")
        self.slave.instantiate(loggingOn=False)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
        self.flag = [self.vr["cable_slack"]]

    def initialize(self, **inputs):
        self.slave.enterInitializationMode(startTime=0.0)
        self.set(**inputs)
        self.slave.exitInitializationMode()

    def set(self, **values):
        if values:
            self.slave.setFloat64([self.vr[n] for n in values], list(values.values()))

    def get(self, *names):
        return self.slave.getFloat64([self.vr[n] for n in names])

    def step(self, k, **inputs):
        self.set(**inputs)
        self.slave.doStep(k * H, H)
        return np.array(self.slave.getFloat64(self.outputs)).tobytes() + bytes(self.slave.getBoolean(self.flag))

    def free(self):
        self.slave.freeInstance()


def thrust(k):
    """A thrust that pushes down for a while: the cable goes slack and snaps taut."""
    return -5.0 if 15 <= k < 25 else 13.0 + math.sin(0.3 * k)


def run(unzipped, md, steps=40):
    """Steps, a state taken at step 10 and restored at step 30 (the steps
    after it again), a reset and a second start: every output after each."""
    p = Plant(unzipped, md)
    try:
        p.initialize(u1=12.0)
        rows = []
        for k in range(steps):
            rows.append(p.step(k, u1=thrust(k), tau_y=0.01 * math.cos(0.2 * k)))
            if k == 10:
                state = p.slave.getFMUState()
                inputs = p.get("u1", "tau_y")
        p.slave.setFMUState(state)
        rows.append(np.array(p.get("u1", "tau_y")).tobytes() + np.array(inputs).tobytes())
        rows += [p.step(k, u1=thrust(k)) for k in range(11, 20)]
        p.slave.freeFMUState(state)
        p.slave.reset()
        p.initialize(u1=11.0)
        rows += [p.step(k, u1=thrust(k)) for k in range(5)]
        return rows
    finally:
        p.free()


def test_the_exchange_answers_the_steps_sets_and_gets_in_c(plant, monkeypatch):
    """Before initialization ends the slave's accessors are called (so the
    counting below reaches the FMU's instances); after it, a step's
    fmi3SetFloat64, fmi3GetFloat64 and fmi3GetBoolean call none of them."""
    calls = []
    cls = slave_module().ComponentSlave3
    for name in ("set_float64", "get_float64", "get_boolean"):
        original = getattr(cls, name)
        monkeypatch.setattr(cls, name, lambda self, *a, _f=original, _n=name: calls.append(_n) or _f(self, *a))
    p = Plant(*plant)
    try:
        p.slave.enterInitializationMode(startTime=0.0)
        p.set(u1=12.0)
        p.get("u1")
        assert calls[-2:] == ["set_float64", "get_float64"]
        p.slave.exitInitializationMode()
        del calls[:]
        for k in range(5):
            p.step(k, u1=thrust(k))
        assert p.get("u1") == [thrust(4)]
        assert calls == []
    finally:
        p.free()


def test_runs_with_and_without_the_exchange_are_equal_to_the_bit(plant, monkeypatch):
    with_it = run(*plant)
    refused = []
    monkeypatch.setattr(slave_module().io_blocks, "attach", lambda *args, **kwargs: refused.append(args[1]))
    without_it = run(*plant)
    assert refused == [IDENTIFIER, IDENTIFIER]  # the second run went without it (twice: after the reset too)
    assert len(set(with_it)) > 1
    assert with_it == without_it
