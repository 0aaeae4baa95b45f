"""Cases 4 and 6, whose cable goes slack, through the built FMUs and run.py;
their figures."""
import math

import numpy as np
import pytest

from cosim.cases import CASES, case_metrics
from pure_models import run_inprocess
from cosim.master import Master
from cosim.results import read_csv
from cosim.system import PLANAR
from helpers import assert_lines, assert_png_of, by_name, run_case


@pytest.fixture(scope="module")
def runs(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("case4")
    run_case("case4", fmu_dir=fmu_dir, out=out)
    run_case("case6", "--no-plot", fmu_dir=fmu_dir, out=out)
    return out


def _columns(path):
    columns, data = read_csv(path)
    return by_name(columns, data), (columns, data)


@pytest.mark.parametrize("case", ["case4", "case6"])
def test_the_controller_recovers_after_the_jerk(runs, case):
    """The other cases' bounds hold over the last 10 s; the cable went slack
    (the tension 0, the distance below l), snapped taut with one jerk that
    lost energy, and stays taut after it."""
    c, (columns, data) = _columns(runs / f"{case}.csv")
    rows = case_metrics(CASES[case], columns, data)
    assert all(ok for _, _, ok in rows if ok is not None), rows
    slack = c["plant.cable_slack"] > 0.5
    assert 10 <= np.sum(slack) <= 100
    l = 0.75
    assert np.all(c["plant.cable_tension"] >= 0.0) and np.all(c["plant.cable_distance"] <= l)
    inside = c["plant.cable_distance"] < l
    assert np.any(inside) and np.all(slack[inside]) and np.all(c["plant.cable_tension"][inside] == 0.0)
    jumps = np.diff(c["plant.cable_energy_lost"])
    assert np.sum(jumps > 0) == 1 and 0.5 < np.max(jumps) < 2.0 and np.all(jumps >= 0)
    last_slack = np.flatnonzero(slack)[-1]
    assert np.all(c["plant.cable_distance"][last_slack + 1:] == l)


def test_case4_starts_slack_and_the_rigid_rod_gets_it_wrong(runs):
    """Released above the horizontal, the cable is slack at once; the rigid
    rod holds the payload there and pushes (negative tension), and its swing
    departs from the cable's by tens of degrees; both recover."""
    c, _ = _columns(runs / "case4.csv")
    r, _ = _columns(runs / "case4_rigid.csv")
    assert c["plant.cable_slack"][0] and c["plant.cable_tension"][0] == 0.0
    assert r["plant.cable_tension"][0] < 0.0 and np.all(r["plant.cable_energy_lost"] == 0.0)
    assert np.all(r["plant.cable_distance"] == 0.75)
    assert math.degrees(np.max(np.abs(c["plant.phi_l"] - r["plant.phi_l"]))) > 5.0
    assert math.degrees(math.sqrt(np.mean(r["plant.phi_l"][r["time"] >= 20.0] ** 2))) <= 2.0


def test_case4_fmus_give_the_pure_models_numbers(fmu_dir):
    """Through slack and jerk, the FMUs under the master equal the in-process
    loop over the pure models to 1e-12."""
    parameters = CASES["case4"].parameters
    result = Master(PLANAR.fmu_paths(fmu_dir), PLANAR.wiring(), PLANAR.order).run(5.0, parameters)
    assert result.error is None
    reference = run_inprocess(5.0, parameters)
    from pure_models import COLUMNS

    for i, name in enumerate(COLUMNS):
        np.testing.assert_allclose(result.column(name), reference[:, i], rtol=0, atol=1e-12, err_msg=name)


def test_case4_reruns_byte_for_byte(runs, fmu_dir, tmp_path):
    run_case("case4", "--no-plot", fmu_dir=fmu_dir, out=tmp_path)
    for name in ("case4.csv", "case4_rigid.csv"):
        assert (tmp_path / name).read_bytes() == (runs / name).read_bytes()


def test_case4_figures(runs):
    """Each panel shows the named columns of both runs (the cable's solid,
    the rigid rod's dashed), the slack intervals shaded; run.py wrote PNGs of
    the whole run and of the slack phase."""
    from matplotlib import pyplot

    from cosim.plots import cable_figure, slack_intervals

    data = {"A": read_csv(runs / "case4.csv"), "rigid": read_csv(runs / "case4_rigid.csv")}
    fig = cable_figure("the title", data)
    zoom = cable_figure("the title", data, (0.0, 3.0))
    try:
        deg = 180.0 / math.pi
        panels = [[] for _ in range(8)]
        for i, (label, run) in enumerate(data.items()):
            c = by_name(*run)
            t, tag = c["time"], f" ({label})"
            panels[0].append(("phi_l" + tag, t, deg * c["plant.phi_l"]))
            panels[1].append(("tension" + tag, t, c["plant.cable_tension"]))
            panels[2].append(("|X_Q - X_l|" + tag, t, c["plant.cable_distance"]))
            panels[3] += [("x_Q" + tag, t, c["plant.x_Q"]), ("z_Q" + tag, t, c["plant.z_Q"])]
            panels[4] += [("vx_Q" + tag, t, c["plant.vx_Q"]), ("vz_Q" + tag, t, c["plant.vz_Q"])]
            panels[5] += [("x_Q - x_d" + tag, t, c["plant.x_Q"] - c["trajectory.x_d"]),
                          ("z_Q - z_d" + tag, t, c["plant.z_Q"] - c["trajectory.z_d"])]
            panels[6].append(("theta" + tag, t, deg * c["plant.theta"]))
            error = c["estimator.phi_l_dot_hat"] - c["plant.phi_l_dot"]
            panels[7].append((f"rate error{tag}: RMS {math.sqrt(np.mean(error ** 2)):.3f} rad/s", t, error))
            if i == 0:  # the commands, once: both runs have the same
                panels[3] += [("commanded x_d", t, c["trajectory.x_d"]), ("commanded z_d", t, c["trajectory.z_d"])]
                panels[4] += [("commanded vx_d", t, c["trajectory.vx_d"]),
                              ("commanded vz_d", t, c["trajectory.vz_d"])]
        c, _ = _columns(runs / "case4.csv")
        intervals = slack_intervals(c["time"], c["plant.cable_slack"])
        assert intervals and intervals[0][0] == 0.0
        flagged = c["time"][1:][c["plant.cable_slack"][1:] > 0.5]
        assert all(any(a < t <= b + 1e-9 for a, b in intervals) for t in flagged)
        for ax, expected, ylabel in zip(fig.axes, panels, ["swing phi_l (deg)", "cable tension (N)",
                                                           "quad-payload distance (m)", "position (m)",
                                                           "speed (m/s)", "tracking error (m)", "pitch (deg)",
                                                           "rate error (rad/s)"]):
            assert_lines(ax, expected)
            assert ax.get_ylabel() == ylabel
            shaded = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches]
            np.testing.assert_allclose(shaded, intervals)
        legend = [text.get_text() for text in fig.axes[0].get_legend().get_texts()]
        assert legend == ["cable slack", "phi_l (A)", "phi_l (rigid)"]
        assert [text.get_text() for text in fig.texts] == ["the title"]
        assert zoom.axes[0].get_xlim() == (0.0, 3.0)
        assert [text.get_text() for text in zoom.texts] == ["the title (t = 0 to 3 s)"]
        assert_png_of(runs / "case4.png", fig)
        assert_png_of(runs / "case4_slack.png", zoom)
    finally:
        pyplot.close(fig)
        pyplot.close(zoom)


@pytest.mark.parametrize("case", ["case1", "case2", "case3"])
def test_paper_cases_are_the_same_bytes_with_the_rod_and_the_cable(fmu_dir, case):
    """Where the cable stays taut the two models run the same arithmetic: the
    FMUs' recorded outputs with cable_model = 0 and 1 are identical (so are
    the CSVs written from them)."""
    from cosim.system import get_system

    spec = CASES[case]
    system = get_system(spec.system)
    results = []
    for model in (0, 1):
        parameters = {k: dict(v) for k, v in spec.parameters.items()}
        parameters.setdefault("plant", {})["cable_model"] = model
        result = Master(system.fmu_paths(fmu_dir), system.wiring(), system.order).run(spec.stop_time, parameters)
        assert result.error is None
        results.append(result)
    assert results[0].columns == results[1].columns
    assert np.array_equal(results[0].data, results[1].data)
    assert not np.any(results[1].column("plant.cable_slack"))
