"""The built FMUs against their checked-in reference results, and the reference
results against their generator, ``tests/make_references.py``.

The references are computed independently of the project's model code (see
``make_references.py``); here the *built* FMUs are run through fmpy and
compared with them, as with the Modelica Reference-FMUs.
"""

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import make_references as refs  # tests/, on pytest's pythonpath (pyproject.toml)
from stored import STORED_RTOL, assert_columns_close  # tests/: the stored tier (docs/tests.md)

#: Tolerances: the FMU against its reference (the READMEs).  A regenerated
#: reference against the checked-in CSV, written on another machine, agrees
#: within the stored tier (STORED_RTOL of each column's scale): the ESO's
#: gain comes from an ill-conditioned solve whose last bits differ between
#: processors (1.2e-12 of a column's scale, measured).
FMU_TOLERANCE = {"plant": 1e-6, "estimator": 1e-12, "controller": 1e-9, "eso": 1e-10, "wind": 1e-10, "ekf": 1e-6}
REGENERATION_TOLERANCE = STORED_RTOL


def _max_deviation(actual, expected):
    return float(np.max(np.abs(np.asarray(actual, float) - np.asarray(expected, float))))


class Slave:
    """A built FMU instantiated with fmpy, in initialization mode after construction."""

    def __init__(self, unzipped, md, name="reference"):
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()

    def set(self, **values):
        self.slave.setReal([self.vr[n] for n in values], [float(v) for v in values.values()])

    def get(self, names):
        return self.slave.getReal([self.vr[n] for n in names])

    def close(self):
        self.slave.terminate()
        # free the instance, keep the library loaded (see cosim.loading.extracted)
        self.slave.fmi2FreeInstance(self.slave.component)


@pytest.fixture(scope="module")
def unzipped(fmu_paths, tmp_path_factory):
    """component -> (extracted folder, model description) of the built FMUs."""
    out = {}
    for component, path in fmu_paths.items():
        folder = tmp_path_factory.mktemp(f"ref_{component}")
        out[component] = (extract(str(path), unzipdir=str(folder)), read_model_description(str(path)))
    return out


def _start_values(md):
    return {v.name: v.start for v in md.modelVariables}


# ------------------------------------------------------------- CSV vs generator

@pytest.mark.stored
@pytest.mark.parametrize("component", sorted(refs.GENERATORS))
def test_checked_in_reference_equals_its_generator(component):
    columns, rows = refs.GENERATORS[component]()
    csv_columns, csv_rows = refs.read_csv(refs.reference_path(component))
    assert tuple(csv_columns) == tuple(columns)
    assert csv_rows.shape == rows.shape
    assert_columns_close(rows, csv_rows, columns, rtol=REGENERATION_TOLERANCE, where=f"{component} reference")


@pytest.mark.parametrize("component", sorted(refs.GENERATORS))
def test_reference_csv_format(component):
    """A header of column names, then comma-separated values written ``%.17g``."""
    lines = refs.reference_path(component).read_text().splitlines()
    columns, rows = refs.read_csv(refs.reference_path(component))
    assert lines[0] == ",".join(columns)
    assert len(lines) == rows.shape[0] + 1
    for line in lines[1:]:
        assert all(text == "%.17g" % float(text) for text in line.split(",")), line


def test_fmu_defaults_are_the_reference_parameters(unzipped):
    """The references assume the FMUs' default parameters; a changed default shows up here."""
    # the commanded trajectory's parameters are the trajectory FMU's
    trajectory = {"omega_ref": refs.CONTROLLER_PARAMETERS["omega_ref"], "x_ref": 0.0, "z_ref": 0.0, "vx_cruise": 0.0}
    controller = {k: v for k, v in refs.CONTROLLER_PARAMETERS.items() if k not in trajectory}
    for component, parameters in (("plant", refs.PLANT_PARAMETERS),
                                  ("estimator", refs.ESTIMATOR_PARAMETERS),
                                  ("controller", controller), ("trajectory", trajectory)):
        start = _start_values(unzipped[component][1])
        for name, value in parameters.items():
            assert float(start[name]) == pytest.approx(value, rel=1e-15, abs=0), (component, name)
    start = _start_values(unzipped["estimator"][1])
    assert float(start["update_period"]) == refs.ESTIMATOR_RUN["step"]
    assert [float(start[n]) for n in ("phi_l_hat_0", "phi_l_dot_hat_0", "P_phi_l_0", "P_phi_l_dot_0")] == \
        [0.0, 0.0, *refs.ESTIMATOR_RUN["P0"]]


# ----------------------------------------------------------- built FMU vs CSV

def test_plant_fmu_matches_reference(unzipped):
    columns, expected = refs.read_csv(refs.reference_path("plant"))
    run = refs.PLANT_RUN
    slave = Slave(*unzipped["plant"])
    try:
        slave.set(**refs.PLANT_PARAMETERS, phi_l_0=run["phi_l_0"], theta_0=run["theta_0"], phi_l_noise_std=0.0)
        slave.set(u1=run["u1"], tau_y=run["tau_y"])
        slave.slave.exitInitializationMode()
        states = list(columns[1:])
        rows = [[0.0, *slave.get(states)]]
        slack = [slave.slave.getBoolean([slave.vr["cable_slack"]])[0]]
        for k in range(run["n_steps"]):
            slave.set(u1=run["u1"], tau_y=run["tau_y"])
            slave.slave.doStep(currentCommunicationPoint=k * run["step"], communicationStepSize=run["step"])
            rows.append([(k + 1) * run["step"], *slave.get(states)])
            slack.append(slave.slave.getBoolean([slave.vr["cable_slack"]])[0])
    finally:
        slave.close()
    rows = np.array(rows)
    assert not any(slack), "the reference run must keep the cable taut"
    assert rows.shape == expected.shape
    deviation = {name: _max_deviation(rows[:, i], expected[:, i]) for i, name in enumerate(columns)}
    print("plant max |FMU - reference|:", deviation)
    assert max(deviation.values()) <= FMU_TOLERANCE["plant"], deviation


def test_estimator_fmu_matches_reference(unzipped):
    columns, expected = refs.read_csv(refs.reference_path("estimator"))
    times, measurements = expected[:, 0], expected[:, 1]
    outputs = list(columns[2:])
    slave = Slave(*unzipped["estimator"])
    try:
        slave.set(phi_l_meas=measurements[0])  # the first update takes the t = 0 measurement
        slave.slave.exitInitializationMode()
        rows = [slave.get(outputs)]
        step = refs.ESTIMATOR_RUN["step"]
        for k in range(1, times.size):
            # the FMU updates at the end of each step with its current input:
            # give it the measurement of the step's end time
            slave.set(phi_l_meas=measurements[k])
            slave.slave.doStep(currentCommunicationPoint=(k - 1) * step, communicationStepSize=step)
            rows.append(slave.get(outputs))
    finally:
        slave.close()
    rows = np.array(rows)
    assert rows.shape == expected[:, 2:].shape
    deviation = {name: _max_deviation(rows[:, i], expected[:, 2 + i]) for i, name in enumerate(outputs)}
    print("estimator max |FMU - reference|:", deviation)
    assert max(deviation.values()) <= FMU_TOLERANCE["estimator"], deviation


def test_controller_fmu_matches_reference(unzipped):
    columns, expected = refs.read_csv(refs.reference_path("controller"))
    n_in = len(refs.CONTROLLER_INPUTS)
    assert tuple(columns) == refs.CONTROLLER_COLUMNS
    rows = []
    for i, row in enumerate(expected):
        slave = Slave(*unzipped["controller"], name=f"row{i}")  # a fresh controller at t = 0 per row
        try:
            inputs = dict(zip(refs.CONTROLLER_INPUTS, row[:n_in]))
            # the commanded trajectory at t = 0, as the reference takes it: at the
            # start position, at rest (the trajectory FMU's start, tests/models/test_trajectory.py)
            slave.set(**inputs, x_d=inputs["x_Q"], z_d=inputs["z_Q"])
            slave.slave.exitInitializationMode()
            rows.append(slave.get(refs.CONTROLLER_OUTPUTS))
        finally:
            slave.close()
    rows = np.array(rows)
    clipped = np.abs(expected[:, -1]) >= refs.CONTROLLER_PARAMETERS["theta_max"]
    assert 0 < clipped.sum() < len(expected) / 2
    deviation = {name: _max_deviation(rows[:, i], expected[:, n_in + i])
                 for i, name in enumerate(refs.CONTROLLER_OUTPUTS)}
    print("controller max |FMU - reference|:", deviation)
    assert max(deviation.values()) <= FMU_TOLERANCE["controller"], deviation


def run_estimator_fmu(path, unzip_to, names, expected, n_inputs):
    """Step an estimator FMU through a reference CSV: ``names`` = (inputs,
    outputs); the inputs of row k (its columns 1..n_inputs) are set before the
    step that ends at row k's time, the first row's before initialization;
    returns the outputs of every row."""
    md = read_model_description(str(path))
    slave = Slave(extract(str(path), unzipdir=str(unzip_to)), md)
    step = refs.ESTIMATOR_RUN["step"]
    inputs, outputs = names
    try:
        slave.set(**dict(zip(inputs, expected[0, 1:1 + n_inputs])))
        slave.slave.exitInitializationMode()
        rows = [slave.get(outputs)]
        for k in range(1, expected.shape[0]):
            slave.set(**dict(zip(inputs, expected[k, 1:1 + n_inputs])))
            slave.slave.doStep(currentCommunicationPoint=(k - 1) * step, communicationStepSize=step)
            rows.append(slave.get(outputs))
    finally:
        slave.close()
    return np.array(rows)


def test_eso_fmu_matches_reference(fmu_dir, tmp_path):
    """The ESO's reference uses the CDKF's measurements and schedule."""
    columns, expected = refs.read_csv(refs.reference_path("eso"))
    rows = run_estimator_fmu(fmu_dir / "CableAngleESO.fmu", tmp_path / "eso",
                             (["phi_l_meas"], list(columns[2:])), expected, 1)
    deviation = _max_deviation(rows, expected[:, 2:])
    print("ESO max |FMU - reference|:", deviation)
    assert deviation <= FMU_TOLERANCE["eso"]


def test_wind_fmu_matches_reference(fmu_dir, tmp_path):
    path = fmu_dir / "WindField.fmu"
    md = read_model_description(str(path))
    columns, expected = refs.read_csv(refs.reference_path("wind"))
    run = refs.WIND_RUN
    slave = Slave(extract(str(path), unzipdir=str(tmp_path / "wind")), md)
    outputs = list(columns[1:])
    try:
        slave.set(**{k: run[k] for k in ("mean_speed", "mean_direction", "airspeed", "altitude")})
        slave.slave.setInteger([slave.vr["turbulence_level"], slave.vr["noise_seed"]],
                               [run["turbulence_level"], run["noise_seed"]])
        slave.slave.exitInitializationMode()
        rows = [slave.get(outputs)]
        for k in range(run["n_steps"]):
            slave.slave.doStep(currentCommunicationPoint=k * run["step"], communicationStepSize=run["step"])
            rows.append(slave.get(outputs))
    finally:
        slave.close()
    deviation = _max_deviation(np.array(rows), expected[:, 1:])
    print("wind max |FMU - reference|:", deviation)
    assert deviation <= FMU_TOLERANCE["wind"]


def test_ekf_fmu_matches_reference(fmu_dir, tmp_path):
    """The EKF's reference: the CDKF's measurements, a pitch and a thrust that
    vary; the FMU's RK4 step against DOP853 (FMU_TOLERANCE: RK4's error)."""
    path = fmu_dir / "CableAngleEKF.fmu"
    start = _start_values(read_model_description(str(path)))
    for name, value in refs.EKF_PARAMETERS.items():
        assert float(start[name]) == value, name
    columns, expected = refs.read_csv(refs.reference_path("ekf"))
    rows = run_estimator_fmu(path, tmp_path / "ekf", (["phi_l_meas", "theta", "u1"], list(columns[4:])), expected, 3)
    deviation = _max_deviation(rows, expected[:, 4:])
    print("EKF max |FMU - reference|:", deviation)
    assert deviation <= FMU_TOLERANCE["ekf"]
