"""Helpers shared by the test modules (imported as ``helpers``: pytest puts
this folder on ``sys.path``).

* :class:`Instance`: a bare fmpy slave of one built FMU that keeps its log;
* :func:`bad_value_pattern`: what an error message about a bad value must
  say, matched strictly (a one-letter name such as ``g`` or ``l`` is found
  inside "got" or "m_l" by a plain substring test);
* :func:`compile_c`, :func:`host_plan`, :func:`parse_runs`: the C test hosts
  of ``tests/data/c`` (compiled with gcc) and their plan files and output;
* :func:`assert_lines` and :func:`assert_png_of`: what a figure shows, through
  matplotlib's objects;
* :data:`RUN`, :func:`run_cli`, :func:`run_case`: ``cosim/run.py`` as a user
  runs it, :data:`SWEEP`, :data:`CHECKOUT_ENV` (a child that imports this
  checkout); :func:`csv_columns`, :func:`columns_of`, :func:`by_name`: a
  result's columns by name; :func:`rms`.
* :class:`StateTable`, :class:`Predicted`, :class:`RawCalls`: what the FMI 2.0
  and FMI 3.0 contract tests (test_fmi_contract.py, test_fmi3_contract.py)
  share: the statuses, the states both standards name alike, the table's
  verdict, the state it predicts after each call, and driving an instance
  called through its C functions to a state.
"""
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from cosim.system import STEP_SIZE

FMI2_ERROR, FMI2_WARNING = 3, 1


# -- the command line and test-only FMUs ------------------------------------------------
DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "cosim" / "run.py")]
SWEEP = [sys.executable, str(ROOT / "cosim" / "sweep.py")]
#: the environment of a child process that must import this checkout, whatever the installed package is
CHECKOUT_ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))


# -- C hosts (tests/data/c) --------------------------------------------------------------
C_SOURCES = DATA / "c"
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
GCC = shutil.which("gcc")


def compile_c(source, target, shared=False):
    command = [GCC, *(["-shared", "-fPIC"] if shared else []), "-O2", "-ffp-contract=off",
               "-Wall", "-Wextra", "-Werror", "-I", str(FMI_HEADERS), "-I", str(C_SOURCES),
               str(source), "-o", str(target), "-ldl", "-lm"]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, f"{' '.join(command)}\n{done.stderr}"
    return target


def real_outputs(md):
    return [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def input_waves(k, md):
    """``{value reference: value}`` of every Real (FMI 3.0: Float64) input at
    step ``k``: its start plus a wave of its own."""
    values, phases = {}, {}
    for i, v in enumerate(x for x in md.modelVariables if x.causality == "input" and x.type in ("Real", "Float64")):
        start = float(v.start or 0.0)
        # the four rotors of one quad of a rotor-driven cooperative plant (f_<j>_<quad>) share one wave:
        # unequal ones are torques that tip the quad, and its payload, over within the run
        rotor = re.fullmatch(r"f_[1-4]_(\d+)", v.name)
        phase = phases.setdefault(rotor.group(1), i) if rotor else i
        values[v.valueReference] = start + (0.2 + 0.1 * abs(start)) * math.sin(0.37 * k + phase)
    return values


def host_plan(instance, md, unzipdir, parameters, inputs, rows, runs=2, steps=1000, probe=None):
    """The plan file of tests/data/c/host.c for one FMU (see its header);
    ``probe``: the file the embedded interpreter reports to after each run."""
    variables = {v.name: v for v in md.modelVariables}
    reals = [(variables[n].valueReference, v) for n, v in parameters.items() if variables[n].type == "Real"]
    ints = [(variables[n].valueReference, v) for n, v in parameters.items() if variables[n].type == "Integer"]
    outputs = real_outputs(md)
    lines = [f"binary {Path(unzipdir, 'binaries', 'linux64', md.coSimulation.modelIdentifier + '.so')}",
             f"guid {md.guid}", f"resources {Path(unzipdir, 'resources').as_uri()}", f"instance {instance}",
             f"runs {runs}", f"steps {steps}", f"step_size {STEP_SIZE!r}",
             f"real {len(reals)} " + " ".join(f"{vr} {float(v)!r}" for vr, v in reals),
             f"integer {len(ints)} " + " ".join(f"{vr} {int(v)}" for vr, v in ints),
             f"inputs {len(inputs)} " + " ".join(str(variables[n].valueReference) for n in inputs),
             f"outputs {len(outputs)} " + " ".join(str(v.valueReference) for v in outputs),
             f"sequence {len(rows)}"]
    lines += [" ".join(repr(float(x)) for x in row) for row in rows]
    if probe is not None:
        lines.append(f"probe {probe}")
    return "\n".join(lines) + "\n"


def parse_runs(stdout):
    """``run r k t y...`` lines -> {r: array of rows [t, y...]}."""
    runs = {}
    for line in stdout.splitlines():
        if line.startswith("run "):
            fields = line.split()
            runs.setdefault(int(fields[1]), []).append([float(x) for x in fields[3:]])
    return {r: np.array(rows) for r, rows in runs.items()}


def run_cli(*args, cwd=None, env=None):
    return subprocess.run([*RUN, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env)


def run_case(*args, fmu_dir, out, env=None):
    """``python cosim/run.py ARGS --fmus FMU_DIR --out OUT``, which must exit 0
    (its stderr is the failure's message)."""
    done = run_cli(*args, "--fmus", fmu_dir, "--out", out, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def build_test_fmu(script, out, *project_files):
    """Build a test-only pythonfmu FMU in a separate process."""
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out),
                    *map(str, project_files)], check=True, capture_output=True, text=True)
    return out / f"{Path(script).stem}.fmu"


def by_name(columns, data):
    """``{column name: column}`` of a result's ``(columns, data)``."""
    return {name: data[:, i] for i, name in enumerate(columns)}


def columns_of(result):
    """``{column name: column}`` of a master's or runner's result."""
    return by_name(result.columns, result.data)


def csv_columns(path):
    """``{column name: column}`` of a result CSV."""
    from cosim.results import read_csv

    return by_name(*read_csv(path))


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


# -- a case's bounds -------------------------------------------------------------------
def assert_meets_case(case_name, run):
    """Every bounded metric of the case holds on ``run`` ({column: array},
    or ``(columns, data)``): the bounds come from cosim/cases.py alone."""
    from cosim.cases import case_metrics, get_case

    if isinstance(run, dict):
        columns, data = list(run), np.column_stack(list(run.values()))
    else:
        columns, data = run
    rows = case_metrics(get_case(case_name), list(columns), np.asarray(data))
    failed = [f"{m.label} = {value:.6g} {m.unit} (bound {m.bound_text})" for m, value, ok in rows if ok is False]
    assert not failed, f"{case_name}: " + "; ".join(failed)
    assert any(ok for _, _, ok in rows), f"{case_name}: no bounded metric was evaluated"
    return rows


# -- error messages ---------------------------------------------------------------------
_WORD = r"[A-Za-z0-9_]"


def bad_value_pattern(name, value, anchored=True):
    """A regex for "<name> must ..., got <value>": the variable as a whole
    word (at the start of the message if ``anchored``) and its value as
    Python prints it (``-1.0``, ``nan``, ``inf``), not as a prefix of another
    number."""
    start = "^" if anchored else rf"(?<!{_WORD})"
    return rf"{start}{re.escape(name)} must\b.*\bgot {re.escape(repr(value))}(?![0-9.eE])"


# -- one FMU through fmpy ---------------------------------------------------------------
#: loggingOn of the instances made by :class:`Instance` (the ``logging_on``
#: fixture of conftest.py runs a test module both ways).
LOGGING_ON = True


def keeping_callbacks(messages, allocate=calloc, release=free):
    """fmi2 callbacks whose logger appends (status, message) to ``messages``
    (keep a reference to them as long as the instance lives)."""
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda env, name, status, category, message: messages.append((status, message.decode())))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(allocate)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(release)
    return callbacks


class Instance:
    """A bare fmpy slave with a logger that keeps the messages."""

    def __init__(self, path, tmp_path, logging_on=None):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        callbacks = self._callbacks = keeping_callbacks(self.messages)
        unzipped = extract(str(path), unzipdir=str(tmp_path / f"unzip_{len(list(tmp_path.iterdir()))}"))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="under_test")
        self.slave.instantiate(callbacks=callbacks, loggingOn=LOGGING_ON if logging_on is None else logging_on)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()

    def set(self, **values):
        for name, value in values.items():
            if isinstance(value, bool):
                self.slave.setBoolean([self.vr[name]], [value])
            elif isinstance(value, int):
                self.slave.setInteger([self.vr[name]], [value])
            else:
                self.slave.setReal([self.vr[name]], [float(value)])

    def get(self, *names):
        return self.slave.getReal([self.vr[n] for n in names])

    def close(self):
        # free the instance, keep the library loaded (see cosim.loading.extracted)
        self.slave.fmi2FreeInstance(self.slave.component)


# -- figures --------------------------------------------------------------------------------
def assert_lines(ax, expected):
    """The lines of ``ax``, in the order drawn, are ``expected``: a list of
    ``(label, x, y)`` or ``(label, x, y, z)`` (3D axes) with the data each
    line must show."""
    assert [line.get_label() for line in ax.lines] == [e[0] for e in expected]
    for line, (label, *data) in zip(ax.lines, expected):
        shown = line.get_data_3d() if len(data) == 3 else line.get_data()
        for axis, got, want in zip("xyz", shown, data):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=f"{label}: {axis}")


def assert_png_of(path, fig, dpi=110):
    """``path`` is a PNG image of ``fig``'s size at ``dpi``."""
    from matplotlib.image import imread

    width, height = fig.get_size_inches() * dpi
    assert imread(path).shape[:2] == (round(height), round(width)), path


# -- plant parameters -----------------------------------------------------------------------
def rigid_if_inertia(p):
    """The slack cable needs a point-mass payload: with ``I_l > 0`` the tests
    of the taut equations use the rigid rod (the same equations)."""
    return dict(p, cable_model=0) if p.get("I_l", 0.0) > 0 else p


# -- the FMI contract tests (test_fmi_contract.py, test_fmi3_contract.py) ------------------
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4  # fmi2Status and fmi3Status alike
#: What the C script hosts print for each status.
STATUS_NAMES = {"OK": OK, "Warning": WARNING, "Discard": DISCARD, "Error": ERROR, "Fatal": FATAL}
#: The states FMI 2.0 and FMI 3.0 name alike (stepComplete and stepMode are each test's own).
INSTANTIATED, INITIALIZATION, TERMINATED, ERROR_STATE = "instantiated", "initializationMode", "terminated", "error"


class StateTable:
    """A standard's table of the states in which each function may be called
    (``allowed``: function -> states), and what it makes of a call."""

    def __init__(self, allowed, getters, not_provided):
        self.allowed, self.getters, self.not_provided = allowed, getters, not_provided

    def status(self, function, state, came_from):
        """``came_from``: in the error state, the state the first error left.
        An instance that failed before its initialization has no values to
        show: its getters return the error status (the standard's "usable for
        debugging only" presumes there is something to debug; nothing is
        computed before initialization, which is why getters are not allowed
        in instantiated)."""
        if state not in self.allowed[function]:
            return ERROR
        if function in self.getters and state == ERROR_STATE and came_from == INSTANTIATED:
            return ERROR
        if function in self.not_provided:
            return ERROR
        return OK


class Predicted:
    """The state a table's state machine is in after each call, as the
    reference for random calls: an error sends it to the error state (and
    remembers the state it left), a successful call of one of
    ``transitions`` (function -> state) to that state."""

    def __init__(self, transitions):
        self.transitions = transitions
        self.state = self.came_from = INSTANTIATED

    def after(self, function, status):
        if status == ERROR:
            if self.state != ERROR_STATE:
                self.came_from, self.state = self.state, ERROR_STATE
            return
        self.state = self.transitions.get(function, self.state)


class RawCalls:
    """What the contract tests' ``Raw`` (one instance called through its C
    functions, fmpy's ctypes prototypes without fmpy's checks) share: the
    calls, freeing, and driving to a state with the legal steps ``DRIVE``
    says (state -> steps for ``legal``; the last of "bad step" is refused)."""

    PREFIX = None  # "fmi2" or "fmi3"
    DRIVE = {}

    def call(self, name, *args):
        return self.f[name](self.c, *args)

    def free(self):
        self.f[f"{self.PREFIX}FreeInstance"](self.c)

    def drive_to(self, state):
        for step in self.DRIVE[state]:
            status = self.legal(step)
            assert status == (ERROR if step == "bad step" else OK), (step, status, self.messages)


def reference_run(raw, outputs, steps=60):
    """The outputs (``outputs(raw)``) of a clean instance that only steps:
    after initialization and after each of ``steps`` legal steps."""
    try:
        raw.drive_to(INITIALIZATION)
        assert raw.legal("exit") == OK
        seen = [outputs(raw)]
        for _ in range(steps):
            assert raw.legal("step") == OK
            seen.append(outputs(raw))
    finally:
        raw.free()
    return seen


def random_calls(raw, predicted, expected, pick, calls, reference, outputs, h=0.01):
    """``calls`` calls on ``raw``, each function drawn by ``pick(state,
    steps)`` (a step past the reference run's end becomes a reset); every
    status must be ``expected(function, state, came_from)``, every output
    after a legal step the reference run's at the same time since the last
    reset.  Returns (what was wrong, the states visited, the steps compared);
    stops at the first wrong call.  Frees ``raw``."""
    prefix = raw.PREFIX
    steps, wrong, history, visited, compared = 0, [], [], set(), 0
    try:
        for call in range(1, calls + 1):
            function = pick(predicted.state, steps)
            if function == f"{prefix}DoStep" and steps >= len(reference) - 1:
                function = f"{prefix}Reset"
            state = predicted.state
            visited.add(state)
            status = raw.exercise(function, state)
            want = expected(function, state, predicted.came_from)
            if status != want:
                wrong.append(f"call {call}: {function} in {state}: {status}, expected {want}; "
                             f"the calls before: {history[-8:]}; messages: {raw.messages[-4:]}")
                break
            history.append((function, state, status))
            predicted.after(function, status)
            if function == f"{prefix}DoStep" and status == OK:
                raw.t += h
                steps += 1
                compared += 1
                if outputs(raw) != reference[steps]:
                    wrong.append(f"call {call}: outputs after step {steps} differ from the reference run")
                    break
            if function == f"{prefix}Reset" and status == OK:
                raw.t, steps = 0.0, 0
    finally:
        raw.free()
    return wrong, visited, compared
