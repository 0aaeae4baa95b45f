"""A serialized FMU state is data (fmus/fmu_state.py): bytes from elsewhere
are refused at deserialization, with the reason, or restored; they never
run code and never crash the host.

- the exploits that ran ``touch`` through earlier builds' unpickler (a
  pickle calling ``os.system`` through ``uuid``'s or numpy's module
  attributes), alone and behind a valid C frame, are refused through the
  real FMUs' C API, and the file is never made;
- 10,000 random and mutated states per FMU (FMI 2.0 and 3.0) through the
  slave's parser, a few hundred of them the whole way (model rebuilt, set,
  stepped from), with Python's audit hooks watching for code being run
  (tests/state_fuzz.py, in a child process);
- a few hundred per FMU through the C API (fmpy), in a child process;
- a state is refused at once (fmi2DeSerializeFMUstate returns fmi2Error),
  and non-finite times are refused, in the C frame and in the state.
"""
import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import FMU2Slave, fmi2CallbackLoggerTYPE

from fmus import build
from state_fuzz import exploits, fnv1a

HERE = Path(__file__).parents[1]  # tests/
ROOT = HERE.parent
FRAME = 112  # the C layer's frame (fmus/native/contract_common.h, Header)


#: componentEnvironment -> the messages of that FMU2Logged instance.
_MESSAGES = {}


def _dispatch_log(env, name, status, category, message):
    messages = _MESSAGES.get(env)
    if messages is not None:
        messages.append(message.decode())
    else:  # an instance on fmpy's default callbacks: fmpy's own printing
        printLogMessage(env, name, status, category, message)


#: The one logger every FMU2Logged instance gives fmpy's formatting proxy
#: (fmpy.logging.addLoggerProxy), alive as long as the process: the proxy
#: keeps the last logger it was given, for the whole process, without holding
#: it, and fmpy's default callbacks log through the proxy too.  A logger of
#: an instance's own, freed with the instance, would then be called by the
#: next FMU that logs on fmpy's default callbacks, and crash the process
#: inside that FMU's fmi2 call.
_LOG = fmi2CallbackLoggerTYPE(_dispatch_log)


class FMU2Logged(FMU2Slave):
    """An FMU2Slave whose messages land in ``self.messages`` (fmpy's default
    logger prints them, which a test cannot read reliably in a whole run).
    fmpy picks the FMI functions by the class name's prefix: FMU2."""

    def instantiate(self, visible=False, callbacks=None, loggingOn=False):
        from ctypes import byref

        from fmpy import calloc, free
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions
        from fmpy.logging import addLoggerProxy

        self.messages = []
        _MESSAGES[id(self)] = self.messages
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _LOG
        self._callbacks.componentEnvironment = id(self)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self._callbacks))
        return super().instantiate(visible=visible, callbacks=self._callbacks, loggingOn=loggingOn)

    def freeInstance(self):
        super().freeInstance()
        _MESSAGES.pop(id(self), None)


def child(*args, timeout=600):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HERE), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, str(HERE / "state_fuzz.py"), *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=str(ROOT))
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_ten_thousand_mutated_states_per_fmu_are_refused_or_restored_and_never_run_code():
    result = child("parser", "10000", "29")
    assert result["events"] == [] and not result["ran"]
    assert len(result["counts"]) == 2 * len(build.COMPONENTS)
    for name, counts in result["counts"].items():
        assert counts["refused"] + counts["restored"] == 10000, name
        # the mutants reach both answers, and some get all the way to a model that steps
        assert counts["refused"] > 1000 and counts["restored"] > 1000 and counts["whole_restored"] > 5, (name, counts)


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_mutated_states_through_the_c_api_are_refused_or_restored(fmu_dir, fmu3_dir, fmi):
    result = child("capi", str(fmu_dir if fmi == "2" else fmu3_dir), "120" if fmi == "2" else "40", "7")
    assert not result["ran"]
    assert len(result["counts"]) == len(build.COMPONENTS)
    for name, counts in result["counts"].items():
        assert counts["refused"] > 0 and counts["restored"] > 0, (name, counts)



@pytest.fixture(scope="module")
def fmu3_dir(fmu_dir):
    return fmu_dir.parent / "fmus3"

def test_an_instance_logged_here_leaves_fmpys_default_logger_working(fmu_dir, tmp_path):
    """An FMU2Logged instance, freed and collected, then fmpy's simulate_fmu
    on its default callbacks of the plant with a parameter it refuses: the
    refusal reaches fmpy's printing logger and simulate_fmu raises with
    fmi2Error (with a logger of the instance's own, fmpy's proxy called it
    after it was freed, and the process crashed inside
    fmi2ExitInitializationMode).  In a child process, so that a crash fails
    this test and not the run."""
    path = fmu_dir / "QuadPayloadPlant.fmu"
    code = ("import gc, fmpy\n"
            "from fmpy import extract, read_model_description\n"
            "from fmpy.fmi1 import FMICallException\n"
            "from test_state_security import FMU2Logged\n"
            f"path = {str(path)!r}\n"
            "md = read_model_description(path)\n"
            f"slave = FMU2Logged(guid=md.guid, unzipDirectory=extract(path, {str(tmp_path / 'logged')!r}),\n"
            "                   modelIdentifier=md.coSimulation.modelIdentifier, instanceName='logged')\n"
            "slave.instantiate()\n"
            "slave.freeInstance()\n"
            "del slave\n"
            "gc.collect()\n"
            "try:\n"
            "    fmpy.simulate_fmu(path, stop_time=0.05, start_values={'m_l': -1.0})\n"
            "except FMICallException as error:\n"
            "    print('status', error.status)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HERE), str(Path(__file__).parent),
                                                        os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env,
                          cwd=str(ROOT))
    assert done.returncode == 0, (done.returncode, done.stderr[-3000:])
    assert done.stdout.strip().splitlines()[-1] == "status 3", done.stdout  # fmi2Error
    assert "m_l must be >= 0, got -1.0" in done.stdout, done.stdout


@pytest.fixture(scope="module")
def plant(fmu_dir, tmp_path_factory):
    path = fmu_dir / "QuadPayloadPlant.fmu"
    md = read_model_description(str(path))
    return md, extract(str(path), unzipdir=str(tmp_path_factory.mktemp("security")))


def started(md, unzipped):
    slave = FMU2Logged(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="security")
    slave.instantiate(loggingOn=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    for k in range(3):
        slave.doStep(0.01 * k, 0.01)
    return slave


def framed(head, payload):
    """``payload`` behind the C frame of a real state ``head``, its length and checksum recomputed
    (a checksum is no signature: anyone can compute it)."""
    return head[:FRAME - 16] + struct.pack("<QQ", len(payload), fnv1a(payload)) + payload


def test_the_exploits_are_refused_at_deserialization_and_run_nothing(plant, tmp_path):
    md, unzipped = plant
    marker = tmp_path / "ran"
    slave = started(md, unzipped)
    try:
        good = slave.getFMUstate()
        head = slave.serializeFMUstate(good)[:FRAME]
        for exploit in exploits(marker):
            for data in (exploit, framed(head, exploit)):
                with pytest.raises(FMICallException):
                    slave.deSerializeFMUstate(data)
        slave.setFMUstate(good)  # the instance is whole: it restores its own state and steps on
        slave.doStep(0.03, 0.01)
        slave.freeFMUstate(good)
    finally:
        slave.freeInstance()
    assert not marker.exists()


def test_a_refused_state_says_why_at_once(plant):
    """fmi2DeSerializeFMUstate returns fmi2Error with the parser's reason;
    no state is handed out to be refused later at set."""
    md, unzipped = plant
    from ctypes import byref, c_char, c_void_p

    slave = started(md, unzipped)
    try:
        good = slave.getFMUstate()
        data = slave.serializeFMUstate(good)
        # a boolean port set to 2, the frame recomputed
        payload = bytes(data[FRAME:])
        offset = _offset_of(_layout(), "cable_slack")
        bad = framed(bytes(data[:FRAME]), payload[:offset] + b"\x02" + payload[offset + 1:])
        state = c_void_p()
        buffer = (c_char * len(bad)).from_buffer_copy(bad)
        with pytest.raises(FMICallException) as refused:
            slave.fmi2DeSerializeFMUstate(slave.component, buffer, len(bad), byref(state))
        assert refused.value.status == 3 and not state.value  # fmi2Error, nothing handed out
        assert ("fmi2DeSerializeFMUstate: not a state of this FMU: cable_slack is a boolean and must be 0 or 1, "
                "got 2") in slave.messages[-1]
        slave.setFMUstate(good)
        slave.freeFMUstate(good)
    finally:
        slave.freeInstance()


def _layout():
    from fmus.fmi_slave import slave_of
    from fmus.registry import component_class

    return slave_of(component_class("QuadPayloadPlant"))._state_layout()


def _offset_of(layout, name):
    from fmus.fmu_state import HEADER_SIZE

    at = HEADER_SIZE
    for field in layout.fields:
        if field.name == name:
            return at
        at += field.size
    raise KeyError(name)


def test_non_finite_times_are_refused_in_the_frame_and_in_the_state(plant):
    md, unzipped = plant
    slave = started(md, unzipped)
    try:
        good = slave.getFMUstate()
        data = slave.serializeFMUstate(good)
        # the frame's start and next times (doubles after magic, GUID, state and reserved)
        for at in (80, 88):
            for value in (math.nan, math.inf):
                bad = bytearray(data)
                bad[at:at + 8] = struct.pack("<d", value)
                with pytest.raises(FMICallException):
                    slave.deSerializeFMUstate(bytes(bad))
        payload = bytes(data[FRAME:])
        offset = _offset_of(_layout(), "start_time")
        for value in (math.nan, -math.inf):
            bad = payload[:offset] + struct.pack("<d", value) + payload[offset + 8:]
            with pytest.raises(FMICallException):
                slave.deSerializeFMUstate(framed(data[:FRAME], bad))
        state = slave.deSerializeFMUstate(data)  # the untouched bytes are a state
        slave.setFMUstate(state)
        slave.freeFMUstate(state)
        slave.freeFMUstate(good)
    finally:
        slave.freeInstance()


def test_no_fmu_carries_pickle(fmu_dir, tmp_path):
    """No module of any FMU imports pickle (or copyreg, marshal, shelve)."""
    import zipfile

    for path in sorted(fmu_dir.glob("*.fmu")):
        with zipfile.ZipFile(path) as archive:
            for name in archive.namelist():
                if name.endswith(".py"):
                    text = archive.read(name).decode()
                    for module in ("pickle", "copyreg", "marshal", "shelve"):
                        assert f"import {module}" not in text, (path.name, name, module)


def test_a_state_round_trips_through_its_layout_bit_for_bit():
    """In the slave, get, serialize, deserialize and set give the same bytes
    again, before and after initialization, FMI 2.0 and 3.0."""
    import tempfile

    from state_fuzz import slaves, valid_states

    for name, cls in slaves():
        slave, before, after = valid_states(cls, tempfile.mkdtemp())
        for data in (before, after):
            assert cls._fmu_state_from_bytes(data) == data, name
            slave._set_fmu_state(data)
            assert slave._get_fmu_state() == data, name
