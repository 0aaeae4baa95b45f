"""Case 3 through the built FMUs and the real master, and its figures."""
import math

import numpy as np
import pytest

from cosim.cases import CASES
from cosim.master import Master
from cosim.results import read_csv
from cosim.system import SPATIAL
from fmus.plant3d.model import STATE_NAMES
from pure_models import run_spatial_arrays as run_case3_inprocess
from helpers import assert_lines, assert_meets_case, assert_png_of, by_name, csv_columns, run_case

#: the 3D plant FMU's names for the model's rate states
FMU_NAME = {"x_Q_dot": "vx_Q", "y_Q_dot": "vy_Q", "z_Q_dot": "vz_Q"}


@pytest.fixture(scope="module")
def case3_runs(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("case3")
    runs = {}
    for estimator, suffix in (("cdkf", ""), ("truth", "_truth")):
        run_case("case3", "--estimator", estimator, fmu_dir=fmu_dir, out=out)
        runs[estimator] = csv_columns(out / f"case3{suffix}.csv")
    runs["out"] = out
    return runs


@pytest.mark.parametrize("estimator", ["cdkf", "truth"])
def test_case3_damps_both_swings_and_holds_position(case3_runs, estimator):
    c = case3_runs[estimator]
    t = c["time"]
    assert t[-1] == pytest.approx(30.0)
    assert_meets_case("case3", {name: column for name, column in c.items()})
    assert not np.any(c["plant.cable_slack"])
    assert c["plant.theta_l"][0] == pytest.approx(math.radians(20)) and c["plant.phi_l"][0] == pytest.approx(
        math.radians(30))


def test_case3_figures(case3_runs):
    """The figures drawn from both runs' CSVs (as run.py does after the
    second run): each panel shows the named columns of each run, angles in
    degrees, labelled; the 3D path shows quad and payload.  run.py wrote
    PNGs of those figures."""
    from cosim.plots import case3d_figures

    out = case3_runs["out"]
    runs = {"A": read_csv(out / "case3.csv"), "B": read_csv(out / "case3_truth.csv")}
    path, history = case3d_figures("the title", runs)
    try:
        deg = 180.0 / math.pi
        panels = [[], [], [], [], []]
        lines_3d = []
        for i, (label, run) in enumerate(runs.items()):
            c = by_name(*run)
            t, tag = c["time"], f" ({label})"
            panels[0] += [("phi_l (longitudinal)" + tag, t, deg * c["plant.phi_l"]),
                          ("theta_l (lateral)" + tag, t, deg * c["plant.theta_l"])]
            panels[1] += [("roll phi" + tag, t, deg * c["plant.phi"]),
                          ("pitch theta" + tag, t, deg * c["plant.theta"])]
            panels[2] += [("x_Q" + tag, t, c["plant.x_Q"]), ("y_Q" + tag, t, c["plant.y_Q"])]
            # rates in rad/s, the unit of the rate metrics
            panels[3] += [("phi_l_dot" + tag, t, c["plant.phi_l_dot"]),
                          ("CDKF estimate of phi_l_dot" + tag, t, c["estimator.phi_l_dot_hat"]),
                          ("theta_l_dot" + tag, t, c["plant.theta_l_dot"]),
                          ("CDKF estimate of theta_l_dot" + tag, t, c["estimator_lat.phi_l_dot_hat"])]
            for what, estimate, actual in (("phi_l_dot", "estimator.phi_l_dot_hat", "plant.phi_l_dot"),
                                           ("theta_l_dot", "estimator_lat.phi_l_dot_hat", "plant.theta_l_dot")):
                error = c[estimate] - c[actual]
                panels[4].append((f"{what} error{tag}: RMS {math.sqrt(np.mean(error ** 2)):.3f} rad/s", t, error))
            lines_3d += [("quad" + tag, c["plant.x_Q"], c["plant.y_Q"], c["plant.z_Q"]),
                         ("payload" + tag, c["plant.x_l"], c["plant.y_l"], c["plant.z_l"])]
            if i == 0:  # the cable every 5 s, of the first run
                for n, mark in enumerate(np.arange(0.0, t[-1] + 1e-9, 5.0)):
                    k = int(np.flatnonzero(np.abs(t - mark) < 1e-9)[0])
                    lines_3d.append(("cable every 5 s" if n == 0 else "_cable",
                                     *([c[f"plant.{a}_Q"][k], c[f"plant.{a}_l"][k]] for a in "xyz")))
        assert len(history.axes) == 5
        for ax, expected, ylabel in zip(history.axes, panels, ["swing angles (deg)", "roll, pitch (deg)",
                                                               "position (m)", "swing rates (rad/s)",
                                                               "rate errors (rad/s)"]):
            assert_lines(ax, expected)
            assert ax.get_ylabel() == ylabel
            assert [text.get_text() for text in ax.get_legend().get_texts()] == [e[0] for e in expected]
        assert history.axes[-1].get_xlabel() == "time (s)"
        assert [text.get_text() for text in history.texts] == ["the title"]

        (ax,) = path.axes
        assert ax.name == "3d" and ax.get_title() == "the title"
        assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x (m)", "y (m)", "z (m)")
        assert_lines(ax, lines_3d)
        (release,) = ax.collections  # the payload at release, from the first run
        assert release.get_label() == "payload at release"
        columns, data = runs["A"]
        x, y, z = release._offsets3d
        assert (x[0], y[0], z[0]) == tuple(data[0, columns.index(f"plant.{n}_l")] for n in "xyz")

        assert_png_of(out / "case3.png", history)
        assert_png_of(out / "case3_path.png", path)
    finally:
        from matplotlib import pyplot

        pyplot.close(path)
        pyplot.close(history)


def test_case3_fmus_give_the_pure_models_numbers(fmu_dir):
    """The four FMUs through the master equal the plain in-process loop."""
    fmus = SPATIAL.fmu_paths(fmu_dir)
    result = Master(fmus, SPATIAL.wiring(), SPATIAL.order).run(
        10.0, CASES["case3"].parameters)
    assert result.error is None
    time, states, _, estimates, _ = run_case3_inprocess(stop_time=10.0)
    np.testing.assert_allclose(result.column("time"), time, rtol=0, atol=1e-12)
    for i, name in enumerate(STATE_NAMES):
        np.testing.assert_allclose(result.column(f"plant.{FMU_NAME.get(name, name)}"), states[:, i],
                                   rtol=0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(result.column("estimator_lat.phi_l_dot_hat"), estimates[:, 3], rtol=0, atol=1e-12)


def test_case3_with_the_3d_ekf_gives_the_pure_models_numbers(fmu_dir):
    """--estimator ekf: the 3D EKF's FMU in the loop equals the in-process
    loop, and the controller takes both swings from it."""
    fmus = SPATIAL.fmu_paths(fmu_dir, estimator="ekf")
    result = Master(fmus, SPATIAL.wiring(estimator="ekf"), SPATIAL.order).run(5.0, CASES["case3"].parameters)
    assert result.error is None
    time, states, _, estimates, _ = run_case3_inprocess(stop_time=5.0, estimator="ekf")
    for i, name in enumerate(STATE_NAMES):
        np.testing.assert_allclose(result.column(f"plant.{FMU_NAME.get(name, name)}"), states[:, i],
                                   rtol=0, atol=1e-12, err_msg=name)
    for i, name in enumerate(("phi_l_hat", "phi_l_dot_hat", "theta_l_hat", "theta_l_dot_hat")):
        np.testing.assert_allclose(result.column(f"estimator.{name}"), estimates[:, i], rtol=0, atol=1e-12)
    assert ("estimator.theta_l_dot_hat", "controller.theta_l_dot") in SPATIAL.wiring(estimator="ekf")
