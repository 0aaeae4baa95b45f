"""The figures of a cooperative-transport run (docs/coop.md): the paths in 3D
and the time histories of the payload, the cables and the vehicles."""
import math
import textwrap
from pathlib import Path

import numpy as np

from cosim.plots import _finish, _pyplot, _save


def _n(columns):
    n = 0
    while f"plant.x_Q_{n + 1}" in columns:
        n += 1
    return n


def coop_figures(title, runs):
    """``(path figure, history figure)`` of the first run in ``runs``
    (label -> ``(columns, data)``)."""
    plt = _pyplot()
    label, (columns, data) = next(iter(runs.items()))
    col = {name: data[:, i] for i, name in enumerate(columns)}
    t, n = col["time"], _n(columns)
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


def plot_coop(stem, title, runs):
    """Write :func:`coop_figures` to ``<stem>_path.png`` and ``<stem>.png``; return the two paths."""
    stem = Path(stem)
    path_figure, history_figure = coop_figures(title, runs)
    return [_save(path_figure, stem.with_name(stem.name + "_path.png")),
            _save(history_figure, stem.with_suffix(".png"))]
