"""What each case's figure shows, read from the matplotlib objects: the
quantities its bounds judge, in the bounds' units, the bounds drawn as lines
at their values (cosim/cases.py gives them), the trailing angles, the
commands; figures and the animation of a run that lacks the controller's
and the estimator's outputs; the sweep's figure; the progress bars; the
choice of the animation's format on the command line."""
import io
import math
import subprocess

import numpy as np
import pytest

from helpers import RUN, by_name

import cosim
from cosim.cases import get_case

DEG = 180.0 / math.pi


@pytest.fixture(scope="module")
def runs(fmu_dir):
    """Real runs through the fmpy master, each no longer than its case's
    windows need: ``{case: (columns, data)}``."""
    stops = {"case1": 30.0, "case2": 100.0, "case5": 60.0, "case6": 30.0, "case3": 30.0, "case7": 30.0}
    out = {}
    for case, stop in stops.items():
        sim = cosim.simulate(case, stop_time=stop, fmus=fmu_dir)
        assert sim.error is None, sim.error
        out[case] = (list(sim.result.columns), np.array(sim.result.data))
    return out


@pytest.fixture(autouse=True)
def close_figures():
    yield
    from matplotlib import pyplot

    pyplot.close("all")


def axes_by_ylabel(fig):
    return {ax.get_ylabel(): ax for ax in fig.axes if ax.get_ylabel()}


def line(ax, label):
    found = [ln for ln in ax.lines if ln.get_label() == label]
    assert len(found) == 1, (label, [ln.get_label() for ln in ax.lines])
    return found[0]


def bound_lines(ax, metric):
    """The y values of the lines drawn for ``metric``'s bound on ``ax``
    (the +bound line is labelled, the -bound one hidden from the legend)."""
    prefix = f"bound: {metric.label} {metric.bound_text}"
    return sorted({float(y) for ln in ax.lines if ln.get_label().lstrip("_").startswith(prefix)
                   for y in ln.get_ydata()})


def assert_bound(fig, metric, ylabel, centre=0.0, span=None):
    """``metric``'s bound is drawn on the panel labelled ``ylabel`` (whose
    unit is the metric's) at ``centre +- bound``; over ``span`` if given."""
    assert ylabel.endswith(f"({metric.unit})"), (metric.label, ylabel)
    ax = axes_by_ylabel(fig)[ylabel]
    assert bound_lines(ax, metric) == pytest.approx(sorted([centre - metric.bound, centre + metric.bound]),
                                                    abs=1e-12), metric.label
    if span is not None:
        (drawn,) = [ln for ln in ax.lines if ln.get_label().startswith(f"bound: {metric.label}")]
        np.testing.assert_allclose(drawn.get_xdata(), span, atol=1e-9)


def metric(case, label):
    (m,) = [m for m in get_case(case).metrics if m.label == label]
    return m


def commanded(c, name):
    """The commanded ``name`` as a run recorded it: the trajectory
    component's where the system has one, else the controller's."""
    return c[f"trajectory.{name}"] if f"trajectory.{name}" in c else c[f"controller.{name}"]


def window(c, start, stop):
    return (c["time"] >= start) & (c["time"] <= stop)


def test_case1_figure_draws_every_bound_in_its_unit(runs):
    from cosim.plots import case_figure

    columns, data = runs["case1"]
    c = by_name(columns, data)
    fig = case_figure("case 1", {"CDKF in the loop": runs["case1"]}, get_case("case1").metrics)
    assert_bound(fig, metric("case1", "peak |x_Q|"), "x_Q (m)")
    assert_bound(fig, metric("case1", "|x_Q| at end"), "x_Q (m)", span=(27.0, 30.0))
    assert_bound(fig, metric("case1", "peak |z_Q|"), "z_Q (m)")
    assert_bound(fig, metric("case1", "peak |theta|"), "pitch theta (deg)")
    assert_bound(fig, metric("case1", "RMS swing, last 10 s"), "swing angle phi_l (deg)", span=(20.0, 30.0))
    assert_bound(fig, metric("case1", "RMS swing-rate estimation error"), "rate error (rad/s)")
    # the swing-rate error is the estimate minus the truth, in the metric's rad/s, its RMS in the legend
    ax = axes_by_ylabel(fig)["rate error (rad/s)"]
    error = c["estimator.phi_l_dot_hat"] - c["plant.phi_l_dot"]
    rms = math.sqrt(np.mean(error ** 2))
    drawn = line(ax, f"CDKF - actual: RMS {rms:.3f} rad/s")
    np.testing.assert_allclose(drawn.get_ydata(), error, rtol=0, atol=1e-15)
    # the swing rate in rad/s, with deg/s on a second axis
    rate = axes_by_ylabel(fig)["swing rate (rad/s)"]
    np.testing.assert_allclose(line(rate, "actual").get_ydata(), c["plant.phi_l_dot"], rtol=0, atol=0)
    (second,) = [a for a in rate.child_axes]
    assert second.get_ylabel() == "(deg/s)"
    # no panel is left unlabelled, and every label says its unit
    for ax in fig.axes:
        if ax.get_ylabel() and ax not in rate.child_axes:
            assert ax.get_ylabel().endswith(("(m)", "(deg)", "(rad/s)", "(m/s)")), ax.get_ylabel()


def test_case2_shows_the_command_above_the_state_and_the_swing_above_the_noise(runs):
    from cosim.plots import case_figure

    columns, data = runs["case2"]
    c = by_name(columns, data)
    fig = case_figure("case 2", {"CDKF in the loop": runs["case2"]}, get_case("case2").metrics)
    axes = axes_by_ylabel(fig)
    x = axes["x_Q (m)"]
    command, state = line(x, "commanded x_d"), line(x, "x_Q")
    np.testing.assert_array_equal(command.get_ydata(), commanded(c, "x_d"))
    assert command.get_linestyle() == "--" and command.get_zorder() > state.get_zorder()
    # the tracking error, where x_d and x_Q part
    np.testing.assert_allclose(line(axes["x_Q - x_d (m)"], "x_Q - x_d").get_ydata(),
                               c["plant.x_Q"] - commanded(c, "x_d"), rtol=0, atol=0)
    # the noisy measurement thin and behind; the panel's scale the true swing's
    phi = axes["swing angle phi_l (deg)"]
    noisy, swing = line(phi, "measured (noisy)"), line(phi, "phi_l")
    assert noisy.get_zorder() < swing.get_zorder() and noisy.get_linewidth() <= 0.5
    lo, hi = phi.get_ylim()
    true = c["plant.phi_l"] * DEG
    assert lo <= true.min() and true.max() <= hi
    assert hi - lo < 0.8 * (np.ptp(c["plant.phi_l_meas"]) * DEG), "the noise sets the scale"
    for label in ("RMS swing, 30-50 s", "RMS swing, 90-100 s"):
        start, stop = (30.0, 50.0) if "30" in label else (90.0, 100.0)
        assert_bound(fig, metric("case2", label), "swing angle phi_l (deg)", span=(start, stop))
    # the cruise speed judged over 30-50 s: 3 m/s +- the bound, beside the speed and its command
    assert_bound(fig, metric("case2", "|mean speed 30-50 s - 3 m/s|"), "vx_Q (m/s)", centre=3.0, span=(30.0, 50.0))
    vx = axes["vx_Q (m/s)"]
    np.testing.assert_array_equal(line(vx, "vx_Q").get_ydata(), c["plant.vx_Q"])
    t, x_d = c["time"], commanded(c, "x_d")
    if "trajectory.vx_d" in c:  # the trajectory component's own commanded speed
        np.testing.assert_array_equal(line(vx, "commanded vx_d").get_ydata(), c["trajectory.vx_d"])
    else:  # a controller that records none: the command's derivative, central differences inside
        central = (x_d[2:] - x_d[:-2]) / (t[2:] - t[:-2])
        np.testing.assert_allclose(line(vx, "commanded vx_d (from x_d)").get_ydata()[1:-1], central, rtol=0,
                                   atol=1e-9)
    assert_bound(fig, metric("case2", "|x_Q - 150 m| at end"), "x_Q - x_d (m)", span=(90.0, 100.0))
    # beside the tracking error, the distance to 150 m itself over the span the bound judges
    end = c["time"] >= 90.0
    np.testing.assert_array_equal(line(axes["x_Q - x_d (m)"], "x_Q - 150 m").get_ydata(), c["plant.x_Q"][end] - 150.0)


def test_case5_draws_the_trailing_angle_and_the_bands_about_it_and_keeps_the_title_clear(runs):
    from cosim.plots import case_figure

    columns, data = runs["case5"]
    c = by_name(columns, data)
    fig = case_figure("case 5", {"EKF in the loop": runs["case5"]}, get_case("case5").metrics)
    phi = axes_by_ylabel(fig)["swing angle phi_l (deg)"]
    trail = float(np.mean(c["plant.phi_l"][window(c, 30.0, 50.0)])) * DEG
    (drawn,) = [ln for ln in phi.lines if ln.get_label().startswith("trailing angle, 30-50 s")]
    np.testing.assert_allclose(drawn.get_ydata(), [trail, trail], rtol=1e-12)
    np.testing.assert_allclose(drawn.get_xdata(), [30.0, 50.0])
    assert_bound(fig, metric("case5", "RMS swing about trail, 30-50 s"), "swing angle phi_l (deg)", centre=trail)
    # the run ends at 60 s: the windows after it are not drawn, and the note says so
    assert not [ln for ln in phi.lines if "90-100 s" in ln.get_label()]
    assert "RMS swing about trail, 90-100 s (the run ends at t = 60 s)" in fig.get_supxlabel()
    wind = axes_by_ylabel(fig)["wind (m/s)"]
    np.testing.assert_array_equal(line(wind, "wind_x").get_ydata(), c["wind.wind_x"])
    # the estimate of the estimator in the loop, named
    assert line(axes_by_ylabel(fig)["swing rate (rad/s)"], "EKF estimate")
    # the suptitle clear of the first panel's title
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    top = fig.axes[0].title.get_window_extent(renderer)
    assert fig._suptitle.get_window_extent(renderer).y0 >= top.y1


def test_case6_shows_the_commanded_position_and_speed_and_the_tracking_bounds(runs):
    from cosim.plots import cable_figure

    columns, data = runs["case6"]
    c = by_name(columns, data)
    fig = cable_figure("case 6", {"cable": runs["case6"]}, metrics=get_case("case6").metrics)
    axes = axes_by_ylabel(fig)
    np.testing.assert_array_equal(line(axes["position (m)"], "commanded x_d").get_ydata(), commanded(c, "x_d"))
    np.testing.assert_array_equal(line(axes["position (m)"], "commanded z_d").get_ydata(), commanded(c, "z_d"))
    np.testing.assert_array_equal(line(axes["speed (m/s)"], "vx_Q (cable)").get_ydata(), c["plant.vx_Q"])
    assert line(axes["speed (m/s)"], "commanded vx_d" if "trajectory.vx_d" in c else "commanded vx_d (from x_d)")
    np.testing.assert_allclose(line(axes["tracking error (m)"], "x_Q - x_d (cable)").get_ydata(),
                               c["plant.x_Q"] - commanded(c, "x_d"), rtol=0, atol=0)
    last10 = (20.0, 30.0)
    assert_bound(fig, metric("case6", "peak |x_Q - x_d|, last 10 s"), "tracking error (m)", span=last10)
    assert_bound(fig, metric("case6", "peak |z_Q - z_d|, last 10 s"), "tracking error (m)", span=last10)
    assert_bound(fig, metric("case6", "peak |theta|, last 10 s"), "pitch (deg)", span=last10)
    assert_bound(fig, metric("case6", "RMS swing, last 10 s"), "swing phi_l (deg)", span=last10)
    assert_bound(fig, metric("case6", "RMS rate estimation error, last 10 s"), "rate error (rad/s)", span=last10)

    # a trajectory component's commanded speed, where the run has one, is drawn as recorded
    vx_d = np.cos(c["time"])
    fig = cable_figure("case 6", {"cable": (columns + ["trajectory.vx_d"], np.column_stack([data, vx_d]))})
    np.testing.assert_array_equal(line(axes_by_ylabel(fig)["speed (m/s)"], "commanded vx_d").get_ydata(), vx_d)


def test_case3_and_case7_histories_draw_the_bounds_and_the_trailing_angles(runs):
    from cosim.plots import case3d_figures

    for case in ("case3", "case7"):
        columns, data = runs[case]
        c = by_name(columns, data)
        _, fig = case3d_figures(case, {"A": runs[case]}, get_case(case).metrics)
        axes = axes_by_ylabel(fig)
        spatial_ekf = "estimator.theta_l_dot_hat" in c
        lateral = c["estimator.theta_l_dot_hat"] if spatial_ekf else c["estimator_lat.phi_l_dot_hat"]
        error = lateral - c["plant.theta_l_dot"]
        (drawn,) = [ln for ln in axes["rate errors (rad/s)"].lines if ln.get_label().startswith("theta_l_dot error")]
        np.testing.assert_allclose(drawn.get_ydata(), error, rtol=0, atol=1e-15)
        assert f"RMS {math.sqrt(np.mean(error ** 2)):.3f} rad/s" in drawn.get_label()
        if case == "case3":
            assert_bound(fig, metric(case, "peak |x_Q|"), "position (m)")
            assert_bound(fig, metric(case, "peak |y_Q|"), "position (m)")
            assert_bound(fig, metric(case, "RMS phi_l, last 10 s"), "swing angles (deg)", span=(20.0, 30.0))
            assert_bound(fig, metric(case, "RMS theta_l, last 10 s"), "swing angles (deg)", span=(20.0, 30.0))
        else:
            assert_bound(fig, metric(case, "|y_Q| at end"), "position (m)", span=(27.0, 30.0))
            for angle in ("phi_l", "theta_l"):
                trail = float(np.mean(c[f"plant.{angle}"][c["time"] >= 20.0])) * DEG
                (drawn,) = [ln for ln in axes["swing angles (deg)"].lines
                            if ln.get_label().startswith(f"trailing {angle}, last 10 s")]
                np.testing.assert_allclose(drawn.get_ydata(), [trail, trail], rtol=1e-12)
                assert_bound(fig, metric(case, f"RMS {angle} about trail, last 10 s"), "swing angles (deg)",
                             centre=trail, span=(20.0, 30.0))
            wind = axes["wind (m/s)"]
            np.testing.assert_array_equal(line(wind, "wind_y").get_ydata(), c["wind.wind_y"])


def test_case7_path_is_to_scale_with_the_wind_the_times_and_the_cable(runs):
    from cosim.plots import PATH_MARKS, path_figure

    columns, data = runs["case7"]
    c = by_name(columns, data)
    fig = path_figure("case 7", {"A": runs["case7"]})
    (ax,) = fig.axes
    spans = [np.diff(getter()) for getter in (ax.get_xlim, ax.get_ylim, ax.get_zlim)]
    assert spans[1] == pytest.approx(spans[0], rel=1e-9) and spans[2] == pytest.approx(spans[0], rel=1e-9)
    aspect = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect[0], 1.0, rtol=1e-9)
    cables = [ln for ln in ax.lines if ln.get_label() in (f"cable every {PATH_MARKS:g} s", "_cable")]
    times = np.arange(0.0, 30.0 + 1e-9, PATH_MARKS)
    assert len(cables) == len(times)
    for line_, t in zip(cables, times):
        k = int(np.flatnonzero(np.abs(c["time"] - t) < 1e-9)[0])
        xs, ys, zs = line_.get_data_3d()
        assert (xs[0], ys[0], zs[0]) == (c["plant.x_Q"][k], c["plant.y_Q"][k], c["plant.z_Q"][k])
        assert (xs[1], ys[1], zs[1]) == (c["plant.x_l"][k], c["plant.y_l"][k], c["plant.z_l"][k])
    # every mark's time written once, those that fall on one spot in one label
    texts = [t.get_text().strip() for t in ax.texts]
    assert all(t.endswith(" s") for t in texts)
    written = sorted(float(x) for t in texts for x in t[:-2].split(", "))
    assert written == list(times)
    mean = np.array([np.mean(c[f"wind.wind_{a}"]) for a in "xyz"])
    (arrow,) = [q for q in ax.collections if q.get_label().startswith("mean wind")]
    assert arrow.get_label() == f"mean wind {np.linalg.norm(mean):.1f} m/s"
    assert mean[1] > 3.0, "case 7's wind blows along y"


def test_case7_animation_draws_each_views_wind_components(runs):
    from cosim.animate import WIND_ORIGIN, Scene

    columns, data = runs["case7"]
    c = by_name(columns, data)
    scene = Scene(columns, data)
    try:
        for k in (0, 500, 2000):
            scene.draw(k)
            wind = np.array([c[f"wind.wind_{a}"][k] for a in "xyz"])
            for view, h in zip(scene.views, (0, 1)):
                start, end = (np.array(p) for p in view["wind"]._posA_posB)
                assert tuple(start) == WIND_ORIGIN
                seen = np.array([wind[h], wind[2]])
                arrow = end - start
                assert np.dot(arrow, seen) == pytest.approx(np.linalg.norm(arrow) * np.linalg.norm(seen), rel=1e-9)
                assert view["wind_text"].get_text().splitlines()[0] == f"wind {np.linalg.norm(wind):.1f} m/s"
    finally:
        scene.close()


def without(run, *prefixes):
    columns, data = run
    keep = [j for j, name in enumerate(columns) if not name.startswith(prefixes)]
    return [columns[j] for j in keep], data[:, keep]


def test_figures_and_the_animation_of_a_run_without_the_controllers_and_estimators_extras(runs, tmp_path):
    """A swapped controller and estimator need not output x_d, z_d, theta_d or
    the estimate: every figure draws what there is and names what it left out."""
    from cosim import plots
    from cosim.animate import animate

    for case, figure in (("case1", plots.case_figure), ("case6", plots.cable_figure), ("case5", plots.case_figure)):
        bare = without(runs[case], "controller.", "trajectory.", "estimator.")
        assert "controller.x_d" not in bare[0] and "plant.x_Q" in bare[0]
        fig = figure("bare", {"A": bare}, metrics=get_case(case).metrics)
        note = fig.get_supxlabel()
        assert "trajectory.x_d" in note and "estimator.phi_l_dot_hat" in note
        for ax in fig.axes:
            assert not any(ln.get_label().startswith(("commanded", "x_Q - x_d")) for ln in ax.lines)
        assert line(axes_by_ylabel(fig)["x_Q (m)" if case != "case6" else "position (m)"],
                    "x_Q" if case != "case6" else "x_Q (A)")
    for case in ("case3", "case7"):
        bare = without(runs[case], "controller.", "trajectory.", "estimator")
        path, history = plots.case3d_figures("bare", {"A": bare}, get_case(case).metrics)
        assert "estimator.phi_l_dot_hat" in history.get_supxlabel()
    fig = plots.estimators_figure("bare", {"CDKF": without(runs["case1"], "estimator.")})
    assert "estimator.phi_l_dot_hat" in fig.get_supxlabel()
    # the trajectory component's command, read first
    columns, data = without(runs["case1"], "controller.", "trajectory.")
    renamed = columns + ["trajectory.x_d"]
    x_d = np.linspace(0.0, 1.0, len(data))
    fig = plots.case_figure("trajectory", {"A": (renamed, np.column_stack([data, x_d]))})
    np.testing.assert_array_equal(line(axes_by_ylabel(fig)["x_Q (m)"], "commanded x_d").get_ydata(), x_d)
    # the animation, short
    columns, data = without(runs["case5"], "controller.", "trajectory.", "estimator.", "plant.cable_slack")
    path, _ = animate(columns, data[:101], tmp_path / "bare.gif", fps=10)
    assert path.stat().st_size > 1000


def test_the_ekf_beside_the_cdkf_is_as_visible_as_the_cdkf(runs, fmu_dir):
    from matplotlib.colors import to_rgba

    from cosim.plots import case_figure, estimators_figure

    ekf = cosim.simulate("case1", stop_time=5.0, fmus=fmu_dir, estimator="ekf")
    columns, data = runs["case1"]
    both = {"CDKF": (columns, data[:501]), "EKF": (list(ekf.result.columns), np.array(ekf.result.data))}
    fig = estimators_figure("both", both, get_case("case1").metrics)
    rate = axes_by_ylabel(fig)["swing rate (rad/s)"]
    cdkf, ekf_line = line(rate, "CDKF estimate"), line(rate, "EKF estimate")
    assert ekf_line.get_linewidth() >= 1.0 and (ekf_line.get_alpha() or 1.0) >= 0.9
    assert ekf_line.get_linewidth() == cdkf.get_linewidth()
    assert to_rgba(ekf_line.get_color()) != to_rgba(cdkf.get_color())
    # drawn after the actual rates, it is not under them
    labels = [ln.get_label() for ln in rate.lines]
    assert labels.index("EKF estimate") > labels.index("actual (EKF run)")
    assert_bound(fig, metric("case1", "RMS swing-rate estimation error"), "rate error (rad/s)")

    fig = case_figure("both", {"CDKF in the loop": both["CDKF"], "EKF in the loop": both["EKF"]})
    rate = axes_by_ylabel(fig)["swing rate (rad/s)"]
    first, second = line(rate, "CDKF estimate (CDKF in the loop)"), line(rate, "EKF estimate (EKF in the loop)")
    assert to_rgba(first.get_color()) != to_rgba(second.get_color()) and second.get_linewidth() >= 1.4
    # on top of the first run's noisy estimate and of both truths
    assert second.get_zorder() > max(first.get_zorder(), line(rate, "actual (CDKF in the loop)").get_zorder(),
                                     line(rate, "actual (EKF in the loop)").get_zorder())
    error = axes_by_ylabel(fig)["rate error (rad/s)"]
    ekf_error = [ln for ln in error.lines if ln.get_label().startswith("EKF - actual (EKF in the loop)")][0]
    assert ekf_error.get_linewidth() >= 1.4 and ekf_error.get_zorder() > error.lines[0].get_zorder()


def test_the_sweep_figure_labels_every_axis_with_its_unit_and_draws_the_bounds(tmp_path, fmu_dir):
    import csv
    from types import SimpleNamespace

    from cosim.cases import GENERIC_METRICS
    from cosim.sweeps.report import sweep_figure
    from cosim.system import PLANAR

    metrics = [m for m in get_case("case1").metrics if m.bound is not None][:3]
    rng = np.random.default_rng(0)
    header = ["run", "plant.m_l"] + [m.label for m in metrics]
    with open(tmp_path / "runs.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for k in range(20):
            writer.writerow([k, 0.4 + 0.01 * k] + [repr(float(rng.uniform(0, 1))) for _ in metrics])
    plan = SimpleNamespace(out=tmp_path, metrics=metrics, case=get_case("case1"),
                           sweep=SimpleNamespace(varies=[SimpleNamespace(target="plant.m_l")], seed_targets=[]),
                           fmus={name: fmu_dir / file for name, file in PLANAR.fmus.items()})
    fig = sweep_figure(plan)
    for i, m in enumerate(metrics):
        hist, scatter = fig.axes[2 * i], fig.axes[2 * i + 1]
        assert hist.get_xlabel() == f"{m.label} ({m.unit})" and hist.get_ylabel() == "runs"
        assert scatter.get_ylabel() == f"{m.label} ({m.unit})" and scatter.get_xlabel() == "plant.m_l (kg)"
        assert [float(y) for y in scatter.lines[-1].get_ydata()] == [m.bound, m.bound]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert fig._suptitle.get_window_extent(renderer).y0 >= max(
        a.get_tightbbox(renderer).y1 for a in fig.axes[:2]) - 1.0
    assert GENERIC_METRICS  # the generic metrics have units too
    assert all(m.unit or "steps" in m.label for m in GENERIC_METRICS)


# -- progress ----------------------------------------------------------------------------------
class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_progress_bar_shows_on_a_terminal_only_after_its_delay_and_without_tqdm_none(monkeypatch):
    import sys
    import time

    from cosim import progress

    pytest.importorskip("tqdm")
    shown, hidden = _Terminal(), io.StringIO()
    for file in (shown, hidden):
        with progress.bar(total=10, desc="counting", unit="frame", file=file) as bar:
            for _ in range(10):
                bar.update()
    assert "counting:" in shown.getvalue() and "/10 [" in shown.getvalue()
    assert hidden.getvalue() == ""
    later = _Terminal()
    with progress.bar(total=10, desc="later", file=later, delay=0.2) as bar:
        bar.update(4)
        assert later.getvalue() == ""  # not yet
        time.sleep(0.25)
        bar.update(1)
        assert "later:" in later.getvalue() and "5/10" in later.getvalue()  # from the count reached
    monkeypatch.setitem(sys.modules, "tqdm", None)  # as if not installed
    with progress.bar(total=3, file=_Terminal()) as bar:
        bar.update(3)
    assert bar.n == 3 and bar.shown is None


def test_the_masters_bar_counts_the_steps_and_leaves_the_csv_as_it_was(fmu_dir, monkeypatch, tmp_path):
    from cosim import master, progress
    from cosim.results import write_csv

    before = cosim.simulate("case1", stop_time=3.0, fmus=fmu_dir)
    counted = []

    class Recorder(progress._NoBar):
        def __init__(self, total=None, **kwargs):
            self.total, self.updates = total, []
            counted.append(self)

        def update(self, n=1):
            self.updates.append(n)
            self.n += n

    monkeypatch.setattr(progress, "bar", Recorder)
    monkeypatch.setattr(master, "PROGRESS_STEPS", 70)
    after = cosim.simulate("case1", stop_time=3.0, fmus=fmu_dir)
    (bar,) = counted
    assert bar.total == 300 and bar.updates == [70, 70, 70, 70, 20]
    write_csv(tmp_path / "a.csv", before.result.columns, before.result.data)
    write_csv(tmp_path / "b.csv", after.result.columns, after.result.data)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


# -- --animate FILE ----------------------------------------------------------------------------
def test_animate_takes_the_format_from_the_files_suffix(fmu_dir, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from PIL import Image

    for name in ("flight.gif", "sub/flight.mp4"):
        done = subprocess.run([*RUN, "case1", "--animate", name, "--no-plot", "--stop-time", "1", "--fps", "5",
                               "--fmus", str(fmu_dir), "--out", str(tmp_path)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert f"wrote {tmp_path / name} (" in done.stdout
        assert "\r" not in done.stderr, "a bar on a captured stderr"
    with Image.open(tmp_path / "flight.gif") as gif:
        assert gif.n_frames == 6
    assert (tmp_path / "sub" / "flight.mp4").read_bytes()[4:8] == b"ftyp"
    done = subprocess.run([*RUN, "case1", "--animate", "flight.avi", "--fmus", str(fmu_dir),
                           "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert done.returncode == 2 and "--animate flight.avi: the file's name must end in .gif or .mp4" in done.stderr
    assert not (tmp_path / "x").exists()


def test_run_py_draws_the_bounds_of_what_the_run_is_judged_by(fmu_dir, tmp_path, monkeypatch):
    """A whole case's figure gets the case's metrics, a run stopped early
    (--stop-time) the generic ones: the bounds drawn are those printed."""
    import cosim.plots
    from cosim.cases import GENERIC_METRICS
    from cosim.run import main

    seen = []
    monkeypatch.setattr(cosim.plots, "plot_case", lambda stem, title, runs, metrics: seen.append(metrics) or [])
    for extra, expected in (([], get_case("case1").metrics), (["--stop-time", "2"], GENERIC_METRICS)):
        assert main(["case1", "--fmus", str(fmu_dir), "--out", str(tmp_path / str(len(seen))), *extra]) == 0
        assert seen[-1] == expected
