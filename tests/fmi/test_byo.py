"""FMUs made outside the project's component code, in the roles of the
planar system (examples/byo_*; docs/byo.md):

- ``byo_controller_c``: a discrete LQR about hover in plain C (gcc, no
  Python): its gains against the Riccati recursion, its linear model against
  the derived plant's Jacobian, its law against the formula, and through
  ``run.py --swap`` in cases 1 and 2;
- ``byo_controller_python``: a PD law with swing damping in plain pythonfmu,
  taking the commanded trajectory, in cases 1 and 2;
- ``byo_estimator_fmi3``: a Kalman filter (the pendulum about hover) as an
  FMI 3.0 FMU (pythonfmu3) among the FMI 2.0 FMUs, against filterpy's
  ``KalmanFilter`` on the run's own measurements, in cases 1 and 2;
- ``byo_plant``: a rigid-cable plant with its own equations (derived by sympy
  at test time), against the paper's swing equation and a free fall,
  agreeing with the project's plant to 1e-6 in case 1 (rigid cable, no
  sensor noise), in cases 1 and 2;
- all three roles from outside at once, rerun byte-identical; a bad
  parameter of each refused in one line naming it.

Each FMU is built once per test session from examples/.  Case 2 needs the
commanded trajectory as a component of its own for a controller other than
ours: the controller tests of case 2 are skipped while the planar system has
no ``trajectory`` instance.
"""
import importlib.util
import math
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from cosim.system import PLANAR, STEP_SIZE
from helpers import CHECKOUT_ENV, GCC, RUN, assert_meets_case, csv_columns, keeping_callbacks, run_case

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
TRAJECTORY = ("x_d", "z_d", "vx_d", "vz_d", "ax_d", "az_d")
STATE = ("x_Q", "z_Q", "phi_l", "theta", "vx_Q", "vz_Q", "phi_l_dot", "omega_y")
#: the paper's quad and payload, and the plant's default pitch inertia
PAPER = {"m_Q": 1.0, "m_l": 0.5, "l": 0.75, "g": 9.81, "I_yy": 0.02, "I_l": 0.0}

needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc is not installed: the C controller is compiled by it")


def example(folder, name):
    """The module ``examples/<folder>/<name>.py``, loaded by its path."""
    spec = importlib.util.spec_from_file_location(f"byo_{folder}_{name}", EXAMPLES / folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pythonfmu_build(tool, script, out):
    done = subprocess.run([sys.executable, "-m", tool, "build", "-f", str(script), "-d", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    return Path(out) / f"{Path(script).stem}.fmu"


# -- the FMUs, built once per session -------------------------------------------------------------

@pytest.fixture(scope="session")
def c_controller(tmp_path_factory):
    if GCC is None:
        pytest.skip("gcc is not installed: the C controller is compiled by it")
    return example("byo_controller_c", "build").build(tmp_path_factory.mktemp("byo_c"))


@pytest.fixture(scope="session")
def python_controller(tmp_path_factory):
    return pythonfmu_build("pythonfmu", EXAMPLES / "byo_controller_python" / "PdSwingController.py",
                           tmp_path_factory.mktemp("byo_python"))


@pytest.fixture(scope="session")
def fmi3_estimator(tmp_path_factory):
    return pythonfmu_build("pythonfmu3", EXAMPLES / "byo_estimator_fmi3" / "SwingKalmanFilter.py",
                           tmp_path_factory.mktemp("byo_fmi3"))


@pytest.fixture(scope="session")
def derived_equations():
    """The plant's equations as sympy derives them now (derive.py): the module's text."""
    return example("byo_plant", "derive").source()


@pytest.fixture(scope="session")
def rod(derived_equations, tmp_path_factory):
    """``derivative(state, u1, tau_y, m_Q, m_l, l, g, I_yy, I_l)`` of the freshly derived equations."""
    path = tmp_path_factory.mktemp("byo_rod") / "rod_equations.py"
    path.write_text(derived_equations)
    spec = importlib.util.spec_from_file_location("byo_rod_equations", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.derivative


@pytest.fixture(scope="session")
def plant(derived_equations, tmp_path_factory):
    return example("byo_plant", "build").build(tmp_path_factory.mktemp("byo_plant"), derived_equations)


def swapped_run(case, fmu_dir, out, *options):
    """``run.py CASE OPTIONS --no-plot`` through the command line: the recorded columns by name."""
    run_case(case, *options, "--no-plot", fmu_dir=fmu_dir, out=out, env=CHECKOUT_ENV)
    return csv_columns(Path(out) / f"{case}.csv")


# -- the C controller -----------------------------------------------------------------------------

@needs_gcc
def test_the_c_controller_passes_fmpy_validation(c_controller):
    assert validate_fmu(str(c_controller)) == []
    names = {v.name for v in read_model_description(str(c_controller)).modelVariables}
    assert {"u1", "tau_y", *TRAJECTORY} <= names


@needs_gcc
def test_the_c_controller_has_no_python_inside(c_controller):
    """The archive holds the model description, the sources and one shared
    library, which needs the C library alone (no libpython)."""
    with zipfile.ZipFile(c_controller) as archive:
        names = sorted(archive.namelist())
        binary = archive.read("binaries/linux64/LqrController.so")
    assert names == ["binaries/linux64/LqrController.so", "modelDescription.xml", "sources/LqrController.c",
                     "sources/lqr_gains.h"]
    if shutil.which("readelf") is None:
        pytest.skip("readelf is not installed: it lists the libraries the binary needs")
    so = c_controller.parent / "LqrController.so"  # the binary build.py zipped
    assert so.read_bytes() == binary
    dynamic = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic))
    assert needed and needed <= {"libc.so.6", "libm.so.6"}, needed


def discretized(A, B, h):
    """``(Ad, Bd)`` with the input held over ``h``, by the series of the
    matrix exponential (an independent check of the example's scipy expm)."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    term, total = np.eye(n + m), np.eye(n + m)
    for k in range(1, 30):
        term = term @ block * h / k
        total = total + term
    return total[:n, :n], total[:n, n:]


def test_the_c_controllers_gains_are_the_lqr_of_its_model():
    """lqr_gains.h is what lqr_gains.py computes now, and that gain is the
    limit of the Riccati recursion of the discretized model (value iteration,
    not scipy's solver), and it stabilizes the model."""
    lqr = example("byo_controller_c", "lqr_gains")
    K = lqr.gains()
    assert (EXAMPLES / "byo_controller_c" / "lqr_gains.h").read_text() == lqr.header(K), \
        "lqr_gains.h is stale: run python examples/byo_controller_c/lqr_gains.py --write"
    A, B = lqr.linear_model()
    Ad, Bd = discretized(A, B, lqr.STEP)
    Q = np.diag(1.0 / np.square(lqr.STATE_SCALE))
    R = np.diag(1.0 / np.square(lqr.INPUT_SCALE))
    P = Q.copy()
    for _ in range(20000):
        gain = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        P = Q + Ad.T @ P @ (Ad - Bd @ gain)
    np.testing.assert_allclose(K, gain, rtol=1e-7, atol=1e-9)
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))) < 1.0


def test_the_lqrs_linear_model_is_the_plants_jacobian_at_hover(rod):
    """The hand-linearized model of lqr_gains.py against central differences
    of the rigid-cable equations that sympy derives (examples/byo_plant)."""
    lqr = example("byo_controller_c", "lqr_gains")
    A, B = lqr.linear_model()
    hover = (PAPER["m_Q"] + PAPER["m_l"]) * PAPER["g"]
    # lqr_gains.py orders the state x, z, phi_l, theta, then the rates: as the plant's
    assert lqr.STATES == STATE

    def f(state, inputs):
        return np.array(rod(tuple(state), hover + inputs[0], inputs[1], *PAPER.values()))

    eps = 1e-6
    A_fd = np.column_stack([(f(eps * e, (0, 0)) - f(-eps * e, (0, 0))) / (2 * eps) for e in np.eye(8)])
    B_fd = np.column_stack([(f(np.zeros(8), eps * e) - f(np.zeros(8), -eps * e)) / (2 * eps) for e in np.eye(2)])
    np.testing.assert_allclose(A, A_fd, atol=1e-7)
    np.testing.assert_allclose(B, B_fd, atol=1e-7)


@needs_gcc
def test_the_c_controllers_law_is_the_formula(c_controller, tmp_path):
    """u1 = (m_Q + m_l)(g + az_d) - K[0] e, tau_y = -K[1] e, on leaving
    initialization and after a step, for random inputs."""
    K = example("byo_controller_c", "lqr_gains").gains()
    md = read_model_description(str(c_controller))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(c_controller), str(tmp_path / "x")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="lqr")
    slave.instantiate()
    rng = np.random.default_rng(7)
    names = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot") + TRAJECTORY

    def expected(v, m_Q=1.0, m_l=0.5, g=9.81):
        a = v["ax_d"] / g
        e = np.array([v["x_Q"] - v["x_d"], v["z_Q"] - v["z_d"], v["phi_l"] - a, v["theta"] - a,
                      v["vx_Q"] - v["vx_d"], v["vz_Q"] - v["vz_d"], v["phi_l_dot"], v["omega_y"]])
        return np.array([(m_Q + m_l) * (g + v["az_d"]), 0.0]) - K @ e

    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal([vr["m_Q"], vr["m_l"]], [1.2, 0.4])
        values = dict(zip(names, rng.normal(0.0, 0.5, len(names))))
        slave.setReal([vr[n] for n in names], list(values.values()))
        slave.exitInitializationMode()
        got = slave.getReal([vr["u1"], vr["tau_y"]])
        np.testing.assert_allclose(got, expected(values, m_Q=1.2, m_l=0.4), rtol=1e-14, atol=1e-13)
        values = dict(zip(names, rng.normal(0.0, 0.5, len(names))))
        slave.setReal([vr[n] for n in names], list(values.values()))
        slave.doStep(0.0, STEP_SIZE)
        got = slave.getReal([vr["u1"], vr["tau_y"]])
        np.testing.assert_allclose(got, expected(values, m_Q=1.2, m_l=0.4), rtol=1e-14, atol=1e-13)
        slave.terminate()
    finally:
        slave.freeInstance()


@needs_gcc
def test_the_c_controller_refuses_a_non_finite_input_naming_it(c_controller, tmp_path):
    from fmpy.fmi1 import FMICallException

    md = read_model_description(str(c_controller))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages = []
    callbacks = keeping_callbacks(messages)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(c_controller), str(tmp_path / "x")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="lqr")
    slave.instantiate(callbacks=callbacks)
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.setReal([vr["phi_l_dot"]], [math.nan])
        with pytest.raises(FMICallException):
            slave.doStep(0.0, STEP_SIZE)
        assert messages[-1][1] == "input phi_l_dot must be finite, got nan"
    finally:
        slave.freeInstance()


@needs_gcc
def test_the_c_controller_flies_case1(fmu_dir, c_controller, tmp_path):
    run = swapped_run("case1", fmu_dir, tmp_path, "--swap", f"controller={c_controller}")
    assert "controller.u1" in run and "controller.x_d" not in run
    assert_meets_case("case1", run)


@needs_gcc
def test_the_c_controller_flies_case2(fmu_dir, c_controller, tmp_path):
    assert_meets_case("case2", swapped_run("case2", fmu_dir, tmp_path, "--swap", f"controller={c_controller}"))


# -- the pythonfmu controller ---------------------------------------------------------------------

def test_the_python_controller_flies_case1(fmu_dir, python_controller, tmp_path):
    run = swapped_run("case1", fmu_dir, tmp_path, "--swap", f"controller={python_controller}")
    assert "controller.tau_y" in run and "controller.theta_d" not in run
    assert_meets_case("case1", run)


def test_the_python_controller_flies_case2(fmu_dir, python_controller, tmp_path):
    assert_meets_case("case2", swapped_run("case2", fmu_dir, tmp_path, "--swap", f"controller={python_controller}"))


# -- the FMI 3.0 estimator among FMI 2.0 FMUs -----------------------------------------------------

def kalman_reference(measurements, h, sigma_v=0.1, sigma_a=3.0, sigma_rate0=1.0, m_Q=1.0, m_l=0.5, l=0.75, g=9.81):
    """filterpy's KalmanFilter with the example's model (its transition from
    scipy's expm of the linear pendulum), started as the example starts."""
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = expm(np.array([[0.0, 1.0], [-(m_Q + m_l) * g / (m_Q * l), 0.0]]) * h)
    G = np.array([[0.5 * h * h], [h]])
    kf.Q = sigma_a ** 2 * (G @ G.T)
    kf.H = np.array([[1.0, 0.0]])
    kf.R = np.array([[sigma_v ** 2]])
    kf.x = np.array([[measurements[0]], [0.0]])
    kf.P = np.diag([sigma_v ** 2, sigma_rate0 ** 2])
    estimates = [kf.x[:, 0].copy()]
    for z in measurements[1:]:
        kf.predict()
        kf.update(z)
        estimates.append(kf.x[:, 0].copy())
    return np.array(estimates)


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_the_fmi3_estimator_in_an_fmi2_system(fmu_dir, fmi3_estimator, tmp_path, case):
    """The fmpy master mixes FMI versions: the case meets its bounds, and the
    estimates are filterpy's Kalman filter on the run's recorded measurements."""
    assert read_model_description(str(fmi3_estimator)).fmiVersion == "3.0"
    assert {read_model_description(str(fmu_dir / f)).fmiVersion for f in PLANAR.fmus.values()} == {"2.0"}
    run = swapped_run(case, fmu_dir, tmp_path, "--swap", f"estimator={fmi3_estimator}")
    reference = kalman_reference(run["plant.phi_l_meas"], STEP_SIZE)
    np.testing.assert_allclose(run["estimator.phi_l_hat"], reference[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(run["estimator.phi_l_dot_hat"], reference[:, 1], rtol=0, atol=1e-10)
    assert_meets_case(case, run)


# -- the plant with its own equations -------------------------------------------------------------

def test_the_plants_committed_equations_are_the_derivation(derived_equations):
    assert (EXAMPLES / "byo_plant" / "rod_equations.py").read_text() == derived_equations, \
        "examples/byo_plant/rod_equations.py is stale: run python examples/byo_plant/derive.py"


def test_the_derived_swing_is_the_papers_equation(rod):
    """The paper's eq. (16), phi_l'' = -u1 sin(phi_l - theta) / (m_Q l) for a
    point-mass payload, and a free fall without thrust, at random states."""
    rng = np.random.default_rng(3)
    p = dict(PAPER)
    for _ in range(20):
        state = rng.normal(0.0, 1.0, 8)
        u1, tau_y = rng.uniform(0.0, 30.0), rng.normal()
        d = rod(tuple(state), u1, tau_y, *p.values())
        assert d[:4] == tuple(state[4:])
        assert d[6] == pytest.approx(-u1 * math.sin(state[2] - state[3]) / (p["m_Q"] * p["l"]), rel=1e-12)
        assert d[7] == pytest.approx(tau_y / p["I_yy"], rel=1e-15)
        # without thrust the centre of mass falls freely: M x'' - m_l l (phi'' cos + phi'^2 sin) = 0 ...
        d0 = rod(tuple(state), 0.0, 0.0, *p.values())
        phi, phi_dot = state[2], state[6]
        x_l_ddot = d0[4] - p["l"] * (d0[6] * math.cos(phi) - phi_dot ** 2 * math.sin(phi))
        z_l_ddot = d0[5] + p["l"] * (d0[6] * math.sin(phi) + phi_dot ** 2 * math.cos(phi))
        assert p["m_Q"] * d0[4] + p["m_l"] * x_l_ddot == pytest.approx(0.0, abs=1e-12)
        assert (p["m_Q"] * d0[5] + p["m_l"] * z_l_ddot) / (p["m_Q"] + p["m_l"]) == pytest.approx(-p["g"], rel=1e-12)


def test_the_plant_agrees_with_ours_in_case1(fmu_dir, plant, tmp_path):
    """Rigid cable, no sensor noise: every state output within 1e-6 of the
    project's plant over the whole of case 1."""
    no_noise = ("--set", "plant.phi_l_noise_std=0")
    theirs = swapped_run("case1", fmu_dir, tmp_path / "byo", "--swap", f"plant={plant}", *no_noise)
    ours = swapped_run("case1", fmu_dir, tmp_path / "ours", "--set", "plant.cable_model=0", *no_noise)
    assert len(theirs["time"]) == len(ours["time"]) == 3001
    deviation = {name: float(np.max(np.abs(theirs[f"plant.{name}"] - ours[f"plant.{name}"])))
                 for name in STATE + ("phi_l_meas", "x_l", "z_l")}
    assert max(deviation.values()) <= 1e-6, deviation
    # the run is not a trivial one: the swing starts at 30 deg and the quad moves
    assert np.max(np.abs(ours["plant.x_Q"])) > 0.1
    # With our plant's integration (RK4 in 3 substeps) what is left is rounding:
    # the equations are the same, the 1e-9 above is our RK4's truncation error.
    same_steps = swapped_run("case1", fmu_dir, tmp_path / "byo3", "--swap", f"plant={plant}", *no_noise,
                             "--set", "plant.substeps=3")
    assert max(float(np.max(np.abs(same_steps[f"plant.{name}"] - ours[f"plant.{name}"]))) for name in STATE) <= 1e-12


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_the_plant_flies_the_case(fmu_dir, plant, tmp_path, case):
    run = swapped_run(case, fmu_dir, tmp_path, "--swap", f"plant={plant}")
    assert "plant.cable_slack" not in run
    assert_meets_case(case, run)



# -- every role from outside at once --------------------------------------------------------------

@needs_gcc
def test_every_role_from_outside_at_once_reruns_byte_identical(fmu_dir, c_controller, fmi3_estimator, plant, tmp_path):
    """Plant, estimator (FMI 3.0) and controller (C) all swapped: case 1 meets
    its bounds, and a second run writes the same bytes (the sensor noise is seeded)."""
    swaps = ("--swap", f"plant={plant}", "--swap", f"estimator={fmi3_estimator}", "--swap",
             f"controller={c_controller}")
    run = swapped_run("case1", fmu_dir, tmp_path / "first", *swaps)
    swapped_run("case1", fmu_dir, tmp_path / "second", *swaps)
    assert (tmp_path / "first" / "case1.csv").read_bytes() == (tmp_path / "second" / "case1.csv").read_bytes()
    assert np.std(run["plant.phi_l_meas"] - run["plant.phi_l"]) == pytest.approx(0.1, rel=0.05)  # the noise is on
    assert_meets_case("case1", run)

# -- bad values: one line that names them ---------------------------------------------------------

@pytest.mark.parametrize("role, fixture, setting, message", [
    ("controller", "c_controller", "g=0", "parameter g must be > 0, got 0"),
    ("controller", "python_controller", "I_yy=-1", "parameter I_yy must be > 0, got -1.0"),
    ("estimator", "fmi3_estimator", "sigma_v=0", "parameter sigma_v must be > 0 and finite, got 0.0"),
    ("plant", "plant", "l=-1", "parameter l must be > 0, got -1.0"),
], ids=["c-controller", "python-controller", "fmi3-estimator", "plant"])
def test_a_bad_parameter_is_refused_in_one_line_naming_it(fmu_dir, tmp_path, request, role, fixture, setting,
                                                          message):
    fmu = request.getfixturevalue(fixture)
    done = subprocess.run([*RUN, "case1", "--swap", f"{role}={fmu}", "--set", f"{role}.{setting}", "--no-plot",
                           "--fmus", str(fmu_dir), "--out", str(tmp_path)], capture_output=True, text=True,
                          env=CHECKOUT_ENV)
    assert done.returncode != 0
    assert f"error: {role} failed during initialization: {message}\n" in done.stderr, done.stderr
