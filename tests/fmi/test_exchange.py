"""The contract layer's exchange (fmus/native/contract.c, "The exchange";
fmus/io_blocks.py): after initialization the host's fmi2Set*/fmi2Get* of
inputs and outputs are answered in C, and every path that moves values
between the C blocks and the slave (initialization, steps, failures, FMU
state, fmi2Reset, calls that mix parameters with exchanged variables) gives
what an FMU without the exchange gives.

The reference for "what the FMU gives without it" is the same FMU with the
exchange switched off in its slave (``io_blocks.attach`` returning None), run
in the same process: pythonfmu runs the FMU's Python in this interpreter, so
patching the modules the FMU imported (its own copy of fmus/, under its
package name) reaches its instances."""
import math
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmus import build

H = 0.01


IDENTIFIER, PACKAGE = build.COMPONENTS["plant"]


@pytest.fixture(scope="module")
def plant(fmu_dir, tmp_path_factory):
    path = fmu_dir / f"{IDENTIFIER}.fmu"
    unzipped = extract(str(path), unzipdir=str(tmp_path_factory.mktemp("exchange")))
    md = read_model_description(str(path))
    Plant(unzipped, md).free()  # imports the FMU's modules into this interpreter
    return unzipped, md


def slave_module():
    """The FMU's copy of fmus/fmi_slave.py that its instances run."""
    return sys.modules[f"{PACKAGE}.fmi_slave"]


class Plant:
    def __init__(self, unzipped, md):
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName="exchange")
        self.slave.instantiate(loggingOn=False)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.flag = [self.vr["cable_slack"]]

    def initialize(self, **inputs):
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.set(**inputs)
        self.slave.exitInitializationMode()

    def set(self, **values):
        if values:
            self.slave.setReal([self.vr[n] for n in values], list(values.values()))

    def get(self, *names):
        return self.slave.getReal([self.vr[n] for n in names])

    def step(self, k, **inputs):
        self.set(**inputs)
        self.slave.doStep(k * H, H)
        return np.array(self.slave.getReal(self.outputs)).tobytes() + bytes(self.slave.getBoolean(self.flag))

    def free(self):
        self.slave.freeInstance()


def thrust(k):
    """A thrust that pushes down for a while: the cable goes slack and snaps taut."""
    return -5.0 if 15 <= k < 25 else 13.0 + math.sin(0.3 * k)


def run(unzipped, md, steps=40):
    p = Plant(unzipped, md)
    try:
        p.initialize(u1=12.0)
        return [p.step(k, u1=thrust(k), tau_y=0.01 * math.cos(0.2 * k)) for k in range(steps)]
    finally:
        p.free()


def test_the_exchange_answers_the_steps_sets_and_gets_in_c(plant, monkeypatch):
    """Before initialization ends the slave's accessors are called (so the
    counting below reaches the FMU's instances); after it, a step's
    fmi2SetReal, fmi2GetReal and fmi2GetBoolean call none of them."""
    calls = []
    cls = slave_module().ComponentSlave
    for name in ("set_real", "get_real", "get_boolean"):
        original = getattr(cls, name)
        monkeypatch.setattr(cls, name, lambda self, *a, _f=original, _n=name: calls.append(_n) or _f(self, *a))
    p = Plant(*plant)
    try:
        p.slave.setupExperiment(startTime=0.0)
        p.slave.enterInitializationMode()
        p.set(u1=12.0)
        p.get("u1")
        assert calls == ["set_real", "get_real"]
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
    monkeypatch.setattr(slave_module().io_blocks, "attach", lambda *args: refused.append(args[1]))
    without_it = run(*plant)
    assert refused == [IDENTIFIER]  # the second run did go without it
    assert len(set(with_it)) > 1
    assert with_it == without_it


def test_a_get_that_mixes_parameters_inputs_and_outputs(plant):
    p = Plant(*plant)
    try:
        p.initialize(u1=12.5)
        p.step(0, u1=12.5)
        names = ("m_Q", "x_Q", "u1", "l", "z_Q", "tau_y")
        mixed = p.get(*names)
        assert mixed == [p.get(n)[0] for n in names]
        assert mixed[2] == 12.5 and mixed[5] == 0.0
        assert mixed[0] == float(next(v.start for v in plant[1].modelVariables if v.name == "m_Q"))
    finally:
        p.free()


def test_an_fmu_state_carries_the_inputs_set_in_c(plant):
    """Saved after u1 = 14 was set (in the exchange only), restored after u1 =
    9 was set: u1 reads 14 again and the next steps are those of u1 = 14."""
    p = Plant(*plant)
    try:
        p.initialize(u1=12.0)
        p.step(0, u1=12.0)
        p.set(u1=14.0)
        saved = p.slave.getFMUstate()
        first = [p.step(k) for k in range(1, 6)]
        p.set(u1=9.0)
        p.slave.setFMUstate(saved)
        assert p.get("u1") == [14.0]
        again = [p.step(k) for k in range(1, 6)]
        p.slave.freeFMUstate(saved)
    finally:
        p.free()
    assert again == first


def test_a_state_from_initialization_mode_detaches_the_exchange(plant, monkeypatch):
    """Restoring a state saved in initialization mode goes back to setting the
    inputs in the slave; the run from there equals a fresh one without the
    exchange."""
    refused = []
    monkeypatch.setattr(slave_module().io_blocks, "attach", lambda *args: refused.append(args[1]))
    reference = Plant(*plant)
    try:
        reference.initialize(u1=11.0)
        expected = [reference.step(k, u1=thrust(k)) for k in range(30)]
    finally:
        reference.free()
    monkeypatch.undo()
    assert refused == [IDENTIFIER]
    p = Plant(*plant)
    try:
        p.slave.setupExperiment(startTime=0.0)
        p.slave.enterInitializationMode()
        p.set(u1=3.0)
        saved = p.slave.getFMUstate()
        p.slave.exitInitializationMode()
        p.step(0, u1=20.0)
        p.slave.setFMUstate(saved)
        assert p.get("u1") == [3.0]
        p.set(u1=11.0)
        p.slave.exitInitializationMode()
        got = [p.step(k, u1=thrust(k)) for k in range(30)]
        p.slave.freeFMUstate(saved)
    finally:
        p.free()
    assert got == expected


def test_reset_goes_back_to_the_start_values(plant):
    """After fmi2Reset the inputs are the modelDescription's start values
    again (not the last set), and a second run repeats the first."""
    unzipped, md = plant
    start = float(next(v.start for v in md.modelVariables if v.name == "u1"))
    p = Plant(unzipped, md)
    try:
        p.initialize(u1=12.0)
        first = [p.step(k, u1=thrust(k)) for k in range(30)]
        p.slave.reset()
        p.initialize()
        assert p.get("u1") == [start] != [thrust(29)]
        p.slave.reset()
        p.initialize(u1=12.0)
        again = [p.step(k, u1=thrust(k)) for k in range(30)]
    finally:
        p.free()
    assert again == first
