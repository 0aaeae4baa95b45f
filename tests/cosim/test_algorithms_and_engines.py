"""The two orders of the project's master, the other engines through
run.py, and the estimator comparison."""
import importlib.util
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cosim.cases import CASES
from cosim.master import Master
from cosim.results import read_csv
from cosim.system import PLANAR
from helpers import RUN, assert_lines, assert_meets_case, assert_png_of

ROOT = Path(__file__).resolve().parents[2]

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
    for run in (gs, ja):
        assert_meets_case(case, (run.columns, run.data))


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
    assert np.isfinite(reference.data).all()  # so that NaN in the engine's run fails (assert_allclose: NaN == NaN)
    for i, name in enumerate(columns):
        first = 0
        if engine == "libcosim" and name == "plant.cable_slack":
            assert math.isnan(data[0, i])  # libcosim cannot observe a boolean at t = 0
            first = 1
        np.testing.assert_allclose(data[first:, i], reference.data[first:, i], rtol=0, atol=tolerance,
                                   err_msg=name)


def test_compare_estimators_writes_both_runs_a_table_and_a_figure(fmu_dir, tmp_path):
    done = subprocess.run([*RUN, "case1", "--compare-estimators", "--fmus", str(fmu_dir), "--out", str(tmp_path),
                           "--stop-time", "10"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "CDKF" in done.stdout and "ESO" in done.stdout
    cdkf_cols, cdkf = read_csv(tmp_path / "case1.csv")
    eso_cols, eso = read_csv(tmp_path / "case1_eso.csv")
    assert "estimator.d_hat" in eso_cols and "estimator.P_phi_l" in cdkf_cols
    # the same plant noise at every step (measured minus true angle), different estimators
    c = {name: cdkf[:, i] for i, name in enumerate(cdkf_cols)}
    e = {name: eso[:, i] for i, name in enumerate(eso_cols)}
    np.testing.assert_allclose(c["plant.phi_l_meas"] - c["plant.phi_l"], e["plant.phi_l_meas"] - e["plant.phi_l"],
                               rtol=0, atol=1e-12)
    assert np.max(np.abs(c["estimator.phi_l_dot_hat"] - e["estimator.phi_l_dot_hat"])) > 1e-3
    rate_error = e["estimator.phi_l_dot_hat"] - e["plant.phi_l_dot"]
    assert math.sqrt(np.mean(rate_error ** 2)) <= 0.25

    # the figure: each estimator's swing, rate, estimate and error, labelled, RMS error in the legend
    from matplotlib import pyplot

    from cosim.plots import estimators_figure

    runs = {"CDKF": (cdkf_cols, cdkf), "ESO": (eso_cols, eso)}
    fig = estimators_figure("the title", runs)
    pyplot.close(fig)
    deg = 180.0 / math.pi
    panels = [[], [], []]
    for label, run in (("CDKF", c), ("ESO", e)):
        t, error = run["time"], run["estimator.phi_l_dot_hat"] - run["plant.phi_l_dot"]
        panels[0].append((f"swing angle, {label} in the loop", t, deg * run["plant.phi_l"]))
        # rates in rad/s, the unit of the rate metric the table prints
        panels[1] += [(f"actual ({label} run)", t, run["plant.phi_l_dot"]),
                      (f"{label} estimate", t, run["estimator.phi_l_dot_hat"])]
        panels[2].append((f"{label}: RMS {math.sqrt(np.mean(error ** 2)):.3f} rad/s", t, error))
    assert len(fig.axes) == 3
    for ax, expected, ylabel in zip(fig.axes, panels, ["phi_l (deg)", "swing rate (rad/s)", "rate error (rad/s)"]):
        assert_lines(ax, expected)
        assert ax.get_ylabel() == ylabel
    assert [text.get_text() for text in fig.texts] == ["the title: CDKF, ESO"]
    assert_png_of(tmp_path / "case1_estimators.png", fig)


def test_engines_refuse_the_fmpy_only_algorithm_option(fmu_dir, tmp_path):
    done = subprocess.run([*RUN, "case1", "--master", "libcosim", "--algorithm", "jacobi", "--fmus", str(fmu_dir),
                           "--out", str(tmp_path), "--no-plot"], capture_output=True, text=True)
    assert done.returncode == 2 and "always steps Jacobi" in done.stderr
