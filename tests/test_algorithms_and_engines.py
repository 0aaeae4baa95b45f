"""The two orders of the project's master, the other engines through
run.py, and the estimator comparison."""
import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.cases import CASES
from cosim.master import Master
from cosim.results import read_csv
from cosim.system import PLANAR

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "cosim" / "run.py")]

#: Measured max |Gauss-Seidel - Jacobi| over the whole case (x_Q in m; phi_l,
#: theta in rad): case 1 0.104 / 0.057 / 0.074, case 2 0.031 / 0.0027 / 0.006.
#: The bounds leave about 50 % margin.
BOUNDS = {"case1": {"plant.x_Q": 0.15, "plant.phi_l": 0.09, "plant.theta": 0.11},
          "case2": {"plant.x_Q": 0.05, "plant.phi_l": 0.005, "plant.theta": 0.01}}


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_jacobi_and_gauss_seidel_differ_by_a_bounded_amount(fmu_paths, case):
    """Jacobi delays each connection by one step (the controller sees the
    swing estimate two steps late) and starts from the outputs' start values;
    the trajectories differ, by a bounded amount, and both meet the case."""
    c = CASES[case]
    runs = {a: Master(fmu_paths, PLANAR.connections, PLANAR.order, algorithm=a).run(c.stop_time, c.parameters)
            for a in ("gauss-seidel", "jacobi")}
    gs, ja = runs["gauss-seidel"], runs["jacobi"]
    assert gs.error is None and ja.error is None
    for name, bound in BOUNDS[case].items():
        difference = np.max(np.abs(gs.column(name) - ja.column(name)))
        assert 1e-4 < difference <= bound, (name, difference)
    x, t = ja.column("plant.x_Q"), ja.column("time")
    if case == "case1":
        assert np.max(np.abs(x)) <= 1.0 and abs(x[-1]) <= 0.1
        assert math.degrees(math.sqrt(np.mean(ja.column("plant.phi_l")[t >= 20] ** 2))) <= 2.0
    else:
        assert abs(x[-1] - 150.0) <= 0.2


@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_run_py_runs_a_case_in_another_engine(fmu_dir, fmu_paths, tmp_path, engine):
    """--master writes the same CSV as the project's master in Jacobi mode."""
    if importlib.util.find_spec("libcosimpy" if engine == "libcosim" else "ecospy") is None:
        pytest.skip(f"{engine} is not installed")
    done = subprocess.run([*RUN, "case1", "--master", engine, "--fmus", str(fmu_dir), "--out", str(tmp_path),
                           "--stop-time", "3", "--no-plot"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert f"{engine}, jacobi" in done.stdout
    columns, data = read_csv(tmp_path / "case1.csv")
    reference = Master(fmu_paths, PLANAR.connections, PLANAR.order, algorithm="jacobi").run(3.0, CASES["case1"].parameters)
    assert columns == reference.columns
    tolerance = 1e-9 if engine == "libcosim" else 1e-6  # ecos accumulates its time in floating point
    for i, name in enumerate(columns):
        if name.endswith("cable_slack"):
            continue  # libcosim cannot observe booleans at t = 0 (NaN there)
        np.testing.assert_allclose(data[:, i], reference.data[:, i], rtol=0, atol=tolerance, err_msg=name)


def test_compare_estimators_writes_both_runs_a_table_and_a_figure(fmu_dir, tmp_path):
    done = subprocess.run([*RUN, "case1", "--compare-estimators", "--fmus", str(fmu_dir), "--out", str(tmp_path),
                           "--stop-time", "10"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "CDKF" in done.stdout and "ESO" in done.stdout
    assert (tmp_path / "case1_estimators.png").stat().st_size > 10_000
    cdkf_cols, cdkf = read_csv(tmp_path / "case1.csv")
    eso_cols, eso = read_csv(tmp_path / "case1_eso.csv")
    assert "estimator.d_hat" in eso_cols and "estimator.P_phi_l" in cdkf_cols
    # the same plant noise, different estimators
    np.testing.assert_array_equal(cdkf[0, cdkf_cols.index("plant.phi_l_meas")],
                                  eso[0, eso_cols.index("plant.phi_l_meas")])
    rate_error = eso[:, eso_cols.index("estimator.phi_l_dot_hat")] - eso[:, eso_cols.index("plant.phi_l_dot")]
    assert math.sqrt(np.mean(rate_error ** 2)) <= 0.25


def test_engines_refuse_the_fmpy_only_algorithm_option(fmu_dir, tmp_path):
    done = subprocess.run([*RUN, "case1", "--master", "libcosim", "--algorithm", "jacobi", "--fmus", str(fmu_dir),
                           "--out", str(tmp_path), "--no-plot"], capture_output=True, text=True)
    assert done.returncode == 2 and "always steps Jacobi" in done.stderr
