"""The system as an SSP archive, run in libcosim and ecos, against our master.

What these tests pin down (details in cosim/ssp/ and cosim/engines/):

* the SSD is valid SSP 1.0 and gives back our connections and cases;
* libcosim and ecos run both cases, and agree with each other to ~1e-14;
* libcosim applies each component's first parameter set, ecos the named one;
* our master in Jacobi mode matches libcosim to 1e-9 on every recorded
  variable: it initializes the engines' way (all FMUs enter initialization,
  the outputs' start values cross, then all leave it), see cosim/master.py.
"""
import importlib.util
import math
import zipfile

import numpy as np
import pytest
from lxml import etree

from cosim.cases import CASES as ALL_CASES, Case
from cosim.engines import EcosError, LibcosimError, import_ecospy, run_ecos, run_libcosim
from cosim.master import Master
from cosim.ssp import (NS, SSD_NAME, SSPError, parameter_set_names, read_connections, validate_ssd,
                       write_ssp)
from cosim.system import PLANAR, STEP_SIZE

#: The planar system's cases (case3 belongs to the spatial system).
CASES = {name: case for name, case in ALL_CASES.items() if case.system == "planar"}

STOP = 5.0  # s: enough for the comparisons; the full cases were run by hand (see the report)
N_ROWS = int(round(STOP / STEP_SIZE)) + 1
BOOLEANS = ["plant.cable_slack"]
#: The cells a libcosim run holds NaN in: it cannot record a boolean at t = 0.
LIBCOSIM_NAN = [(0, name) for name in BOOLEANS]


def _require(engine):
    """Skip, saying why, where an engine is not installed (it is not a
    dependency of the package: pip install -e ".[engines]")."""
    if engine == "libcosim":
        try:
            import libcosimpy.CosimExecution  # noqa: F401
        except (ImportError, OSError) as error:
            pytest.skip(f"{engine} is not available here: {error}")
    else:
        if importlib.util.find_spec("ecospy") is None:
            pytest.skip("ecos is not available here: ecospy is not installed")
        import_ecospy()  # installed, then it must load: the engines extra brings its libtbb


@pytest.fixture(scope="module")
def ssp_files(fmu_paths, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ssp")
    return {
        "all": write_ssp(folder / "all.ssp", fmu_paths, PLANAR.connections, CASES),
        "case1": write_ssp(folder / "case1.ssp", fmu_paths, PLANAR.connections, CASES, case_names=["case1"]),
        "case2": write_ssp(folder / "case2.ssp", fmu_paths, PLANAR.connections, CASES, case_names=["case2"]),
        "case2_first": write_ssp(folder / "case2_first.ssp", fmu_paths, PLANAR.connections, CASES,
                                 case_names=["case2", "case1"]),
    }


@pytest.fixture(scope="module")
def runs(fmu_paths, ssp_files):
    """Each engine's (and the master's) run of a case, made once and shared."""
    cache = {}

    def get(kind, case):
        if (kind, case) not in cache:
            if kind == "libcosim":
                _require("libcosim")
                cache[kind, case] = run_libcosim(ssp_files[case], STOP)
            elif kind == "ecos":
                _require("ecos")
                cache[kind, case] = run_ecos(ssp_files["all"], STOP, case)
            elif kind == "jacobi":
                result = Master(fmu_paths, PLANAR.connections, PLANAR.order, algorithm="jacobi").run(STOP, CASES[case].parameters)
                assert result.error is None, result.error
                cache[kind, case] = (result.columns, result.data)
        return cache[kind, case]

    return get


def _column(columns, data, name):
    return data[:, columns.index(name)]


def _max_difference(a, b, nan_in_a=()):
    """Largest |a - b| over every recorded output and the time, by column
    name; with the column and row where it is.  A NaN on either side fails,
    except in the cells ``nan_in_a`` (row, column name), where ``a`` must be
    NaN and nothing is compared (libcosim's booleans at t = 0)."""
    (a_cols, a_data), (b_cols, b_data) = a, b
    assert a_cols == b_cols, f"the columns differ:\n{a_cols}\n{b_cols}"
    assert a_data.shape == b_data.shape
    documented = np.zeros(a_data.shape, bool)
    for row, name in nan_in_a:
        documented[row, a_cols.index(name)] = True
    for data, expected, which in ((a_data, documented, "first"), (b_data, np.zeros_like(documented), "second")):
        rows, cols = np.nonzero(np.isnan(data) != expected)
        assert not len(rows), f"the {which} run has NaN (or lacks it) in " + ", ".join(
            f"{a_cols[c]} at t = {a_data[r, 0]:g}" for r, c in zip(rows[:5], cols[:5]))
    diff = np.abs(a_data - b_data)
    diff[documented] = 0.0  # NaN on one side, by design: checked above
    row, col = np.unravel_index(np.argmax(diff), diff.shape)
    return float(diff[row, col]), a_cols[col], float(a_data[row, 0])


# -- the SSD -------------------------------------------------------------------------------

def test_ssd_validates_against_the_ssp_schema(ssp_files):
    for name, path in ssp_files.items():
        assert validate_ssd(path) == [], name


def test_every_ssp_the_build_writes_carries_omsimulators_annotation(fmu_dir):
    """OMSimulator takes the system's type and step from an org.openmodelica
    annotation on the root system; the SSD stays valid SSP 1.0 with it."""
    # the namespace OMSimulator recognizes, spelt out here independently of cosim/ssp/
    ns = dict(NS, oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd")
    written = sorted(fmu_dir.parent.glob("*.ssp"))
    assert {p.name for p in written} >= {"QuadPayload.ssp", "case1.ssp", "case2.ssp"}
    for path in written:
        assert validate_ssd(path) == [], path.name
        root = etree.fromstring(zipfile.ZipFile(path).read(SSD_NAME))
        masters = root.findall("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']"
                               "/oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", ns)
        assert len(masters) == 1, path.name
        assert masters[0].get("description") == "oms-ma"
        assert float(masters[0].get("stepSize")) == STEP_SIZE, path.name


def test_validate_ssd_reports_each_kind_of_problem(ssp_files, tmp_path):
    root = etree.fromstring(zipfile.ZipFile(ssp_files["all"]).read(SSD_NAME))
    del root.attrib["version"]                                    # the SSD schema
    real = root.find(".//ssv:ParameterSet/ssv:Parameters/ssv:Parameter/ssv:Real", NS)
    real.set("value", "thirty degrees")                           # the parameter-values schema
    root.find(".//ssd:Connection", NS).set("endConnector", "no_such_input")  # consistency
    broken = tmp_path / "SystemStructure.ssd"
    broken.write_bytes(etree.tostring(root))
    problems = validate_ssd(broken)
    text = "\n".join(problems)
    assert "'version'" in text, text
    assert "thirty degrees" in text and "parameter set 'case1'" in text, text
    assert "no connector 'no_such_input'" in text, text
    assert validate_ssd(tmp_path / "missing.ssp") != []


def test_read_connections_round_trips_the_system(ssp_files, fmu_paths, tmp_path):
    connections, components = read_connections(ssp_files["all"])
    assert connections == [tuple(c) for c in PLANAR.connections]
    assert components == {name: f"resources/{path.name}" for name, path in fmu_paths.items()}
    # A bare SSD (an extracted archive) reads the same.
    with zipfile.ZipFile(ssp_files["all"]) as zf:
        zf.extract(SSD_NAME, tmp_path)
    assert read_connections(tmp_path / SSD_NAME) == (connections, components)


def test_archive_holds_the_fmus_and_one_named_set_per_case(ssp_files, fmu_paths):
    with zipfile.ZipFile(ssp_files["all"]) as zf:
        for name, path in fmu_paths.items():
            assert zf.read(f"resources/{path.name}") == path.read_bytes(), name
    # Every component has a set for every case, in order (libcosim takes the first).
    assert parameter_set_names(ssp_files["all"]) == {name: list(CASES) for name in fmu_paths}
    assert list(CASES)[:2] == ["case1", "case2"]
    assert parameter_set_names(ssp_files["case2"]) == {name: ["case2"] for name in fmu_paths}


def test_parameter_sets_hold_the_cases_values_exactly(ssp_files):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp_files["all"]))
    found = {}
    for component in ssd.system.elements:
        for binding in component.parameterBindings:
            for parameter_set in binding.parameterValues:
                values = {p.name: float(p.value) for p in parameter_set.parameters}
                if values:
                    found.setdefault(parameter_set.name, {})[component.name] = values
    # Only the values the cases set: everything else stays the FMUs' start values.
    assert found == {name: case.parameters for name, case in CASES.items()}
    assert found["case1"]["plant"]["phi_l_0"] == math.radians(30.0)  # bit for bit


def test_write_ssp_refuses_what_does_not_fit(fmu_paths, tmp_path):
    bad_port = [("plant.x_Q", "controller.no_such_input")]
    with pytest.raises(SSPError, match=r"^cannot write the SSP:\n  controller.no_such_input: \S+PayloadController.fmu "
                                       r"has no variable 'no_such_input'$"):
        write_ssp(tmp_path / "a.ssp", fmu_paths, bad_port, CASES)
    with pytest.raises(SSPError, match=r"^cannot write the SSP:\n  c: plant.x_Q: its causality is output; only "
                                       r"parameters and inputs can be set$"):
        write_ssp(tmp_path / "b.ssp", fmu_paths, PLANAR.connections, {"c": Case("c", 1.0, {"plant": {"x_Q": 1.0}})})
    with pytest.raises(SSPError, match="unknown case"):
        write_ssp(tmp_path / "c.ssp", fmu_paths, PLANAR.connections, CASES, case_names=["case9"])
    assert not list(tmp_path.iterdir())  # nothing half written


# -- the engines ---------------------------------------------------------------------------

def _expected_columns(fmu_paths):
    from fmpy import read_model_description

    columns = ["time"]
    for name, path in fmu_paths.items():
        columns += [f"{name}.{v.name}" for v in read_model_description(str(path)).modelVariables
                    if v.causality == "output"]
    return columns


def _check_trajectories(case, columns, data, engine):
    assert data.shape == (N_ROWS, len(columns))
    t = _column(columns, data, "time")
    np.testing.assert_allclose(t, np.arange(N_ROWS) * STEP_SIZE, rtol=0, atol=1e-12)
    values = data[:, 1:].copy()
    if engine == "libcosim":
        for name in BOOLEANS:
            assert math.isnan(data[0, columns.index(name)])  # documented: not observable at t = 0
            values[0, columns.index(name) - 1] = 0.0
    assert np.isfinite(values).all()
    assert (values[:, [columns.index(b) - 1 for b in BOOLEANS]] == 0).all()  # the cable stays taut
    x, z = _column(columns, data, "plant.x_Q"), _column(columns, data, "plant.z_Q")
    phi, theta = _column(columns, data, "plant.phi_l"), _column(columns, data, "plant.theta")
    assert np.abs(z).max() < 0.3 and np.abs(theta).max() < math.radians(35)
    if case == "case1":
        assert phi[0] == math.radians(30.0)                     # the case1 set was applied
        assert x[0] == 0.0 and np.abs(x).max() < 1.0            # hover, position held
        late = t >= STOP - 1.0
        assert np.abs(phi[late]).max() < math.radians(5)       # the swing is damped
    else:
        assert phi[0] == 0.0                                    # not case1's 30 deg
        vx = _column(columns, data, "plant.vx_Q")
        assert 1.0 < vx[-1] < 3.5 and x[-1] > 3.0               # cruising along x towards 3 m/s
        x_d = _column(columns, data, "trajectory.x_d")
        assert np.all(np.diff(x_d) >= 0) and abs(x[-1] - x_d[-1]) < 0.5


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_libcosim_runs_the_case(case, runs, fmu_paths):
    columns, data = runs("libcosim", case)
    assert columns == _expected_columns(fmu_paths)
    _check_trajectories(case, columns, data, "libcosim")


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_ecos_runs_the_named_set_and_agrees_with_libcosim(case, runs, fmu_paths):
    columns, data = runs("ecos", case)
    assert columns == _expected_columns(fmu_paths)
    _check_trajectories(case, columns, data, "ecos")
    # Same algorithm, same initialization: equal up to rounding (ecos adds up
    # its time in floating point, libcosim counts nanoseconds).
    difference, where, when = _max_difference(runs("libcosim", case), (columns, data), LIBCOSIM_NAN)
    assert difference < 1e-9, f"{where} differs by {difference:.3g} at t = {when}"


def test_libcosim_applies_each_components_first_parameter_set(ssp_files, runs):
    _require("libcosim")
    stop = 1.0
    rows = int(round(stop / STEP_SIZE)) + 1
    for archive, case in (("all", "case1"), ("case2_first", "case2")):
        columns, data = run_libcosim(ssp_files[archive], stop)
        alone_columns, alone = runs("libcosim", case)
        assert columns == alone_columns
        np.testing.assert_array_equal(data, alone[:rows], err_msg=f"{archive}.ssp should run {case}")


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_master_jacobi_matches_libcosim(case, runs):
    """Jacobi mode initializes and steps as libcosim does: same numbers."""
    difference, where, when = _max_difference(runs("libcosim", case), runs("jacobi", case), LIBCOSIM_NAN)
    assert difference < 1e-9, f"{where} differs by {difference:.3g} at t = {when}"


def _one_case_ssp(fmu_paths, folder, parameters):
    """An archive whose only parameter set is ``parameters``."""
    cases = {"bad": Case(title="test case", stop_time=1.0, parameters=parameters)}
    return write_ssp(folder / "one.ssp", fmu_paths, PLANAR.connections, cases)


def test_libcosim_reports_a_failing_step_with_the_fmus_message(fmu_paths, tmp_path):
    _require("libcosim")
    # the plant blows up (no thrust limit; the rigid rod: a cable would chatter, slack and taut, before)
    ssp = _one_case_ssp(fmu_paths, tmp_path, {"controller": {"kp_x": 1e12, "u1_max": 1e300}, "plant": {"cable_model": 0}})
    # (it stops when its state leaves the model's validity, 10 km out, before it is no longer finite)
    with pytest.raises(LibcosimError, match=r"libcosim failed in the step from t = .*plant.*"
                                            r"(no longer finite|the run has diverged)") as info:
        run_libcosim(ssp, 1.0)
    assert info.value.columns[0] == "time" and 1 < len(info.value.data) < 101  # the rows before the failure
    assert np.isfinite(info.value.data[1:5, 1:]).all()


def test_libcosim_reports_a_bad_parameter_instead_of_aborting(fmu_paths, tmp_path):
    _require("libcosim")
    ssp = _one_case_ssp(fmu_paths, tmp_path, {"plant": {"m_l": -1.0}})
    # In-process, libcosim would abort this very process (std::terminate).
    with pytest.raises(LibcosimError, match=r"SIGABRT.*m_l must be >= 0, got -1"):
        run_libcosim(ssp, 1.0)


def test_ecos_reports_a_bad_parameter_it_does_not_notice_itself(fmu_paths, tmp_path):
    _require("ecos")
    ssp = _one_case_ssp(fmu_paths, tmp_path, {"plant": {"m_l": -1.0}})
    # ecos ignores the fmi2Error of fmi2ExitInitializationMode and steps on;
    # the failed plant's outputs are NaN, which run_ecos reports.
    with pytest.raises(EcosError, match=r"non-finite output at t = 0.*plant\."):
        run_ecos(ssp, 1.0, "bad")


def test_ecos_reports_a_blow_up_that_it_does_not_notice_itself(fmu_paths, tmp_path):
    _require("ecos")
    ssp = _one_case_ssp(fmu_paths, tmp_path, {"controller": {"kp_x": 1e12, "u1_max": 1e300}})
    with pytest.raises(EcosError, match=r"non-finite output at t = .*plant\.x_Q"):
        run_ecos(ssp, 1.0, "bad")


def test_engines_refuse_bad_arguments(ssp_files, tmp_path):
    with pytest.raises(LibcosimError, match="no such SSP"):
        run_libcosim(tmp_path / "missing.ssp", 1.0)
    with pytest.raises(LibcosimError, match="not a whole number"):
        run_libcosim(ssp_files["case1"], 1.005)
    with pytest.raises(EcosError, match="no such SSP"):
        run_ecos(tmp_path / "missing.ssp", 1.0, "case1")
    with pytest.raises(EcosError, match=r"no parameter set named 'case3'; it has case1, case2"):
        run_ecos(ssp_files["all"], 1.0, "case3")
    with pytest.raises(EcosError, match="step size must be"):
        run_ecos(ssp_files["all"], 1.0, "case1", step_size=0.0)
