"""The runner over the pure models (cosim/runner.py) against the FMU
co-simulation (cosim/master.py): every case, every variant of its system,
both algorithms, the same numbers to the bit; and what it refuses."""
import numpy as np
import pytest

from cosim.cases import CASES
from quadpayload_util.errors import ConfigurationError
from cosim.master import Master
from cosim.runner import Runner
from cosim.system import PLANAR, get_system

STOP = 3.0


def variants():
    for case_name, case in CASES.items():
        system = get_system(case.system)
        for estimator in system.estimators:
            for plant in system.plants:
                yield case_name, estimator, plant


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("case_name, estimator, plant", list(variants()))
def test_the_runner_gives_the_fmu_cosimulations_numbers(fmu_dir, case_name, estimator, plant, algorithm):
    case = CASES[case_name]
    system = get_system(case.system)
    fmus = system.fmu_paths(fmu_dir, estimator=estimator, plant=plant)
    wiring = system.wiring(estimator=estimator, plant=plant)
    parameters = {name: values for name, values in case.parameters.items() if name in fmus}
    fmu_run = Master(fmus, wiring, system.order, algorithm=algorithm).run(STOP, parameters)
    model_run = Runner(fmus, wiring, system.order, algorithm=algorithm).run(STOP, parameters)
    assert fmu_run.error is None and model_run.error is None, (fmu_run.error, model_run.error)
    assert model_run.columns == fmu_run.columns
    assert model_run.data.shape == fmu_run.data.shape == (int(round(STOP / 0.01)) + 1, len(fmu_run.columns))
    assert np.array_equal(model_run.data, fmu_run.data), \
        max((float(np.max(np.abs(model_run.data[:, i] - fmu_run.data[:, i]))), c) for i, c in enumerate(fmu_run.columns))
    # the runs move: the comparison is not between two constant tables (a cooperative plant's quads are numbered)
    moving = "plant.x_Q" if "plant.x_Q" in fmu_run.columns else "plant.z_Q_1"
    assert np.ptp(fmu_run.data[:, fmu_run.columns.index(moving)]) > 0


def test_the_runner_stops_with_the_fmus_message_and_keeps_the_good_rows(fmu_dir):
    fmus = PLANAR.fmu_paths(fmu_dir)
    for parameters in ({"plant": {"m_l": -1.0}}, {"controller": {"tau_M": float("nan")}}):
        fmu_run = Master(fmus, PLANAR.wiring(), PLANAR.order).run(1.0, parameters)
        model_run = Runner(fmus, PLANAR.wiring(), PLANAR.order).run(1.0, parameters)
        assert fmu_run.error and model_run.error == fmu_run.error
        assert len(model_run.data) == len(fmu_run.data) == 0


def test_the_runner_refuses_what_it_cannot_run(fmu_dir, tmp_path):
    foreign = tmp_path / "SomeoneElsesFilter.fmu"
    foreign.write_bytes(b"")
    with pytest.raises(ConfigurationError, match="runs the project's components only.*SomeoneElsesFilter"):
        Runner({**PLANAR.fmu_paths(fmu_dir), "estimator": foreign}, PLANAR.wiring(), PLANAR.order)
    with pytest.raises(ConfigurationError, match="plant.no_such_port"):
        Runner(PLANAR.fmu_paths(fmu_dir), PLANAR.wiring() + [("plant.no_such_port", "controller.x_Q")], PLANAR.order)
    with pytest.raises(ConfigurationError, match="no such variable"):
        Runner(PLANAR.fmu_paths(fmu_dir), PLANAR.wiring(), PLANAR.order).run(1.0, {"plant": {"m_lx": 1.0}})
    with pytest.raises(KeyError, match="unknown estimator 'kalman'"):
        PLANAR.fmu_paths(fmu_dir, estimator="kalman")


def test_the_pure_parts_of_cosim_load_no_fmi_library():
    """The runner, the cases and the systems work without fmpy or pythonfmu."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from cosim.runner import Runner\n"
            "from cosim.cases import get_case\n"
            "from cosim.system import PLANAR\n"
            "run = Runner(PLANAR.fmu_files(), PLANAR.wiring(), PLANAR.order).run(0.5, get_case('case1').parameters)\n"
            "assert run.error is None and run.data.shape == (51, 32), (run.error, run.data.shape)\n"
            "loaded = sorted(m for m in ('fmpy', 'pythonfmu') if m in sys.modules)\n"
            "print(loaded)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


@pytest.mark.parametrize("case_name", ["case1", "case4", "case5"])
def test_run_py_master_python_writes_the_fmpy_masters_csv_bytes(fmu_dir, tmp_path, case_name):
    import subprocess
    import sys

    from helpers import RUN

    outputs = {}
    for master in ("fmpy", "python"):
        done = subprocess.run([*RUN, case_name, "--stop-time", "2", "--no-plot", "--fmus", str(fmu_dir),
                               "--master", master, "--out", str(tmp_path / master)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        outputs[master] = sorted((p.name, p.read_bytes()) for p in (tmp_path / master).glob("*.csv"))
    assert outputs["python"] == outputs["fmpy"] and outputs["fmpy"]


def test_run_py_master_python_refuses_a_foreign_fmu_by_name(fmu_dir, tmp_path):
    import shutil
    import subprocess

    from helpers import RUN

    foreign = tmp_path / "TheirFilter.fmu"
    shutil.copy(fmu_dir / "CableAngleCDKF.fmu", foreign)  # a valid FMU, but no component of ours by that name
    done = subprocess.run([*RUN, "case1", "--stop-time", "1", "--no-plot", "--fmus", str(fmu_dir), "--master", "python",
                           "--swap", f"estimator={foreign}", "--out", str(tmp_path / "out")], capture_output=True,
                          text=True)
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "TheirFilter" in done.stderr and "--master fmpy" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_non_finite_input_stops_the_runner_with_the_fmus_message(fmu_dir):
    """A NaN set on an unconnected input (the plant's wind): the runner
    stops in the first step with the FMU's message, after the same rows."""
    fmus = PLANAR.fmu_paths(fmu_dir)
    parameters = {"plant": {"wind_x": float("nan")}}
    fmu_run = Master(fmus, PLANAR.wiring(), PLANAR.order).run(1.0, parameters)
    model_run = Runner(fmus, PLANAR.wiring(), PLANAR.order).run(1.0, parameters)
    assert fmu_run.error and "input wind_x must be finite" in fmu_run.error
    assert model_run.error == fmu_run.error
    assert np.array_equal(model_run.data, fmu_run.data) and len(fmu_run.data) == 1


def test_outputs_reach_the_record_as_fmi_types_them(fmu_dir):
    """A prototype that returns an int for a Real output and 2.5 for a
    Boolean one: the recorded columns hold what FMI would pass (the float,
    and true as 1.0), observed or not, and the controller gets the Real as
    a float."""
    from fmus.registry import component_class

    plant = component_class("QuadPayloadPlant")

    class Loose(plant):
        def step(self, t, dt, inputs):
            outputs = super().step(t, dt, inputs)
            return dict(outputs, cable_slack=2.5, x_Q=int(round(outputs["x_Q"])))

    seen = []

    class Watching(component_class("PayloadController")):
        def step(self, t, dt, inputs):
            seen.append(type(inputs["x_Q"]))
            return super().step(t, dt, inputs)

    fmus = PLANAR.fmu_paths(fmu_dir)
    runner = Runner(fmus, PLANAR.wiring(), PLANAR.order, classes={"plant": Loose, "controller": Watching})
    for observe in (None, lambda k, models: None):
        result = runner.run(0.05, observe=observe)
        assert result.error is None
        assert list(result.column("plant.cable_slack")[1:]) == [1.0] * 5
        assert list(result.column("plant.x_Q")[1:]) == [0.0] * 5
    assert seen and set(seen) == {float}


def test_a_sweep_worker_gives_the_same_row_on_either_back_end(fmu_dir):
    """cosim/sweeps/worker.py's ``run_one`` with ``master="python"``: the
    pure components the files name, the same metrics and series to the bit
    as over the FMU files; an unknown back-end is a row naming the choices."""
    import hashlib

    from cosim.sweeps.worker import RunConfig, run_one

    case = CASES["case1"]
    fmus = {}
    for name, path in PLANAR.fmu_paths(fmu_dir).items():
        data = path.read_bytes()
        fmus[name] = (path.name, hashlib.sha256(data).hexdigest(), data)
    config = RunConfig(key="test", connections=PLANAR.wiring(), order=PLANAR.order, algorithm="gauss-seidel",
                       stop_time=2.0, case="case1", whole=False, record=["plant.x_Q", "controller.u1"])
    parameters = {name: dict(values) for name, values in case.parameters.items()}
    parameters["plant"] = dict(parameters.get("plant", {}), m_l=0.31)
    rows = {master: run_one(config._replace(master=master), fmus, 7, parameters) for master in ("fmpy", "python")}
    fmpy, python = rows["fmpy"], rows["python"]
    assert fmpy.error == python.error == "" and fmpy.metrics and fmpy.series.shape == (201, 3)
    assert python.metrics == fmpy.metrics and python.series.tobytes() == fmpy.series.tobytes()
    assert np.ptp(fmpy.series[:, 1]) > 0
    wrong = run_one(config._replace(master="matlab"), fmus, 8, parameters)
    assert "unknown master 'matlab'; use one of fmpy, python" in wrong.error


@pytest.mark.parametrize("record", [["plant.x_Q"], ["plant.x_Q", "estimator_lat.phi_l_hat"],
                                    ["estimator_lat.phi_l_hat", "estimator_lat.phi_l_dot_hat", "controller.u1"]])
def test_a_recorded_subset_gives_the_fmu_cosimulations_numbers(fmu_dir, record):
    """Recording a subset leaves instances with no output read, one, or a
    few (the spatial EKF variant's estimator_lat feeds nothing): the same
    columns and numbers as the FMUs, to the bit."""
    case = CASES["case3"]
    system = get_system(case.system)
    fmus = system.fmu_paths(fmu_dir, estimator="ekf")
    wiring = system.wiring(estimator="ekf")
    assert not any(source.startswith("estimator_lat.") for source, _ in wiring)
    fmu_run = Master(fmus, wiring, system.order).run(1.0, case.parameters, record=record)
    model_run = Runner(fmus, wiring, system.order).run(1.0, case.parameters, record=record)
    assert fmu_run.error is None and model_run.error is None, (fmu_run.error, model_run.error)
    assert model_run.columns == fmu_run.columns == ["time"] + record
    assert np.array_equal(model_run.data, fmu_run.data)
    assert np.ptp(fmu_run.data[:, 1]) > 0
