"""The figures of a case, from result CSVs.

Each ``*_figure`` function draws and returns a matplotlib Figure (the tests
inspect its axes and lines); each ``plot_*`` function draws, writes and
closes it.

Every figure reads a run's columns through :class:`Columns`, which tolerates
absence: a component swapped in need not have our components' extra outputs
(the commanded trajectory, the estimate), so a line whose columns a run lacks
is left out, a panel with nothing to draw is left out, and the figure says
in a note at its foot what was not recorded.  The commanded trajectory is
read from the trajectory component (``trajectory.x_d``) where the system has
one, else from the controller (``controller.x_d``).

Each panel shows its quantity in the unit of the case's metrics (angles in
degrees, rates in rad/s, the swing rate with a second axis in deg/s), and
where ``metrics`` (a case's :class:`cosim.cases.Metric` list) bounds a
quantity the figure draws the bound: a peak bound as lines at +-bound over
the whole run, a bound over a window (``last 10 s``, ``30-50 s``) or at the
end over that span only, a bound on the swing about its trailing angle as a
band about the window's mean; the trailing angles themselves as lines.
"""
import math
import re
import textwrap
import warnings
from pathlib import Path

import numpy as np

DEG = 180.0 / math.pi
#: how bounds are drawn (red, dashed) and trailing angles (dotted)
BOUND_STYLE = dict(color="tab:red", ls="--", lw=1.0, zorder=4)
TRAIL_STYLE = dict(color="k", ls=":", lw=1.2, zorder=4)
#: the commanded trajectory: dashed, on top of the state it commands
COMMAND_STYLE = dict(color="k", ls="--", lw=1.0, zorder=5)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    return plt


class Columns:
    """A run's columns by name, tolerant of absence.

    Parameters
    ----------
    columns : sequence of str
        The column names, ``time`` among them.
    data : array_like
        One row per communication point, one column per name.
    """

    def __init__(self, columns, data):
        data = np.asarray(data, dtype=float)
        self.names, self.data = list(columns), data
        self._c = {name: data[:, j] for j, name in enumerate(self.names)}
        self.t = self._c.get("time")
        #: the columns asked for and not found, in the order asked
        self.missing = []

    def __contains__(self, name):
        return name in self._c

    def get(self, name, scale=1.0):
        """The column ``name`` times ``scale``, or None (and ``name`` noted
        as missing) if the run did not record it."""
        if name in self._c:
            return self._c[name] * scale
        if name not in self.missing:
            self.missing.append(name)
        return None

    def commanded(self, name, scale=1.0, note=True):
        """The commanded ``name`` (``x_d``, ``vx_d``, ``theta_d``): the
        trajectory component's, else the controller's, else None (noted as
        missing if ``note``)."""
        for source in ("trajectory", "controller"):
            if f"{source}.{name}" in self._c:
                return self._c[f"{source}.{name}"] * scale
        if note:
            self.get(f"trajectory.{name}")
        return None

    def difference(self, a, b):
        """``a - b`` of two arrays that may be None."""
        return None if a is None or b is None else a - b


def _line(ax, t, y, label, *args, **style):
    """Draw ``y`` against ``t`` unless the run lacks it; the line or None."""
    if y is None or t is None:
        return None
    return ax.plot(t, y, *args, label=label, **style)[0]


# -- the bounds of a case's metrics -----------------------------------------------------------
#: (label fragment, panel key), the first that the metric's label contains wins
_QUANTITIES = (
    ("x_Q - x_d", "x_err"), ("z_Q - z_d", "z_err"), ("x_Q - ", "x_err"), ("theta_d", None), ("u1", None),
    ("theta_l_dot", "rate_err_lat"), ("phi_l_dot", "rate_err"), ("rate estimation error", "rate_err"),
    ("swing-rate", "rate_err"), ("mean speed", "vx"), ("|x_Q|", "x"), ("|y_Q|", "y"), ("|z_Q|", "z"),
    ("theta_l", "theta_l"), ("phi_l", "phi_l"), ("swing", "phi_l"), ("trailing angle", "phi_l"),
    ("|theta|", "theta"),
)


def metric_quantity(label):
    """The panel key of the quantity a metric's label names (``"x"``,
    ``"phi_l"``, ``"rate_err"``, ...), or None."""
    for fragment, key in _QUANTITIES:
        if fragment in label:
            return key
    return None


def metric_span(label, t):
    """The time span a metric's label judges: ``(start, stop)``, or None for
    the whole run."""
    end = float(t[-1])
    if "at end" in label:
        # a short segment at the end: a tenth of the run, at least a second
        return max(float(t[0]), end - max(1.0, 0.1 * (end - float(t[0])))), end
    last = re.search(r"last (\d+(?:\.\d+)?) s", label)
    if last:
        return max(float(t[0]), end - float(last.group(1))), end
    window = re.search(r"(\d+(?:\.\d+)?)-(\d+(?:\.\d+)?) s", label)
    if window:
        return float(window.group(1)), min(float(window.group(2)), end)
    return None


def _segment(ax, span, y, label, style):
    if span is None:
        return ax.axhline(y, label=label, **style)
    return ax.plot(span, [y, y], label=label, **style)[0]


def draw_bounds(panels, metrics, run, name=None):
    """Draw each bounded metric of ``metrics`` on its panel, and each
    trailing angle; return the bounded metrics not drawn (each with its
    bound and value, for the figure's note).

    Parameters
    ----------
    panels : dict
        panel key (see :func:`metric_quantity`) -> ``(ax, values)``, the
        quantity as plotted (in the metric's unit) for the first run.
    metrics : sequence of cosim.cases.Metric
    run : Columns
        The first run, whose values the legend quotes.
    name : str, optional
        That run's label, where the figure has others ("this run" otherwise).
    """
    from cosim.cases import Run

    undrawn = []
    t = run.t
    for metric in metrics:
        key = metric_quantity(metric.label)
        trailing = metric.label.startswith("trailing")
        if metric.bound is None and not trailing:
            continue
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a metric of a run cut short may be NaN: it is then not quoted
                value = float(metric.value(Run(run.names, run.data)))
        except (KeyError, ValueError, IndexError):
            value = None
        value = value if value is not None and math.isfinite(value) else None
        quoted = f" ({name or 'this run'}: {value:.3g})" if value is not None else ""
        if key not in panels or t is None or not len(t):
            if metric.bound is not None:  # no panel shows it: its value and bound in the note
                undrawn.append(f"{metric.label} {metric.bound_text}{quoted}")
            continue
        ax, values = panels[key]
        span = metric_span(metric.label, t)
        if span is not None and not span[0] < span[1]:  # a window the run did not reach
            if metric.bound is not None:
                undrawn.append(f"{metric.label} (the run ends at t = {float(t[-1]):g} s)")
            continue
        unit = f" {metric.unit}" if metric.unit else ""
        if trailing:
            if value is not None:
                _segment(ax, span, value, f"{metric.label}: {value:.3g}{unit}", TRAIL_STYLE)
            continue
        label = f"bound: {metric.label} {metric.bound_text}{unit}{quoted}"
        if "about trail" in metric.label:
            if values is None:
                undrawn.append(metric.label)
                continue
            mask = np.ones(len(t), bool) if span is None else (t >= span[0]) & (t <= span[1])
            centre = float(np.mean(values[mask]))
            _segment(ax, span, centre + metric.bound, label, BOUND_STYLE)
            _segment(ax, span, centre - metric.bound, "_" + label, BOUND_STYLE)
            continue
        fixed = re.search(r"\|x_Q - (\d+(?:\.\d+)?) m\|", metric.label)
        if fixed and run.get("plant.x_Q") is not None:
            # a distance to a fixed point, beside the tracking error: drawn itself over the span it is judged on
            mask = np.ones(len(t), bool) if span is None else (t >= span[0]) & (t <= span[1])
            ax.plot(t[mask], run.get("plant.x_Q")[mask] - float(fixed.group(1)), color="k", lw=0.8, zorder=3,
                    label=f"x_Q - {fixed.group(1)} m")
        target = re.search(r"- (\d+(?:\.\d+)?) m/s\|", metric.label)
        centre = float(target.group(1)) if target else 0.0
        if metric.op == "<=" and (metric.label.startswith(("peak |", "|", "RMS")) or target):
            _segment(ax, span, centre + metric.bound, label, BOUND_STYLE)
            _segment(ax, span, centre - metric.bound, "_" + label, BOUND_STYLE)
        else:
            _segment(ax, span, metric.bound, label, BOUND_STYLE)
    return undrawn


# -- layout ---------------------------------------------------------------------------------
def _figure(count, height=2.1, width=13.0):
    plt = _pyplot()
    # constrained layout places the suptitle above the first panel's title
    fig, axes = plt.subplots(count, 1, figsize=(width, 1.0 + height * count), sharex=True, squeeze=False,
                             layout="constrained")
    return fig, list(axes[:, 0])


def _finish(fig, axes, ylabels, title, notes=()):
    """Label, grid and legend each time-history panel; the title; the notes
    (what the runs did not record, the bounds not drawn) at the foot."""
    for ax, ylabel in zip(axes, ylabels):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            # beside the panel: inside, it would hide the lines it names
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.07, 1.0), borderaxespad=0.0)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=11)
    notes = [n for n in notes if n]
    if notes:
        fig.supxlabel("\n".join(notes), fontsize=7, ha="left", x=0.01)
    return fig


def _notes(columns, undrawn=()):
    """The foot notes: the columns some run did not record, the bounds not drawn."""
    missing = []
    for c in columns:
        missing += [name for name in c.missing if name not in missing]
    notes = []
    if missing:
        notes.append("not recorded, not drawn: " + ", ".join(missing))
    if undrawn:
        notes.append("bounds with no line of their own: " + ", ".join(undrawn))
    return notes


def _rate_axis(ax):
    """The swing-rate panel in the metrics' rad/s, with deg/s on the right."""
    ax.secondary_yaxis("right", functions=(lambda r: r * DEG, lambda d: d / DEG)).set_ylabel("(deg/s)")


def _save(fig, path):
    """Write the figure whole or not at all (quadpayload_util/files.py)."""
    from quadpayload_util.files import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=Path(path).suffix.lstrip(".") or "png")
    finally:
        _pyplot().close(fig)
    return path


def _runs(runs):
    """``[(label, Columns), ...]`` of ``runs`` (label -> (columns, data))."""
    return [(label, Columns(columns, data)) for label, (columns, data) in runs.items()]


def _estimator_name(label):
    """The estimator a run's label names ("EKF in the loop": case 5's); else the CDKF."""
    return label[:-len(" in the loop")] if label.endswith(" in the loop") else "CDKF"


def _zoom_to(ax, *series, margin=0.15, keep=()):
    """Limit ``ax``'s y range to ``series`` (and the values ``keep``), so that
    a noisy line drawn behind does not set the scale."""
    values = [np.asarray(s)[np.isfinite(s)] for s in series if s is not None]
    values = [v for v in values if len(v)] + [np.asarray(keep, dtype=float)]
    values = np.concatenate(values) if values else np.array([])
    if len(values):
        lo, hi = float(values.min()), float(values.max())
        pad = max(margin * (hi - lo), 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


# -- the planar cases -----------------------------------------------------------------------
def plot_case(stem, title, runs, metrics=()):
    """Write :func:`case_figure` to ``<stem>.png``; return ``[path]`` (every
    figure function of a system has this shape)."""
    return [_save(case_figure(title, runs, metrics), Path(stem).with_suffix(".png"))]


def case_figure(title, runs, metrics=()):
    """The planar case's figure: the paper's five panels, the swing-rate
    estimation error, the tracking error, the speed, and the wind where the
    system has one.

    Parameters
    ----------
    title : str
    runs : dict
        label ('CDKF in the loop', 'true swing angle and rate') ->
        ``(columns, data)``; the first run is drawn solid, the others dashed
        and in other colours.
    metrics : sequence of cosim.cases.Metric, optional
        The metrics the run is judged by: their bounds are drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = _runs(runs)
    windy = any("wind.wind_x" in c for _, c in runs)
    has = lambda *names: any(all(n in c or n.replace("controller.", "trajectory.") in c for n in names)
                             for _, c in runs)  # noqa: E731
    panels = [  # (key, y label, title, shown)
        ("x", "x_Q (m)", "longitudinal position (paper Fig. 2 / 7)", True),
        ("z", "z_Q (m)", "altitude (Fig. 3 / 8)", True),
        ("phi_l", "swing angle phi_l (deg)", "payload cable angle (Fig. 4 / 9)", True),
        ("theta", "pitch theta (deg)", "pitch angle (Fig. 5 / 10)", True),
        ("rate", "swing rate (rad/s)", "actual and estimated swing rate (Fig. 6 / 11)", True),
        ("rate_err", "rate error (rad/s)", "swing-rate estimation error (estimate - actual)",
         has("estimator.phi_l_dot_hat", "plant.phi_l_dot")),
        ("x_err", "x_Q - x_d (m)", "tracking error of the shaped command", has("controller.x_d")),
        ("vx", "vx_Q (m/s)", "longitudinal speed and its command", True),
        ("wind", "wind (m/s)", "the wind at the quad (mean plus Dryden turbulence)", windy),
    ]
    panels = [p for p in panels if p[3]]
    fig, axes = _figure(len(panels))
    ax = {key: a for (key, *_), a in zip(panels, axes)}
    for a, (_, _, name, _) in zip(axes, panels):
        a.set_title(name, fontsize=9, loc="left")
    _rate_axis(ax["rate"])

    # (state colour, companion colour) per run
    palette = [("C0", "C1"), ("C2", "C4"), ("C5", "C6")]
    swings, first = [], {}
    for i, (label, c) in enumerate(runs):
        t, ls = c.t, "-" if i == 0 else "--"
        main, other = palette[i % len(palette)]
        tag = f" ({label})" if len(runs) > 1 else ""
        x_d, z_d = c.commanded("x_d"), c.commanded("z_d")
        phi = c.get("plant.phi_l", DEG)
        rate, estimate = c.get("plant.phi_l_dot"), c.get("estimator.phi_l_dot_hat")
        vx_d = c.commanded("vx_d", note=x_d is None)
        vx_note = ""
        if vx_d is None and x_d is not None and len(t) > 1:
            vx_d, vx_note = np.gradient(x_d, t), " (from x_d)"
        swings.append(phi)
        if i == 0:
            # the command on top, dashed: x_Q covers a solid line of the same course
            _line(ax["x"], t, x_d, "commanded x_d", **COMMAND_STYLE)
            _line(ax["z"], t, z_d, "commanded z_d", **COMMAND_STYLE)
            # the measurement thin, light and behind: its noise must not hide the swing
            _line(ax["phi_l"], t, c.get("plant.phi_l_meas", DEG), "measured (noisy)", color="0.7", lw=0.3,
                  alpha=0.35, zorder=1)
        _line(ax["x"], t, c.get("plant.x_Q"), "x_Q" + tag, ls, color=main)
        _line(ax["z"], t, c.get("plant.z_Q"), "z_Q" + tag, ls, color=main)
        _line(ax["phi_l"], t, phi, "phi_l" + tag, ls, color=main, zorder=3)
        _line(ax["theta"], t, c.get("plant.theta", DEG), "theta" + tag, ls, color=main)
        _line(ax["theta"], t, c.commanded("theta_d", DEG), "theta_d" + tag, ls, color=other, lw=0.8, alpha=0.8)
        # the first run's estimate under its truth; another run's estimate (the EKF beside the
        # CDKF) thick and on top, else the first run's noise hides it
        overlay = dict(lw=0.8, zorder=2) if i == 0 else dict(lw=1.6, zorder=4)
        _line(ax["rate"], t, estimate, f"{_estimator_name(label)} estimate" + tag, ls, color=other, **overlay)
        _line(ax["rate"], t, rate, "actual" + tag, ls, color=main, lw=1.2, zorder=3)
        error = c.difference(estimate, rate)
        if "rate_err" in ax and error is not None:
            rms = math.sqrt(float(np.mean(error ** 2)))
            _line(ax["rate_err"], t, error, f"{_estimator_name(label)} - actual{tag}: RMS {rms:.3f} rad/s", ls,
                  color=other, **(dict(lw=0.7, zorder=2) if i == 0 else dict(lw=1.4, zorder=4)))
        if "x_err" in ax:
            _line(ax["x_err"], t, c.difference(c.get("plant.x_Q"), x_d), "x_Q - x_d" + tag, ls, color=main)
        _line(ax["vx"], t, c.get("plant.vx_Q"), "vx_Q" + tag, ls, color=main)
        if i == 0:
            _line(ax["vx"], t, vx_d, "commanded vx_d" + vx_note, **COMMAND_STYLE)
            if "wind" in ax:
                for k, axis in ((0, "x"), (3, "z")):
                    _line(ax["wind"], t, c.get(f"wind.wind_{axis}"), f"wind_{axis}", color=f"C{k}", lw=0.8)
            first = {"x": c.get("plant.x_Q"), "z": c.get("plant.z_Q"), "phi_l": phi, "theta": c.get("plant.theta", DEG),
                     "rate_err": error, "x_err": c.difference(c.get("plant.x_Q"), x_d), "vx": c.get("plant.vx_Q")}
    undrawn = draw_bounds({k: (ax[k], first.get(k)) for k in ax}, metrics, runs[0][1],
                          runs[0][0] if len(runs) > 1 else None) if runs else []
    # the swing's scale, the bounds and trailing angles drawn on it kept in view
    drawn = [float(y) for line in ax["phi_l"].lines if line.get_label().lstrip("_").startswith(("bound", "trailing"))
             for y in line.get_ydata()]
    _zoom_to(ax["phi_l"], *swings, keep=drawn)
    return _finish(fig, axes, [p[1] for p in panels], title, _notes([c for _, c in runs], undrawn))


def plot_estimators(path, title, runs, metrics=()):
    """Write :func:`estimators_figure` to ``path``; return the path."""
    return _save(estimators_figure(title, runs, metrics), path)


def estimators_figure(title, runs, metrics=()):
    """Swing angle, swing rate and its estimation error for each estimator
    in the loop (rates in rad/s, the metrics' unit; deg/s on the right).

    Parameters
    ----------
    title : str
    runs : dict
        estimator label -> ``(columns, data)`` of the run with it in the loop.
    metrics : sequence of cosim.cases.Metric, optional
        The rate-error bound among them is drawn on the error panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = _runs(runs)
    fig, axes = _figure(3, height=2.8)
    _rate_axis(axes[1])
    _rate_axis(axes[2])
    for a, name in zip(axes, ("swing angle with each estimator in the loop", "actual and estimated swing rate",
                              "swing-rate estimation error (estimate - actual)")):
        a.set_title(name, fontsize=9, loc="left")
    for i, (label, c) in enumerate(runs):
        t = c.t
        rate, estimate = c.get("plant.phi_l_dot"), c.get("estimator.phi_l_dot_hat")
        # each run's actual rate thin and light, each estimate in a colour of its own, solid or dashed
        _line(axes[0], t, c.get("plant.phi_l", DEG), f"swing angle, {label} in the loop", color=f"C{i}")
        _line(axes[1], t, rate, f"actual ({label} run)", color="0.55" if i == 0 else "0.3", lw=0.8,
              ls="-" if i == 0 else ":")
        _line(axes[1], t, estimate, f"{label} estimate", color=f"C{i}", lw=1.4, ls="-" if i == 0 else "--",
              alpha=0.9)
        error = c.difference(estimate, rate)
        if error is not None:
            rms = math.sqrt(float(np.mean(error ** 2)))
            _line(axes[2], t, error, f"{label}: RMS {rms:.3f} rad/s", color=f"C{i}", lw=1.0,
                  ls="-" if i == 0 else "--")
    undrawn = draw_bounds({"rate_err": (axes[2], None)}, [m for m in metrics if metric_quantity(m.label) ==
                                                          "rate_err"], runs[0][1],
                          runs[0][0] if len(runs) > 1 else None) if runs else []
    return _finish(fig, axes, ["phi_l (deg)", "swing rate (rad/s)", "rate error (rad/s)"],
                   f"{title}: {', '.join(label for label, _ in runs)}", _notes([c for _, c in runs], undrawn))


# -- the spatial cases ----------------------------------------------------------------------
def plot_case3d(stem, title, runs, metrics=()):
    """Write :func:`case3d_figures` to ``<stem>_path.png`` and ``<stem>.png``;
    return the two paths."""
    stem = Path(stem)
    path_figure, history_figure = case3d_figures(title, runs, metrics)
    return [_save(path_figure, stem.with_name(stem.name + "_path.png")),
            _save(history_figure, stem.with_suffix(".png"))]


#: the times marked on the 3D path (every this many seconds), with the cable drawn
PATH_MARKS = 5.0


def path_figure(title, runs):
    """The 3D path of quad and payload, to scale (equal axes): the cable at
    every :data:`PATH_MARKS` seconds with the time beside it, and the mean
    wind as an arrow where the system has one.

    Parameters
    ----------
    title : str
    runs : dict
        label -> ``(columns, data)`` of a spatial run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    runs = _runs(runs)
    fig = plt.figure(figsize=(8, 7.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    points = []
    for i, (label, c) in enumerate(runs):
        tag = f" ({label})" if len(runs) > 1 else ""
        ls = "-" if i == 0 else "--"
        quad = [c.get(f"plant.{n}_Q") for n in "xyz"]
        load = [c.get(f"plant.{n}_l") for n in "xyz"]
        if all(q is not None for q in quad):
            ax.plot(*quad, ls, color=f"C{2 * i}", label="quad" + tag)
            points.append(np.array(quad))
        if all(p is not None for p in load):
            ax.plot(*load, ls, color=f"C{2 * i + 1}", lw=0.8, label="payload" + tag)
            points.append(np.array(load))
        if i == 0 and all(p is not None for p in load):
            ax.scatter([load[0][0]], [load[1][0]], [load[2][0]], color="k", s=12, label="payload at release")
        if i == 0 and c.t is not None and all(p is not None for p in quad + load):
            marks = np.searchsorted(c.t, np.arange(float(c.t[0]), float(c.t[-1]) + 1e-9, PATH_MARKS) - 1e-9)
            reach = float(np.nanmax(np.linalg.norm(np.array(quad) - np.array(load), axis=0)))
            stamped = []  # [(where, [times])]: the times that fall on one spot share one label
            for n, k in enumerate(marks):
                ax.plot(*([quad[a][k], load[a][k]] for a in range(3)), color="0.3", lw=1.0,
                        label=f"cable every {PATH_MARKS:g} s" if n == 0 else "_cable")
                # the time at the payload's end of the cable
                at = np.array([load[a][k] for a in range(3)])
                near = [times for p, times in stamped if np.linalg.norm(at - p) <= 0.15 * reach]
                if near:
                    near[0].append(float(c.t[k]))
                else:
                    stamped.append((at, [float(c.t[k])]))
            for at, times in stamped:
                ax.text(*at, " " + ", ".join(f"{x:g}" for x in times) + " s", fontsize=7)
    if points:
        # equal axes: a cube about the flight, every length to scale
        allp = np.concatenate(points, axis=1)
        lo, hi = np.nanmin(allp, axis=1), np.nanmax(allp, axis=1)
        centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * 1.1, 0.5)
        for setter, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
            setter(m - half, m + half)
        ax.set_box_aspect((1, 1, 1))
        c = runs[0][1]
        wind = [c.get(f"wind.wind_{n}") for n in "xyz"] if "wind.wind_x" in c else None
        if wind is not None and all(w is not None for w in wind):
            mean = np.array([float(np.mean(w)) for w in wind])
            speed = float(np.linalg.norm(mean))
            if speed > 0:
                # the arrow's length shows the direction; its label the speed
                arrow = mean / speed * half * 0.6
                start = centre + np.array([-half, -half, half]) * 0.7
                ax.quiver(*start, *arrow, color="C9", lw=2, arrow_length_ratio=0.25,
                          label=f"mean wind {speed:.1f} m/s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=10)
    return fig


def case3d_figures(title, runs, metrics=()):
    """The spatial case: the 3D path (:func:`path_figure`) and the time
    histories of both swing angles, roll, pitch, position, the swing rates
    and their estimation errors, and the wind where the system has one.

    Parameters
    ----------
    title : str
    runs : dict
        label -> ``(columns, data)``.
    metrics : sequence of cosim.cases.Metric, optional
        The metrics the run is judged by: their bounds are drawn.

    Returns
    -------
    (matplotlib.figure.Figure, matplotlib.figure.Figure)
        The path and the time histories.
    """
    path = path_figure(title, runs)
    runs_ = _runs(runs)
    windy = any("wind.wind_x" in c for _, c in runs_)
    keys = ["swing", "attitude", "position", "rate", "rate_err"] + (["wind"] if windy else [])
    fig, axes = _figure(len(keys), height=2.5)
    ax = dict(zip(keys, axes))
    for key, name in (("swing", "swing angles (trailing angles dotted)"), ("attitude", "attitude"),
                      ("position", "horizontal position"), ("rate", "swing rates, actual and estimated"),
                      ("rate_err", "swing-rate estimation errors (estimate - actual)"),
                      ("wind", "the wind at the quad (mean plus Dryden turbulence)")):
        if key in ax:
            ax[key].set_title(name, fontsize=9, loc="left")
    _rate_axis(ax["rate"])
    first = {}
    for i, (label, c) in enumerate(runs_):
        t, ls = c.t, "-" if i == 0 else "--"
        tag = f" ({label})" if len(runs_) > 1 else ""
        a, b = f"C{2 * i}", f"C{2 * i + 1}"
        phi_l, theta_l = c.get("plant.phi_l", DEG), c.get("plant.theta_l", DEG)
        _line(ax["swing"], t, phi_l, "phi_l (longitudinal)" + tag, ls, color=a)
        _line(ax["swing"], t, theta_l, "theta_l (lateral)" + tag, ls, color=b)
        _line(ax["attitude"], t, c.get("plant.phi", DEG), "roll phi" + tag, ls, color=a)
        _line(ax["attitude"], t, c.get("plant.theta", DEG), "pitch theta" + tag, ls, color=b)
        _line(ax["position"], t, c.get("plant.x_Q"), "x_Q" + tag, ls, color=a)
        _line(ax["position"], t, c.get("plant.y_Q"), "y_Q" + tag, ls, color=b)
        rate, rate_lat = c.get("plant.phi_l_dot"), c.get("plant.theta_l_dot")
        spatial_ekf = "estimator.theta_l_dot_hat" in c  # the 3D EKF estimates both swings
        estimate = c.get("estimator.phi_l_dot_hat")
        estimate_lat = c.get("estimator.theta_l_dot_hat") if spatial_ekf else c.get("estimator_lat.phi_l_dot_hat")
        name = "EKF estimate" if spatial_ekf else "CDKF estimate"
        # each estimate in a colour of its own, thin, above its truth: the same colour hid it
        ea, eb = f"C{2 * i + 6}", f"C{2 * i + 4}"
        _line(ax["rate"], t, rate, "phi_l_dot" + tag, ls, color=a, lw=1.2)
        _line(ax["rate"], t, estimate, f"{name} of phi_l_dot{tag}", ls, color=ea, lw=0.8, zorder=3)
        _line(ax["rate"], t, rate_lat, "theta_l_dot" + tag, ls, color=b, lw=1.2)
        _line(ax["rate"], t, estimate_lat, f"{name} of theta_l_dot{tag}", ls, color=eb, lw=0.8, zorder=3)
        error, error_lat = c.difference(estimate, rate), c.difference(estimate_lat, rate_lat)
        for e, what, colour in ((error, "phi_l_dot", ea), (error_lat, "theta_l_dot", eb)):
            if e is not None:
                rms = math.sqrt(float(np.mean(e ** 2)))
                _line(ax["rate_err"], t, e, f"{what} error{tag}: RMS {rms:.3f} rad/s", ls, color=colour, lw=0.7)
        if i == 0:
            if "wind" in ax:
                for k, axis in enumerate("xyz"):
                    _line(ax["wind"], t, c.get(f"wind.wind_{axis}"), f"wind_{axis}", color=f"C{k}", lw=0.8)
            first = {"phi_l": (ax["swing"], phi_l), "theta_l": (ax["swing"], theta_l),
                     "x": (ax["position"], c.get("plant.x_Q")), "y": (ax["position"], c.get("plant.y_Q")),
                     "rate_err": (ax["rate_err"], error), "rate_err_lat": (ax["rate_err"], error_lat)}
    undrawn = draw_bounds(first, metrics, runs_[0][1], runs_[0][0] if len(runs_) > 1 else None) if runs_ else []
    _finish(fig, axes, ["swing angles (deg)", "roll, pitch (deg)", "position (m)", "swing rates (rad/s)",
                        "rate errors (rad/s)", "wind (m/s)"][:len(axes)], title,
            _notes([c for _, c in runs_], undrawn))
    return path, fig


# -- a cable that goes slack ----------------------------------------------------------------
def plot_cable(stem, title, runs, metrics=()):
    """Write :func:`cable_figure` to ``<stem>.png``, and the same zoomed on
    the slack phases (up to 2 s after the last) to ``<stem>_slack.png``;
    return the paths."""
    stem = Path(stem)
    c = Columns(*next(iter(runs.values())))
    slack = c.get("plant.cable_slack")
    intervals = slack_intervals(c.t, slack) if slack is not None else []
    paths = [_save(cable_figure(title, runs, metrics=metrics), stem.with_suffix(".png"))]
    if intervals:
        zoom = (0.0, min(intervals[-1][1] + 2.0, float(c.t[-1])))
        paths.append(_save(cable_figure(title, runs, zoom, metrics), stem.with_name(stem.name + "_slack.png")))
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


def cable_figure(title, runs, xlim=None, metrics=()):
    """A case whose cable goes slack: swing angle, cable tension, the
    quad-payload distance, position and speed with their commands, the
    tracking errors, pitch and the swing-rate estimation error; the slack
    intervals of the first run shaded on every panel; the other runs (the
    rigid rod) dashed.

    Parameters
    ----------
    title : str
    runs : dict
        label -> ``(columns, data)``.
    xlim : (float, float), optional
        The time span shown.
    metrics : sequence of cosim.cases.Metric, optional
        The metrics the run is judged by: their bounds are drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs_ = _runs(runs)
    keys = ["phi_l", "tension", "distance", "position", "speed", "error", "theta", "rate_err"]
    fig, axes = _figure(len(keys), height=1.9)
    ax = dict(zip(keys, axes))
    for key, name in (("position", "position and its command"), ("speed", "speed and its command"),
                      ("error", "tracking error"), ("rate_err", "swing-rate estimation error (estimate - actual)")):
        ax[key].set_title(name, fontsize=9, loc="left")
    first = {}
    for i, (label, c) in enumerate(runs_):
        t, ls, tag = c.t, "-" if i == 0 else "--", f" ({label})"
        slack = c.get("plant.cable_slack")
        if i == 0 and slack is not None:
            for k, (a, b) in enumerate(slack_intervals(t, slack)):
                for axis in axes:
                    axis.axvspan(a, b, color="0.85", lw=0, label="cable slack" if k == 0 and axis is axes[0] else None)
        x_Q, z_Q = c.get("plant.x_Q"), c.get("plant.z_Q")
        x_d, z_d = c.commanded("x_d"), c.commanded("z_d")
        phi = c.get("plant.phi_l", DEG)
        _line(ax["phi_l"], t, phi, "phi_l" + tag, ls, color=f"C{i}")
        _line(ax["tension"], t, c.get("plant.cable_tension"), "tension" + tag, ls, color=f"C{i}")
        _line(ax["distance"], t, c.get("plant.cable_distance"), "|X_Q - X_l|" + tag, ls, color=f"C{i}")
        _line(ax["position"], t, x_Q, "x_Q" + tag, ls, color=f"C{i}")
        _line(ax["position"], t, z_Q, "z_Q" + tag, ls, color=f"C{i + 2}")
        _line(ax["speed"], t, c.get("plant.vx_Q"), "vx_Q" + tag, ls, color=f"C{i}")
        _line(ax["speed"], t, c.get("plant.vz_Q"), "vz_Q" + tag, ls, color=f"C{i + 2}")
        x_err, z_err = c.difference(x_Q, x_d), c.difference(z_Q, z_d)
        _line(ax["error"], t, x_err, "x_Q - x_d" + tag, ls, color=f"C{i}")
        _line(ax["error"], t, z_err, "z_Q - z_d" + tag, ls, color=f"C{i + 2}")
        theta = c.get("plant.theta", DEG)
        _line(ax["theta"], t, theta, "theta" + tag, ls, color=f"C{i}")
        error = c.difference(c.get("estimator.phi_l_dot_hat"), c.get("plant.phi_l_dot"))
        if error is not None:
            rms = math.sqrt(float(np.mean(error ** 2)))
            _line(ax["rate_err"], t, error, f"rate error{tag}: RMS {rms:.3f} rad/s", ls, color=f"C{i}", lw=0.7)
        if i == 0:
            vx_d, vz_d = c.commanded("vx_d", note=x_d is None), c.commanded("vz_d", note=z_d is None)
            # a controller that records no commanded speed: the command's own derivative
            note_x = note_z = ""
            if vx_d is None and x_d is not None and len(t) > 1:
                vx_d, note_x = np.gradient(x_d, t), " (from x_d)"
            if vz_d is None and z_d is not None and len(t) > 1:
                vz_d, note_z = np.gradient(z_d, t), " (from z_d)"
            _line(ax["position"], t, x_d, "commanded x_d", **COMMAND_STYLE)
            _line(ax["position"], t, z_d, "commanded z_d", **dict(COMMAND_STYLE, color="0.45"))
            _line(ax["speed"], t, vx_d, "commanded vx_d" + note_x, **COMMAND_STYLE)
            _line(ax["speed"], t, vz_d, "commanded vz_d" + note_z, **dict(COMMAND_STYLE, color="0.45"))
            first = {"phi_l": (ax["phi_l"], phi), "theta": (ax["theta"], theta), "x_err": (ax["error"], x_err),
                     "z_err": (ax["error"], z_err), "rate_err": (ax["rate_err"], error)}
    undrawn = draw_bounds(first, [m for m in metrics if "slack" not in m.label], runs_[0][1],
                          runs_[0][0] if len(runs_) > 1 else None) if runs_ else []
    if xlim is not None:
        axes[-1].set_xlim(*xlim)
        title = f"{title} (t = {xlim[0]:g} to {xlim[1]:g} s)"
    return _finish(fig, axes, ["swing phi_l (deg)", "cable tension (N)", "quad-payload distance (m)",
                               "position (m)", "speed (m/s)", "tracking error (m)", "pitch (deg)",
                               "rate error (rad/s)"], title, _notes([c for _, c in runs_], undrawn))


# -- cooperative transport (docs/coop.md): the paths in 3D and the time histories of
# the payload, the cables and the vehicles -------------------------------------------

def coop_figures(title, runs):
    """``(path figure, history figure)`` of the first run in ``runs``
    (label -> ``(columns, data)``)."""
    plt = _pyplot()
    from cosim.cases import vehicle_count

    label, (columns, data) = next(iter(runs.items()))
    col = {name: data[:, i] for i, name in enumerate(columns)}
    t, n = col["time"], vehicle_count(columns)
    path = plt.figure(figsize=(7, 6))
    ax = path.add_subplot(projection="3d")
    ax.plot(col["plant.x_l"], col["plant.y_l"], col["plant.z_l"], "k", lw=2, label="payload")
    ax.plot(col["allocation.x_l_ref"], col["allocation.y_l_ref"], col["allocation.z_l_ref"], "k:", label="commanded")
    for i in range(1, n + 1):
        ax.plot(col[f"plant.x_Q_{i}"], col[f"plant.y_Q_{i}"], col[f"plant.z_Q_{i}"], lw=1, label=f"quad {i}")
    for k in np.linspace(0, len(t) - 1, 6).astype(int):  # cables at a few instants
        for i in range(1, n + 1):
            ax.plot([col[f"plant.x_Q_{i}"][k], col["plant.x_l"][k]], [col[f"plant.y_Q_{i}"][k], col["plant.y_l"][k]],
                    [col[f"plant.z_Q_{i}"][k], col["plant.z_l"][k]], color="0.6", lw=0.7)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7)
    path.suptitle(textwrap.fill(title, 80), fontsize=9)
    fig, axes = plt.subplots(5, 1, figsize=(9, 12), sharex=True)
    for a in "xyz":
        axes[0].plot(t, col[f"plant.{a}_l"], label=f"{a}_l")
        axes[0].plot(t, col[f"allocation.{a}_l_ref"], ":", label=f"{a} commanded")
    deg = 180.0 / math.pi
    for name in ("roll_l", "pitch_l", "yaw_l"):
        axes[1].plot(t, deg * col[f"plant.{name}"], label=name)
    for i in range(1, n + 1):
        axes[2].plot(t, col[f"plant.cable_tension_{i}"], label=f"cable {i}")
        axes[3].plot(t, deg * col[f"plant.theta_{i}"], label=f"pitch, quad {i}")
        axes[3].plot(t, deg * col[f"plant.phi_{i}"], "--", label=f"roll, quad {i}")
    for i in range(1, n + 1):
        for j in range(i + 1, n + 1):
            d = np.sqrt(sum((col[f"plant.{a}_Q_{i}"] - col[f"plant.{a}_Q_{j}"]) ** 2 for a in "xyz"))
            axes[4].plot(t, d, label=f"quads {i}-{j}")
    return path, _finish(fig, axes, ["payload position (m)", "payload attitude (deg)", "cable tension (N)",
                                     "quad attitude (deg)", "distance between quads (m)"],
                                     textwrap.fill(f"{title}: {label}", 100))


def plot_coop(stem, title, runs, metrics=()):
    """Write :func:`coop_figures` to ``<stem>_path.png`` and ``<stem>.png``; return the two paths
    (``metrics``, the figure functions' common argument, is not drawn here)."""
    stem = Path(stem)
    path_figure, history_figure = coop_figures(title, runs)
    return [_save(path_figure, stem.with_name(stem.name + "_path.png")),
            _save(history_figure, stem.with_suffix(".png"))]
