"""The FMI 3.0 FMUs (build_fmus.py --fmi 3: build/fmus3/<id>.fmu), against
independent references: fmpy's FMI 3.0 validation, and the FMI 2.0 FMUs of
the same components (their modelDescriptions, their outputs, the bytes of
their runs' CSVs)."""
import shutil

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from cosim import assembly
from fmus import build
from cosim.master import ConfigurationError, Master
from helpers import input_waves, run_cli

COMPONENTS = list(build.COMPONENTS)
IDENTIFIERS = {c: identifier for c, (identifier, _) in build.COMPONENTS.items()}
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
H = 0.01


@pytest.fixture(scope="session")
def fmu3_dir(fmu_dir):
    return fmu_dir.parent / "fmus3"


def both(fmu_dir, fmu3_dir, component):
    name = f"{IDENTIFIERS[component]}.fmu"
    return fmu_dir / name, fmu3_dir / name


@pytest.mark.parametrize("component", COMPONENTS)
def test_every_component_is_an_fmi3_cosimulation_fmu_that_fmpy_validates(fmu3_dir, component):
    path = fmu3_dir / f"{IDENTIFIERS[component]}.fmu"
    assert path.is_file(), f"build_fmus.py did not write {path}"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "3.0"
    assert md.coSimulation.modelIdentifier == IDENTIFIERS[component]
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


@pytest.mark.parametrize("component", COMPONENTS)
def test_the_fmi3_variables_are_the_fmi2_ports(fmu_dir, fmu3_dir, component):
    """The same names, value references, causalities, variabilities, units,
    descriptions, minima and start values; plus FMI 3.0's independent time."""
    md2, md3 = (read_model_description(str(p)) for p in both(fmu_dir, fmu3_dir, component))
    three = {v.name: v for v in md3.modelVariables}
    independent = [v for v in md3.modelVariables if v.causality == "independent"]
    assert [(v.name, v.type) for v in independent] == [("time", "Float64")]
    assert set(three) == {v.name for v in md2.modelVariables} | {"time"}
    for v in md2.modelVariables:
        w = three[v.name]
        assert (w.type, w.valueReference, w.causality, w.variability, w.unit, w.description) == \
            (FMI3_TYPE[v.type], v.valueReference, v.causality, v.variability, v.unit, v.description), v.name
        assert w.min == v.min, v.name
        if v.start is None:
            assert w.start is None, v.name
        else:
            assert _start(w) == _start(v), v.name  # every digit of the FMI 2.0 start value
    assert [u.variable.name for u in md3.outputs] == [u.variable.name for u in md2.outputs]
    assert [[d.name for d in u.dependencies] for u in md3.outputs] == \
        [[d.name for d in u.dependencies] for u in md2.outputs]
    assert [u.variable.name for u in md3.initialUnknowns] == [u.variable.name for u in md2.initialUnknowns]
    assert {u.name for u in md3.unitDefinitions} == {u.name for u in md2.unitDefinitions}


def _start(v):
    if v.type == "Boolean":
        return str(v.start).lower() in ("true", "1")
    return float(v.start)


@pytest.mark.parametrize("component", COMPONENTS)
def test_fmpy_simulate_fmu_runs_each_fmi3_fmu_as_its_fmi2_twin(fmu_dir, fmu3_dir, component):
    """As a new user would run it; the FMI 2.0 FMU with the same inputs is
    the reference, to the bit."""
    fmu2, fmu3 = both(fmu_dir, fmu3_dir, component)
    runs = [simulate_fmu(str(p), stop_time=0.5, step_size=H, output_interval=H) for p in (fmu2, fmu3)]
    assert runs[0].dtype.names == runs[1].dtype.names
    assert len(runs[0]) == 51
    for name in runs[0].dtype.names:
        assert np.array_equal(runs[0][name], runs[1][name], equal_nan=True), name


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("case", ["case1", "case2", "case3", "case4", "case5", "case6"])
def test_every_case_through_the_fmi3_fmus_gives_the_fmi2_csv_bytes(fmu_dir, tmp_path, case, algorithm):
    """Whole runs by Gauss-Seidel; Jacobi, which only changes which outputs
    each step reads, over the first 10 s (a thousand steps, the transient)."""
    length = [] if algorithm == "gauss-seidel" else ["--stop-time", "10"]
    _same_csvs(fmu_dir, tmp_path, [case, "--no-plot", "--algorithm", algorithm, *length])


@pytest.mark.parametrize("variant", [["--estimator", "ekf"], ["--estimator", "eso"], ["--estimator", "truth"],
                                     ["--plant", "3d"]], ids=["ekf", "eso", "truth", "plant-3d"])
def test_the_variants_too(fmu_dir, tmp_path, variant):
    """The estimators and the plant the cases do not put in the loop by default."""
    _same_csvs(fmu_dir, tmp_path, ["case1", "--no-plot", "--stop-time", "5", *variant])


def _same_csvs(fmu_dir, tmp_path, args, fmi3_args=("--fmi", "3")):
    two, three = tmp_path / "fmi2", tmp_path / "fmi3"
    done2 = run_cli(*args, "--fmus", str(fmu_dir), "--out", str(two))
    done3 = run_cli(*args, *fmi3_args, "--fmus", str(fmu_dir.parent / "fmus3"), "--out", str(three))
    assert done2.returncode == 0, done2.stderr
    assert done3.returncode == 0, done3.stderr
    csvs = sorted(p.name for p in two.glob("*.csv"))
    assert csvs and csvs == sorted(p.name for p in three.glob("*.csv"))
    for name in csvs:
        assert (two / name).read_bytes() == (three / name).read_bytes(), name


def test_a_system_may_mix_fmi2_and_fmi3_fmus(fmu_dir, tmp_path):
    """The FMI 2.0 plant and controller with the FMI 3.0 estimator, and the
    other way round: the FMI 2.0 run's bytes."""
    cdkf3 = fmu_dir.parent / "fmus3" / "CableAngleCDKF.fmu"
    _same_csvs(fmu_dir, tmp_path / "a", ["case1", "--no-plot", "--swap", f"estimator={cdkf3}"], ())
    cdkf2 = fmu_dir / "CableAngleCDKF.fmu"
    _same_csvs(fmu_dir, tmp_path / "b", ["case1", "--no-plot", "--swap", f"estimator={cdkf2}"])


def test_the_port_check_reads_both_kinds_of_model_description(fmu_dir, fmu3_dir):
    fmus = {"plant": fmu_dir / "QuadPayloadPlant.fmu", "estimator": fmu3_dir / "CableAngleCDKF.fmu"}
    Master(fmus, [("plant.phi_l_meas", "estimator.phi_l_meas")])  # Real -> Float64, rad -> rad
    with pytest.raises(ConfigurationError) as error:
        Master(fmus, [("plant.x_Q", "estimator.phi_l_meas"), ("estimator.phi_l_hat", "plant.F_z")])
    message = str(error.value)
    assert "plant.x_Q -> estimator.phi_l_meas: unit m does not match rad" in message
    assert "plant.F_z: " in message and "has no variable 'F_z'" in message


def test_the_fmi3_plant_refuses_a_bad_parameter_with_an_error_naming_it(fmu3_dir, tmp_path):
    path = fmu3_dir / "QuadPayloadPlant.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages = []
    slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp_path / "p")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
    slave.instantiate(loggingOn=False, logMessage=lambda env, status, category, text: messages.append((status, text)))
    try:
        slave.enterInitializationMode(startTime=0.0)
        slave.setFloat64([vr["m_l"]], [-0.3])
        # pythonfmu3 returns fmi3OK from it whatever the slave logged: the contract layer makes it fmi3Error
        with pytest.raises(FMICallException) as error:
            slave.exitInitializationMode()
        assert error.value.status == 3  # fmi3Error
    finally:
        slave.fmi3FreeInstance(slave.component)
    errors = [text.decode() for status, text in messages if status == 3]
    assert any("m_l" in text and "-0.3" in text for text in errors), messages


# -- FMU state, against the FMI 2.0 FMU's uninterrupted run ---------------------------------

inputs_at = input_waves


class Run:
    def __init__(self, path, unzipped, fmi3):
        self.md = read_model_description(str(path))
        self.fmi3 = fmi3
        Slave = FMU3Slave if fmi3 else FMU2Slave
        self.slave = Slave(guid=self.md.guid, unzipDirectory=unzipped,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="state")
        self.slave.instantiate(loggingOn=False)
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output" and v.type in ("Real", "Float64")]
        self.get = self.slave.getFloat64 if fmi3 else self.slave.getReal
        self.set = self.slave.setFloat64 if fmi3 else self.slave.setReal

    def initialize(self):
        if self.fmi3:
            self.slave.enterInitializationMode(startTime=0.0)
        else:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        if self.md.coSimulation.modelIdentifier.startswith("ReferenceTrajectory"):
            # it reads its inputs (the start position) at the start only: set them before it ends
            values = inputs_at(0, self.md)
            self.set(list(values), list(values.values()))
        self.slave.exitInitializationMode()

    def steps(self, first, last):
        out = []
        for k in range(first, last):
            values = inputs_at(k, self.md)
            if values:
                self.set(list(values), list(values.values()))
            self.slave.doStep(k * H, H)
            out.append(np.array(self.get(self.outputs)).tobytes())
        return out

    def free(self):
        (self.slave.fmi3FreeInstance if self.fmi3 else self.slave.fmi2FreeInstance)(self.slave.component)


@pytest.mark.parametrize("component", COMPONENTS)
def test_fmi3_state_round_trips_repeat_the_fmi2_run(fmu_dir, fmu3_dir, component, tmp_path):
    fmu2, fmu3 = both(fmu_dir, fmu3_dir, component)
    # each unpacked once: writing over a loaded library crashes the process
    unzipped2, unzipped3 = (extract(str(p), unzipdir=str(tmp_path / d)) for p, d in ((fmu2, "two"), (fmu3, "three")))
    reference = Run(fmu2, unzipped2, False)
    try:
        reference.initialize()
        expected = reference.steps(0, 60)
    finally:
        reference.free()
    assert len(set(expected[10:])) > 1, "the outputs must change over the steps compared"
    run = Run(fmu3, unzipped3, True)
    try:
        run.initialize()
        assert run.steps(0, 10) == expected[:10]
        saved = run.slave.getFMUState()
        data = run.slave.serializeFMUState(saved)
        assert run.steps(10, 60) == expected[10:]
        run.slave.setFMUState(saved)
        assert run.steps(10, 60) == expected[10:], "in memory"
        run.slave.freeFMUState(saved)
    finally:
        run.free()
    other = Run(fmu3, unzipped3, True)
    try:
        other.initialize()
        state = other.slave.deserializeFMUState(data)
        other.slave.setFMUState(state)
        other.slave.freeFMUState(state)
        assert other.steps(10, 60) == expected[10:], "serialized, into another instance"
    finally:
        other.free()


def test_build_fmus_fmi_option_builds_only_what_it_is_asked(tmp_path):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, str(build.ROOT / "build_fmus.py"), "--out", str(tmp_path),
                           "--no-readme", "--fmi", "3", "wind"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert [p.name for p in (tmp_path / "fmus3").iterdir()] == ["WindField.fmu"]
    assert not (tmp_path / "fmus").exists() or not any((tmp_path / "fmus").iterdir())
    shutil.rmtree(tmp_path)


# -- other engines ------------------------------------------------------------------------------

def _need_ecos():
    import importlib.util

    if importlib.util.find_spec("ecospy") is None:
        pytest.skip("ecos is not available here: ecospy is not installed")
    from cosim.engines import import_ecospy

    import_ecospy()  # installed, then it must load: the engines extra brings its libtbb

def test_ecos_runs_the_fmi3_fmus_to_the_fmi2_csv_bytes(fmu_dir, tmp_path):
    _need_ecos()
    _same_csvs(fmu_dir, tmp_path, ["case1", "--no-plot", "--master", "ecos", "--stop-time", "2"])


def test_the_fmi3_ssp_runs_in_ecos_as_the_fmi2_one(fmu_dir):
    """build/QuadPayload3.ssp (the FMI 3.0 FMUs) against build/QuadPayload.ssp."""
    _need_ecos()
    from cosim.engines import run_ecos

    fmi2 = run_ecos(fmu_dir.parent / "QuadPayload.ssp", 1.0, "case1", H)
    fmi3 = run_ecos(fmu_dir.parent / assembly.FMI3_SSP, 1.0, "case1", H)
    assert fmi2[0] == fmi3[0]
    assert np.array_equal(fmi2[1], fmi3[1])


def test_libcosim_is_refused_for_fmi3_with_a_message(fmu_dir, tmp_path):
    done = run_cli("case1", "--no-plot", "--fmi", "3", "--master", "libcosim", "--fmus", str(fmu_dir.parent / "fmus3"),
                   "--out", str(tmp_path))
    assert done.returncode == 2
    assert "libcosim (libcosimpy 0.0.6) loads FMI 1.0 and 2.0 FMUs only" in done.stderr


def test_instantiating_again_and_again_does_not_grow_sys_path(fmu3_dir, tmp_path):
    """pythonfmu3 puts the resources folder in front of sys.path on every
    instantiation; the adapter drops the duplicates (fmi3_slave._forget_duplicate_resources)."""
    import sys

    path = fmu3_dir / "CableAngleESO.fmu"
    md = read_model_description(str(path))
    unzipped = extract(str(path), unzipdir=str(tmp_path / "eso"))
    lengths = []
    for _ in range(5):
        slave = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="again")
        slave.instantiate()
        slave.fmi3FreeInstance(slave.component)
        lengths.append(len(sys.path))
    resources = str(tmp_path / "eso" / "resources")
    assert sum(1 for entry in sys.path if entry.rstrip("/") == resources) == 1
    assert lengths == lengths[:1] * 5
