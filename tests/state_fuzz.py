"""Fuzzing of FMU states, run as a child process by tests/fmi/test_state_security.py
(so that a crash fails that test, not the suite, and the audit hook below
stays out of the test session).

``python state_fuzz.py parser N SEED``: for every component's FMI 2.0 and
FMI 3.0 slave, N random and mutated states through the slave's parser (the
layout), and the first few hundred through the whole deserialization (the
model rebuilt) and, if accepted, set into an instance that then steps.
``python state_fuzz.py capi FOLDER N SEED``: N mutated states per FMU of
FOLDER through its C API (fmpy), each refused with fmi2Error or restored.

Every Python audit event that would mean code run from the bytes
(``os.system``, ``subprocess.Popen``, ``exec``, ``pickle.find_class``,
``marshal.loads``, ``os.exec``/``spawn``/``posix_spawn``, ``ctypes``) is
counted while the states are read.  Prints one JSON line of counts.
"""
import json
import math
import os
import pickle
import random
import struct
import sys
import tempfile

WATCHED = ("os.system", "subprocess.Popen", "exec", "compile", "pickle.find_class", "marshal.loads", "os.exec",
           "os.spawn", "os.posix_spawn", "os.fork", "ctypes.dlopen", "ctypes.dlsym", "import")
EVENTS = []
#: how many of each FMU's mutants go the whole way (deserialized, set, stepped from)
WHOLE = 150
WATCHING = [False]


def _hook(event, args):
    if WATCHING[0] and event.startswith(WATCHED):
        EVENTS.append(event)
        if os.environ.get("STATE_FUZZ_TRACE"):
            import traceback
            WATCHING[0] = False
            traceback.print_stack()
            WATCHING[0] = True


def exploits(marker):
    """Pickles that run ``touch marker`` when unpickled by an unpickler that
    allows whole modules (uuid's and numpy's attributes reach os.system)."""
    command = f"touch {marker}".encode()

    def call(module, name):
        m, n = module.encode(), name.encode()
        return (b"\x80\x04\x8c" + bytes([len(m)]) + m + b"\x8c" + bytes([len(n)]) + n + b"\x93\x8c"
                + bytes([len(command)]) + command + b"\x85R.")
    return [call("uuid", "os.system"), call("numpy", "ctypeslib.os.system"), call("enum", "sys.modules"),
            call("collections", "_sys.modules"), call("copyreg", "__builtins__"),
            call("numpy", "testing._private.utils.os.system"), pickle.dumps(os.system, protocol=4)]


def mutants(valid, others, layout, n, rng, marker):
    """``n`` byte strings: random bytes, and ``valid`` mutated (bytes changed,
    cut, extended, fields set to NaN, infinities, out-of-range integers,
    another FMU's header or state, the exploits)."""
    header = valid[:len(valid) - layout.body.size]
    offsets, at = [], len(header)
    for field in layout.fields:
        offsets.append((at, field.size))
        at += field.size
    specials = [struct.pack("<d", x) for x in (math.nan, math.inf, -math.inf, 1e308, -0.0)] + [
        struct.pack("<q", x) for x in (-1, 2, 2 ** 62, -2 ** 63)] + [b"\x02", b"\xff", b"\x00" * 16]
    bad = exploits(marker)
    out = []
    for i in range(n):
        kind = i % 8
        data = bytearray(valid)
        if kind == 0:
            out.append(rng.randbytes(rng.randrange(0, 2 * len(valid))))
            continue
        if kind in (1, 2):  # bytes changed in the body
            for _ in range(rng.randrange(1, 9)):
                data[rng.randrange(len(header), len(data))] = rng.getrandbits(8)
        elif kind == 3:  # bytes changed anywhere, the header too
            for _ in range(rng.randrange(1, 4)):
                data[rng.randrange(len(data))] = rng.getrandbits(8)
        elif kind == 4:  # cut or extended
            cut = rng.randrange(len(data) + 16)
            data = data[:cut] if cut < len(data) else data + rng.randbytes(cut - len(data))
        elif kind in (5, 6):  # a field set to a value at the edge of its kind
            offset, size = rng.choice(offsets) if offsets else (rng.randrange(len(header), len(data)), 8)
            value = rng.choice(specials)[:size]
            data[offset:offset + len(value)] = value
        else:  # another FMU's header, another FMU's state, an exploit, or the exploit behind our header
            choice = rng.randrange(4)
            if choice == 0 and others:
                other = rng.choice(others)
                data = bytearray(other[:len(header)]) + data[len(header):]
            elif choice == 1 and others:
                data = bytearray(rng.choice(others))
            elif choice == 2:
                data = bytearray(rng.choice(bad))
            else:
                payload = rng.choice(bad)
                data = bytearray(header[:-8] + struct.pack("<Q", len(payload)) + payload)
        out.append(bytes(data))
    return out


def slaves():
    from fmus.fmi3_slave import slave3_of
    from fmus.fmi_slave import slave_of
    from fmus.registry import COMPONENTS, component_class

    for identifier, _ in COMPONENTS.values():
        component = component_class(identifier)
        yield from ((f"{identifier} (FMI {v})", make(component)) for v, make in (("2.0", slave_of), ("3.0", slave3_of)))


def valid_states(cls, where):
    """A state from before initialization and one after a few steps."""
    slave = cls(instance_name="fuzz", resources=where, visible=False)
    before = slave._get_fmu_state()
    if hasattr(slave, "setup_experiment"):
        slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    for k in range(5):
        slave.do_step(0.01 * k, 0.01)
    return slave, before, slave._get_fmu_state()


def parser(n, seed):
    where = tempfile.mkdtemp()
    marker = os.path.join(where, "ran")
    rng = random.Random(seed)
    found = [(name, cls, *valid_states(cls, where)) for name, cls in slaves()]
    states = [s for _, _, _, before, after in found for s in (before, after)]
    counts = {}
    for name, cls, slave, before, after in found:
        layout = cls._state_layout()
        others = [s for s in states if s not in (before, after)]
        refused = restored = whole = 0
        for i, data in enumerate(mutants(after if rng.random() < 0.8 else before, others, layout, n, rng, marker)):
            WATCHING[0] = True  # reading the bytes (not the step after, no part of reading them)
            try:
                layout.parse(data)
                restored += 1
            except ValueError:  # StateError
                refused += 1
            WATCHING[0] = False
            if i < WHOLE:  # the whole deserialization, and the state set and stepped from
                WATCHING[0] = True
                answer = cls._fmu_state_from_bytes(data)
                assert isinstance(answer, (str, bytes)), (name, type(answer))
                if isinstance(answer, bytes):
                    whole += 1
                    slave.log_queue.clear()
                    slave._set_fmu_state(answer)
                    WATCHING[0] = False
                    assert not any("internal error in" in str(m) and "Set" in str(m) for m in slave.log_queue), name
                    slave.do_step(0.05, 0.01)
                WATCHING[0] = False
        # the instance still restores a valid state and steps from it
        slave._set_fmu_state(after)
        counts[name] = {"refused": refused, "restored": restored, "whole_restored": whole}
    print(json.dumps({"counts": counts, "events": sorted(set(EVENTS)), "ran": os.path.exists(marker)}))


def capi(folder, n, seed):
    """Through each FMU's C API (FMI 2.0 or 3.0, as the folder's FMUs are): the C frame (magic, GUID, times,
    length, checksum) is recomputed around each mutated state, so that
    every mutant reaches the FMU's own parser."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    where = tempfile.mkdtemp()
    marker = os.path.join(where, "ran")
    rng = random.Random(seed)
    counts = {}
    for path in sorted(p for p in os.listdir(folder) if p.endswith(".fmu") and "ClosedLoop" not in p):
        md = read_model_description(os.path.join(folder, path))
        unzipped = extract(os.path.join(folder, path), unzipdir=os.path.join(where, path[:-4]))
        fmi3 = md.fmiVersion.startswith("3")
        slave = (FMU3Slave if fmi3 else FMU2Slave)(guid=md.guid, unzipDirectory=unzipped, instanceName="fuzz",
                                                   modelIdentifier=md.coSimulation.modelIdentifier)
        slave.instantiate()
        if fmi3:
            slave.enterInitializationMode(startTime=0.0)
            for name in ("getFMUstate", "setFMUstate", "freeFMUstate", "serializeFMUstate", "deSerializeFMUstate"):
                setattr(slave, name, getattr(slave, name.replace("state", "State").replace("deSerialize",
                                                                                              "deserialize")))
        else:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        slave.exitInitializationMode()
        for k in range(5):
            slave.doStep(0.01 * k, 0.01)
        good = slave.getFMUstate()
        frame = slave.serializeFMUstate(good)
        head, payload = frame[:112], frame[112:]
        refused = restored = 0
        from fmus.fmi3_slave import slave3_of
        from fmus.fmi_slave import slave_of
        from fmus.registry import component_class

        layout = (slave3_of if fmi3 else slave_of)(component_class(md.coSimulation.modelIdentifier))._state_layout()
        assert len(payload) == layout.size, "the FMU's state is the layout of this checkout's slave"
        for data in mutants(payload, [], layout, n, rng, marker):
            framed = head[:-16] + struct.pack("<QQ", len(data), fnv1a(data)) + data
            try:
                state = slave.deSerializeFMUstate(framed)
            except FMICallException:
                refused += 1
                continue
            slave.setFMUstate(state)
            slave.freeFMUstate(state)
            try:
                slave.doStep(0.05, 0.01)
            except FMICallException:
                pass  # a model that refuses to step from the values it was given: an error, not a crash
            restored += 1
            slave.setFMUstate(good)
        slave.setFMUstate(good)
        slave.doStep(0.05, 0.01)
        slave.freeFMUstate(good)
        slave.terminate()
        slave.freeInstance()
        counts[path] = {"refused": refused, "restored": restored}
    print(json.dumps({"counts": counts, "ran": os.path.exists(marker)}))


def fnv1a(data):
    h = 1469598103934665603
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


if __name__ == "__main__":
    sys.addaudithook(_hook)
    if sys.argv[1] == "parser":
        parser(int(sys.argv[2]), int(sys.argv[3]))
    else:
        capi(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
