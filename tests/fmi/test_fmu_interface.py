"""Each built FMU on its own, through fmpy: its modelDescription, its status
codes, and its behaviour at the edges of the model."""
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmus import build
from helpers import FMI2_ERROR, FMI2_WARNING, Instance, bad_value_pattern

#: every test here runs with the FMUs' logging on and off
pytestmark = pytest.mark.usefixtures("logging_on")

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def plant(fmu_paths, tmp_path):
    instance = Instance(fmu_paths["plant"], tmp_path)
    yield instance
    instance.close()


@pytest.mark.parametrize("component", list(build.COMPONENTS))
def test_fmu_passes_fmpy_validation(fmu_dir, component):
    assert validate_fmu(str(fmu_dir / f"{build.COMPONENTS[component][0]}.fmu")) == []


@pytest.mark.parametrize("component", list(build.COMPONENTS))
def test_model_description_carries_units_descriptions_and_default_experiment(fmu_dir, component):
    md = read_model_description(str(fmu_dir / f"{build.COMPONENTS[component][0]}.fmu"))
    assert md.defaultExperiment.stepSize == "0.01" or float(md.defaultExperiment.stepSize) == 0.01
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name
    assert {u.name for u in md.unitDefinitions} >= {v.unit for v in md.modelVariables if v.unit}


@pytest.mark.parametrize("component", list(build.COMPONENTS))
def test_component_folder_has_the_shape_of_every_component(component):
    folder = ROOT / "fmus" / component
    for name in ("model.py", "fmu.py", "README.md", "__init__.py"):
        assert (folder / name).is_file(), f"fmus/{component}/{name} is missing (see fmus/template/README.md)"


@pytest.mark.parametrize("component", list(build.COMPONENTS))
def test_component_readme_lists_exactly_the_fmus_variables(fmu_dir, component):
    text = (ROOT / "fmus" / component / "README.md").read_text()
    table = text.split(build.VARIABLES_BEGIN)[1].split(build.VARIABLES_END)[0].strip()
    identifier = build.COMPONENTS[component][0]
    assert table == build.variables_table(fmu_dir / f"{identifier}.fmu")


@pytest.mark.parametrize("name, value", [("m_Q", -1.0), ("l", 0.0), ("I_yy", 0.0), ("g", math.nan),
                                         ("m_l", -0.5), ("phi_l_0", math.inf), ("phi_l_noise_std", -1.0)])
def test_bad_plant_parameter_gives_fmi2Error_at_initialization(plant, name, value):
    plant.set(**{name: value})
    with pytest.raises(FMICallException) as info:
        plant.slave.exitInitializationMode()
    assert info.value.status == FMI2_ERROR
    errors = [m for s, m in plant.messages if s == FMI2_ERROR]
    assert any(re.search(bad_value_pattern(name, value, anchored=False), m) for m in errors), plant.messages


def test_nan_input_gives_fmi2Error_from_doStep(plant):
    plant.slave.exitInitializationMode()
    plant.set(tau_y=math.nan)
    with pytest.raises(FMICallException) as info:
        plant.slave.doStep(0.0, 0.01)
    assert info.value.status == FMI2_ERROR
    errors = [m for s, m in plant.messages if s == FMI2_ERROR]
    assert any(re.search(bad_value_pattern("input tau_y", math.nan), m) for m in errors), plant.messages


def test_bad_estimator_parameter_gives_fmi2Error(fmu_paths, tmp_path):
    estimator = Instance(fmu_paths["estimator"], tmp_path)
    estimator.set(r_v=0.0)
    with pytest.raises(FMICallException) as info:
        estimator.slave.exitInitializationMode()
    estimator.close()
    assert info.value.status == FMI2_ERROR
    errors = [m for s, m in estimator.messages if s == FMI2_ERROR]
    assert any(re.search(bad_value_pattern("r_v", 0.0, anchored=False), m) for m in errors), estimator.messages


def test_slack_cable_is_flagged_and_logged_once_per_episode(plant, logging_on):
    """Pushing down (u1 < 0) makes the rigid rod's tension negative: the plant says so."""
    plant.set(phi_l_noise_std=0.0, cable_model=0)
    plant.slave.exitInitializationMode()
    slack_vr = plant.vr["cable_slack"]
    flags, t = [], 0.0
    for u1 in [14.715] * 5 + [-5.0] * 10 + [14.715] * 10 + [-5.0] * 5:
        plant.set(u1=u1)
        plant.slave.doStep(t, 0.01)
        t += 0.01
        flags.append(plant.slave.getBoolean([slack_vr])[0])
    assert flags == [False] * 5 + [True] * 10 + [False] * 10 + [True] * 5
    warnings = [m for s, m in plant.messages if s == FMI2_WARNING]
    if not logging_on:  # warnings reach the host only with logging on; errors always
        assert warnings == []
        return
    assert len(warnings) == 2 and all("slack" in m for m in warnings)
    assert "t = 0.06 s" in warnings[0] and "t = 0.26 s" in warnings[1]


def test_hover_thrust_holds_the_system_still(plant):
    plant.set(phi_l_noise_std=0.0)
    plant.slave.exitInitializationMode()
    for k in range(500):
        plant.slave.doStep(k * 0.01, 0.01)
    names = ("x_Q", "z_Q", "phi_l", "theta", "vx_Q", "vz_Q", "phi_l_dot", "omega_y")
    assert np.max(np.abs(plant.get(*names))) < 1e-12
    assert plant.get("cable_tension")[0] == pytest.approx(0.5 * 9.81, rel=1e-12)


def test_fmus_import_only_numpy_and_the_standard_library_at_run_time(fmu_dir, tmp_path):
    """What an FMU imports decides whether a native host survives it (see the
    README, 'Tools that do not run Python'): run every FMU in a fresh process
    and list the third-party packages loaded beyond what fmpy itself loads."""
    script = tmp_path / "imports.py"
    script.write_text(
        "import sys\n"
        "from fmpy import read_model_description, extract\n"
        "from fmpy.fmi2 import FMU2Slave\n"
        "fmus = [(read_model_description(p), extract(p)) for p in sys.argv[1:]]\n"
        "before = set(m.split('.')[0] for m in sys.modules)\n"
        "for md, folder in fmus:\n"
        "    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName='x',\n"
        "                  modelIdentifier=md.coSimulation.modelIdentifier)\n"
        "    s.instantiate(); s.setupExperiment(startTime=0.0)\n"
        "    s.enterInitializationMode(); s.exitInitializationMode()\n"
        "    for k in range(10):\n"
        "        s.doStep(k * 0.01, 0.01)\n"
        "    s.terminate(); s.fmi2FreeInstance(s.component)\n"
        "new = set(m.split('.')[0] for m in sys.modules) - before - set(sys.stdlib_module_names)\n"
        "new = {m for m in new if not m.startswith('_')}  # compiled helpers of packages (numpy's _cython_*)\n"
        "print(' '.join(sorted(new)))\n")
    from fmus.build import COMPONENTS

    fmus = sorted(str(p) for p in fmu_dir.glob("*.fmu"))
    from cosim.container import CLOSED_LOOP_FMU
    assert {Path(p).name for p in fmus} == {f"{i}.fmu" for i, _ in COMPONENTS.values()} | {CLOSED_LOOP_FMU}
    import subprocess

    done = subprocess.run([sys.executable, "-I", str(script), *fmus], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    loaded = set(done.stdout.splitlines()[-1].split())  # the last line: the container logs to stdout before it
    packages = {package for _, package in COMPONENTS.values()}
    modules = {identifier for identifier, _ in COMPONENTS.values()}
    assert loaded - packages - modules <= {"numpy", "pythonfmu", "cython_runtime"}, loaded
    assert "scipy" not in loaded and "filterpy" not in loaded


# -- the EKF: refused parameters and inputs, and its ports ---------------------------

@pytest.fixture
def ekf(fmu_dir, tmp_path):
    instance = Instance(fmu_dir / "CableAngleEKF.fmu", tmp_path)
    yield instance
    instance.close()


def error_names(messages, name, value):
    """An fmi2Error message that names ``name`` as a word and shows ``value``."""
    pattern = rf"(?<![\w.]){re.escape(name)} must .*got {re.escape(repr(value))}"
    return any(status == FMI2_ERROR and re.search(pattern, text) for status, text in messages)


@pytest.mark.parametrize("name,value", [("l", 0.0), ("l", -0.75), ("m_Q", 0.0), ("m_Q", -1.0),
                                        ("r_v", 0.0), ("r_v", -0.01), ("q_w", -1e-4), ("m_l", -0.5),
                                        ("I_l", -0.1)])
def test_bad_parameter_gives_fmi2Error_naming_it(ekf, name, value):
    ekf.set(**{name: value})
    with pytest.raises(FMICallException) as info:
        ekf.slave.exitInitializationMode()
    assert info.value.status == FMI2_ERROR
    assert error_names(ekf.messages, name, value), ekf.messages


@pytest.mark.parametrize("name", ["phi_l_meas", "theta", "u1"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_input_gives_fmi2Error_in_a_step(ekf, name, value):
    ekf.slave.exitInitializationMode()
    ekf.slave.doStep(0.0, 0.01)
    ekf.set(**{name: value})
    with pytest.raises(FMICallException) as info:
        ekf.slave.doStep(0.01, 0.01)
    assert info.value.status == FMI2_ERROR
    assert error_names(ekf.messages, name, value), ekf.messages


@pytest.mark.parametrize("name", ["phi_l_meas", "theta", "u1"])
def test_non_finite_input_at_initialization_gives_fmi2Error(ekf, name):
    ekf.set(**{name: math.nan})
    with pytest.raises(FMICallException) as info:
        ekf.slave.exitInitializationMode()
    assert info.value.status == FMI2_ERROR
    assert error_names(ekf.messages, name, math.nan), ekf.messages


def test_ports_are_the_cdkfs_plus_theta_and_u1(fmu_dir):
    """Swappable for the CDKF: its outputs with the same names and units."""
    def ports(file, causality):
        md = read_model_description(str(fmu_dir / file))
        return {v.name: v.unit for v in md.modelVariables if v.causality == causality}
    assert ports("CableAngleEKF.fmu", "output") == ports("CableAngleCDKF.fmu", "output")
    assert ports("CableAngleEKF.fmu", "input") == {"phi_l_meas": "rad", "theta": "rad", "u1": "N"}


@pytest.mark.parametrize("name,value", [("l", 0.0), ("m_Q", -1.0), ("r_v", 0.0), ("q_w", -1e-4),
                                        ("P_theta_l_0", -1.0), ("phi_l_dot_hat_0", math.nan)])
def test_bad_3d_ekf_parameter_gives_fmi2Error_naming_it(fmu_dir, tmp_path, name, value):
    ekf3d = Instance(fmu_dir / "CableAngleEKF3D.fmu", tmp_path)
    try:
        ekf3d.set(**{name: value})
        with pytest.raises(FMICallException) as info:
            ekf3d.slave.exitInitializationMode()
    finally:
        ekf3d.close()
    assert info.value.status == FMI2_ERROR
    assert error_names(ekf3d.messages, name, value), ekf3d.messages


@pytest.mark.parametrize("name", ["theta_l_meas", "u1", "psi"])
def test_non_finite_3d_ekf_input_gives_fmi2Error_in_a_step(fmu_dir, tmp_path, name):
    ekf3d = Instance(fmu_dir / "CableAngleEKF3D.fmu", tmp_path)
    try:
        ekf3d.slave.exitInitializationMode()
        ekf3d.set(**{name: math.inf})
        with pytest.raises(FMICallException) as info:
            ekf3d.slave.doStep(0.0, 0.01)
    finally:
        ekf3d.close()
    assert info.value.status == FMI2_ERROR
    assert error_names(ekf3d.messages, name, math.inf), ekf3d.messages
