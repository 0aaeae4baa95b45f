"""The paper's figures for one case, from result CSVs (angles in degrees).

Each ``*_figure`` function draws and returns a matplotlib Figure (the tests
inspect its axes and lines); each ``plot_*`` function draws, writes and
closes it."""
import math
from pathlib import Path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, axes, ylabels, title):
    """Label, grid and legend each time-history panel."""
    for ax, ylabel in zip(axes, ylabels):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def _save(fig, path):
    """Write the figure whole or not at all (cosim/files.py)."""
    from cosim.files import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=Path(path).suffix.lstrip(".") or "png")
    finally:
        _pyplot().close(fig)
    return path


def plot_case(stem, title, runs):
    """Write :func:`case_figure` to ``<stem>.png``; return ``[path]`` (every
    figure function of a system has this shape)."""
    return [_save(case_figure(title, runs), Path(stem).with_suffix(".png"))]


def case_figure(title, runs):
    """One figure with the paper's five panels, plus the tracking error.

    ``runs`` maps a label ('CDKF in the loop', 'true swing angle and rate') to
    ``(columns, data)``; the first run is drawn solid, the others dashed and
    in other colours.
    """
    plt = _pyplot()

    deg = 180.0 / math.pi
    # a system in the wind gets a seventh panel: the wind the plant flew through
    windy = any("wind.wind_x" in columns for columns, _ in runs.values())
    fig, axes = plt.subplots(7 if windy else 6, 1, figsize=(9, 17.5 if windy else 15), sharex=True)
    # (state colour, companion colour) per run
    palette = [("C0", "C1"), ("C2", "C4"), ("C5", "C6")]
    for i, (label, (columns, data)) in enumerate(runs.items()):
        c = {name: data[:, j] for j, name in enumerate(columns)}
        t, ls = c["time"], "-" if i == 0 else "--"
        main, other = palette[i % len(palette)]
        tag = f" ({label})" if len(runs) > 1 else ""
        if i == 0:
            axes[0].plot(t, c["trajectory.x_d"], color="0.6", lw=1, label="commanded x_d")
            axes[1].plot(t, c["trajectory.z_d"], color="0.6", lw=1, label="commanded z_d")
            axes[2].plot(t, c["plant.phi_l_meas"] * deg, color="0.8", lw=0.5, label="measured (noisy)")
        axes[0].plot(t, c["plant.x_Q"], ls, color=main, label="x_Q" + tag)
        axes[1].plot(t, c["plant.z_Q"], ls, color=main, label="z_Q" + tag)
        axes[2].plot(t, c["plant.phi_l"] * deg, ls, color=main, label="phi_l" + tag)
        axes[3].plot(t, c["plant.theta"] * deg, ls, color=main, label="theta" + tag)
        axes[3].plot(t, c["controller.theta_d"] * deg, ls, color=other, lw=0.8, alpha=0.7, label="theta_d" + tag)
        axes[4].plot(t, c["plant.phi_l_dot"] * deg, ls, color=main, label="actual" + tag)
        # the estimator in the loop names its estimate ("EKF in the loop": case 5's); else the CDKF's
        estimate = label[:-len(" in the loop")] if label.endswith(" in the loop") else "CDKF"
        axes[4].plot(t, c["estimator.phi_l_dot_hat"] * deg, ls, color=other, lw=0.8, alpha=0.8,
                     label=f"{estimate} estimate" + tag)
        axes[5].plot(t, c["plant.x_Q"] - c["trajectory.x_d"], ls, color=main, label="x_Q - x_d" + tag)
        if windy and i == 0 and "wind.wind_x" in c:
            axes[6].plot(t, c["wind.wind_x"], color="C0", lw=0.8, label="wind_x")
            axes[6].plot(t, c["wind.wind_z"], color="C3", lw=0.8, label="wind_z")
    labels = ["x_Q (m)", "z_Q (m)", "swing angle phi_l (deg)", "pitch theta (deg)", "swing rate (deg/s)",
              "x_Q - x_d (m)", "wind (m/s)"][:len(axes)]
    names = ["longitudinal position (paper Fig. 2 / 7)", "altitude (Fig. 3 / 8)",
             "payload cable angle (Fig. 4 / 9)", "pitch angle (Fig. 5 / 10)",
             "actual and estimated swing rate (Fig. 6 / 11)", "tracking error of the shaped command",
             "the wind at the quad (mean plus Dryden turbulence)"]
    for ax, name in zip(axes, names):
        ax.set_title(name, fontsize=9, loc="left")
    return _finish(fig, axes, labels, title)


def plot_estimators(path, title, runs):
    """Write :func:`estimators_figure` to ``path``; return the path."""
    return _save(estimators_figure(title, runs), path)


def estimators_figure(title, runs):
    """Swing rate and its estimation error for each estimator in the loop."""
    plt = _pyplot()

    deg = 180.0 / math.pi
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for i, (label, (columns, data)) in enumerate(runs.items()):
        c = {name: data[:, j] for j, name in enumerate(columns)}
        t = c["time"]
        error = c["estimator.phi_l_dot_hat"] - c["plant.phi_l_dot"]
        rms = math.sqrt(float((error ** 2).mean()))
        axes[0].plot(t, c["plant.phi_l"] * deg, color=f"C{i}", label=f"swing angle, {label} in the loop")
        axes[1].plot(t, c["plant.phi_l_dot"] * deg, color=f"C{i}", lw=1.2, label=f"actual ({label} run)")
        axes[1].plot(t, c["estimator.phi_l_dot_hat"] * deg, color=f"C{i}", lw=0.6, alpha=0.6,
                     label=f"{label} estimate")
        axes[2].plot(t, error * deg, color=f"C{i}", lw=0.6, label=f"{label}: RMS {rms:.3f} rad/s")
    return _finish(fig, axes, ["phi_l (deg)", "swing rate (deg/s)", "rate error (deg/s)"],
                   f"{title}: {', '.join(runs)}")


def plot_case3d(stem, title, runs):
    """Write :func:`case3d_figures` to ``<stem>_path.png`` and ``<stem>.png``;
    return the two paths."""
    stem = Path(stem)
    path_figure, history_figure = case3d_figures(title, runs)
    return [_save(path_figure, stem.with_name(stem.name + "_path.png")),
            _save(history_figure, stem.with_suffix(".png"))]


def case3d_figures(title, runs):
    """The spatial case: the 3D path of quad and payload, and the time
    histories of both swing angles, roll, pitch, position and swing rates.
    Returns the two figures."""
    plt = _pyplot()

    deg = 180.0 / math.pi
    path_figure = fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    for i, (label, (columns, data)) in enumerate(runs.items()):
        c = {name: data[:, j] for j, name in enumerate(columns)}
        tag = f" ({label})" if len(runs) > 1 else ""
        ls = "-" if i == 0 else "--"
        ax.plot(c["plant.x_Q"], c["plant.y_Q"], c["plant.z_Q"], ls, color=f"C{2 * i}", label="quad" + tag)
        ax.plot(c["plant.x_l"], c["plant.y_l"], c["plant.z_l"], ls, color=f"C{2 * i + 1}", lw=0.8,
                label="payload" + tag)
        if i == 0:
            ax.scatter([c["plant.x_l"][0]], [c["plant.y_l"][0]], [c["plant.z_l"][0]], color="k", s=12,
                       label="payload at release")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()

    # a system in the wind gets a fifth panel: the wind the plant flew through
    windy = any("wind.wind_x" in columns for columns, _ in runs.values())
    fig, axes = plt.subplots(5 if windy else 4, 1, figsize=(9, 13.5 if windy else 11), sharex=True)
    for i, (label, (columns, data)) in enumerate(runs.items()):
        c = {name: data[:, j] for j, name in enumerate(columns)}
        t, ls = c["time"], "-" if i == 0 else "--"
        tag = f" ({label})" if len(runs) > 1 else ""
        axes[0].plot(t, c["plant.phi_l"] * deg, ls, color=f"C{2 * i}", label="phi_l (longitudinal)" + tag)
        axes[0].plot(t, c["plant.theta_l"] * deg, ls, color=f"C{2 * i + 1}", label="theta_l (lateral)" + tag)
        axes[1].plot(t, c["plant.phi"] * deg, ls, color=f"C{2 * i}", label="roll phi" + tag)
        axes[1].plot(t, c["plant.theta"] * deg, ls, color=f"C{2 * i + 1}", label="pitch theta" + tag)
        axes[2].plot(t, c["plant.x_Q"], ls, color=f"C{2 * i}", label="x_Q" + tag)
        axes[2].plot(t, c["plant.y_Q"], ls, color=f"C{2 * i + 1}", label="y_Q" + tag)
        axes[3].plot(t, c["plant.phi_l_dot"] * deg, ls, color=f"C{2 * i}", lw=1.2, label="phi_l_dot" + tag)
        estimate = "EKF estimate" if "estimator.theta_l_dot_hat" in c else "CDKF estimate"
        axes[3].plot(t, c["estimator.phi_l_dot_hat"] * deg, ls, color=f"C{2 * i}", lw=0.5, alpha=0.5,
                     label=estimate + tag)
        axes[3].plot(t, c["plant.theta_l_dot"] * deg, ls, color=f"C{2 * i + 1}", lw=1.2, label="theta_l_dot" + tag)
        if "estimator.theta_l_dot_hat" in c:  # the 3D EKF estimates both swings
            axes[3].plot(t, c["estimator.theta_l_dot_hat"] * deg, ls, color=f"C{2 * i + 1}", lw=0.5, alpha=0.5,
                         label=estimate + tag)
        elif "estimator_lat.phi_l_dot_hat" in c:
            axes[3].plot(t, c["estimator_lat.phi_l_dot_hat"] * deg, ls, color=f"C{2 * i + 1}", lw=0.5, alpha=0.5,
                         label="CDKF estimate" + tag)
        if windy and i == 0 and "wind.wind_x" in c:
            for k, axis in enumerate("xyz"):
                axes[4].plot(t, c[f"wind.wind_{axis}"], color=f"C{k}", lw=0.8, label=f"wind_{axis}")
    _finish(fig, axes, ["swing angles (deg)", "roll, pitch (deg)", "position (m)", "swing rates (deg/s)",
                        "wind (m/s)"][:len(axes)], title)
    return path_figure, fig


def plot_cable(stem, title, runs):
    """Write :func:`cable_figure` to ``<stem>.png``, and the same zoomed on
    the slack phases (up to 2 s after the last) to ``<stem>_slack.png``;
    return the paths."""
    stem = Path(stem)
    columns, data = next(iter(runs.values()))
    c = {name: data[:, j] for j, name in enumerate(columns)}
    intervals = slack_intervals(c["time"], c["plant.cable_slack"])
    paths = [_save(cable_figure(title, runs), stem.with_suffix(".png"))]
    if intervals:
        zoom = (0.0, min(intervals[-1][1] + 2.0, float(c["time"][-1])))
        paths.append(_save(cable_figure(title, runs, zoom), stem.with_name(stem.name + "_slack.png")))
    return paths


def slack_intervals(t, slack):
    """``[(t_start, t_end), ...]`` of the runs of steps flagged slack (a flag
    at t_k covers the step that ended at t_k)."""
    intervals, start = [], None
    for k in range(1, len(t)):
        if slack[k] > 0.5 and start is None:
            start = t[k - 1]
        elif slack[k] <= 0.5 and start is not None:
            intervals.append((start, t[k - 1]))
            start = None
    if start is not None:
        intervals.append((start, t[-1]))
    return intervals


def cable_figure(title, runs, xlim=None):
    """A case whose cable goes slack: swing angle, cable tension, the
    quad-payload distance, position and pitch, the slack intervals of the
    first run shaded on every panel; the other runs (the rigid rod) dashed;
    ``xlim``: the time span shown."""
    plt = _pyplot()

    deg = 180.0 / math.pi
    fig, axes = plt.subplots(5, 1, figsize=(9, 13), sharex=True)
    for i, (label, (columns, data)) in enumerate(runs.items()):
        c = {name: data[:, j] for j, name in enumerate(columns)}
        t, ls, tag = c["time"], "-" if i == 0 else "--", f" ({label})"
        if i == 0:
            for k, (a, b) in enumerate(slack_intervals(t, c["plant.cable_slack"])):
                for ax in axes:
                    ax.axvspan(a, b, color="0.85", lw=0, label="cable slack" if k == 0 and ax is axes[0] else None)
        axes[0].plot(t, c["plant.phi_l"] * deg, ls, color=f"C{i}", label="phi_l" + tag)
        axes[1].plot(t, c["plant.cable_tension"], ls, color=f"C{i}", label="tension" + tag)
        axes[2].plot(t, c["plant.cable_distance"], ls, color=f"C{i}", label="|X_Q - X_l|" + tag)
        axes[3].plot(t, c["plant.x_Q"], ls, color=f"C{i}", label="x_Q" + tag)
        axes[3].plot(t, c["plant.z_Q"], ls, color=f"C{i + 2}", label="z_Q" + tag)
        axes[4].plot(t, c["plant.theta"] * deg, ls, color=f"C{i}", label="theta" + tag)
    if xlim is not None:
        axes[-1].set_xlim(*xlim)
        title = f"{title} (t = {xlim[0]:g} to {xlim[1]:g} s)"
    return _finish(fig, axes, ["swing phi_l (deg)", "cable tension (N)", "quad-payload distance (m)",
                               "position (m)", "pitch (deg)"], title)
