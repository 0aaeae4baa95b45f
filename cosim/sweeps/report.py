"""What the sweep prints and draws from runs.csv: the share of runs that
meet each bound, the worst run of each metric with what reproduces it (a
RunSpec, or the command line's run.py command), and sweep.png."""
import numpy as np

from quadpayload_util.files import atomic_path
from cosim.options import merge
from cosim.sweeps.draws import nested
from cosim.sweeps.plan import Plan
from cosim.sweeps.store import read_table


def run_of(p: Plan, index):
    """The :class:`cosim.spec.RunSpec` of the sweep's run ``index``: the
    sweep's run with the run's drawn values among its parameters, recording
    every output (the sweep's ``record`` chooses what series.h5 keeps; the
    run's metrics need them all)."""
    run = p.spec.run
    return run.replace(parameters=merge(run.parameters, nested(p.sweep.values(index))), record=None)


def summarize(p: Plan, reproduce=repr):
    """The lines the sweep prints at its end, from runs.csv; ``reproduce``
    turns the RunSpec of each metric's worst run into its text (``repr``:
    the Python that makes it; the command line gives its run.py command)."""
    header, rows = read_table(p.out / "runs.csv")
    sweep, metrics = p.sweep, p.metrics
    lines = [f"{p.case.title}: {len(rows)} of {sweep.size} runs in {p.out / 'runs.csv'}"]
    if not rows:
        return "\n".join(lines)
    failed = sum(1 for r in rows if r[-1])
    all_ok = sum(1 for r in rows if r[header.index("all ok")] == "true")
    lines.append(f"meet every bound: {all_ok}/{len(rows)} ({100 * all_ok / len(rows):.1f} %); failed runs: {failed}")
    for metric in metrics:
        column = header.index(metric.label)
        values = np.array([float(r[column]) for r in rows])
        if metric.bound is not None:
            ok = sum(1 for r in rows if r[header.index(f"ok: {metric.label}")] == "true")
            lines.append(f"  {metric.label} {metric.bound_text} {metric.unit}: {ok}/{len(rows)} "
                         f"({100 * ok / len(rows):.1f} %)")
        finite = np.isfinite(values)
        if not finite.any():
            continue
        worst = (np.nanargmin if metric.op == ">=" and metric.bound is not None else np.nanargmax)(
            np.where(finite, values, np.nan))
        index = int(rows[worst][0])
        lines.append(f"  worst {metric.label}: {float(values[worst])!r} {metric.unit} (run {index}): "
                     f"{reproduce(run_of(p, index))}")
    return "\n".join(lines)


def _unit_label(name, unit):
    return f"{name} ({unit})" if unit else name


def parameter_unit(p: Plan, target):
    """The unit of a varied parameter ``instance.name`` as its FMU declares
    it ('' if it declares none, or the FMU cannot be read)."""
    from fmpy import read_model_description

    instance, _, name = target.partition(".")
    try:
        md = read_model_description(str(p.fmus[instance]))
    except Exception:  # a label without its unit beats no figure
        return ""
    for v in md.modelVariables:
        if v.name == name:
            return v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
    return ""


def plot(p: Plan):
    """Write :func:`sweep_figure` to sweep.png in the sweep's folder; return its path."""
    import matplotlib.pyplot as plt

    fig = sweep_figure(p)
    path = p.out / "sweep.png"
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)
    return path


def sweep_figure(p: Plan):
    """The sweep's figure from runs.csv: each metric's histogram, and each
    metric against each varied value, every axis labelled with its unit, the
    bound drawn as a dashed line.

    Parameters
    ----------
    p : cosim.sweeps.plan.Plan
        The sweep, its folder holding runs.csv.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    header, rows = read_table(p.out / "runs.csv")
    sweep, metrics = p.sweep, p.metrics
    varied = [v.target for v in sweep.varies] or sweep.seed_targets[:1]
    units = {name: parameter_unit(p, name) for name in varied}
    columns = {name: np.array([float(r[header.index(name)]) for r in rows]) for name in [m.label for m in metrics] + varied}
    # constrained layout keeps the suptitle clear of the first row's axes
    fig, axes = plt.subplots(len(metrics), 1 + len(varied), figsize=(4 * (1 + len(varied)), 2.6 * len(metrics) + 0.6),
                             squeeze=False, layout="constrained")
    for i, metric in enumerate(metrics):
        values = columns[metric.label]
        finite = values[np.isfinite(values)]
        label = _unit_label(metric.label, metric.unit)
        ax = axes[i, 0]
        if len(finite):
            ax.hist(finite, bins=min(50, max(5, len(finite) // 5)), color="tab:blue")
        if metric.bound is not None:
            ax.axvline(metric.bound, color="tab:red", linestyle="--",
                       label=f"bound {metric.bound_text} {metric.unit}".rstrip())
            ax.legend(fontsize=7)
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        for j, name in enumerate(varied, start=1):
            ax = axes[i, j]
            ax.plot(columns[name], values, ".", markersize=3)
            if metric.bound is not None:
                ax.axhline(metric.bound, color="tab:red", linestyle="--",
                           label=f"bound {metric.bound_text} {metric.unit}".rstrip())
            ax.set_xlabel(_unit_label(name, units[name]), fontsize=8)
            ax.set_ylabel(label, fontsize=8)
    fig.suptitle(f"{p.case.title}: {len(rows)} runs", fontsize=10)
    return fig
