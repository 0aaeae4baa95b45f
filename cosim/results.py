"""Writing and judging results: CSV files and the cases' metrics."""
import math
from pathlib import Path

import numpy as np


def write_csv(path, columns, data):
    """Write ``data`` with a header of ``columns``.

    ``%.17g`` keeps every double exactly, so equal runs give equal files.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")


def read_csv(path):
    """Return ``(columns, data)`` of a CSV written by :func:`write_csv`."""
    with open(path) as f:
        columns = f.readline().strip().split(",")
        rest = f.read()
    if not rest.strip():  # a run that failed before its first step
        return columns, np.empty((0, len(columns)))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return columns, data


def _rms(values):
    return math.sqrt(float(np.mean(np.square(values)))) if len(values) else math.nan


def metrics(case_name, columns, data):
    """The case's numbers beside the bounds it must meet: a list of
    ``(label, value, unit, bound_text, ok)``; ``ok`` is None without a bound."""
    col = {name: data[:, i] for i, name in enumerate(columns)}
    t = col["time"]
    x, z = col["plant.x_Q"], col["plant.z_Q"]
    phi, theta = col["plant.phi_l"], col["plant.theta"]
    rate_error = col["estimator.phi_l_dot_hat"] - col["plant.phi_l_dot"]
    deg = math.degrees
    rows = []

    def add(label, value, unit, bound=None, op="<="):
        ok = None if bound is None else (value <= bound if op == "<=" else value >= bound)
        rows.append((label, value, unit, "" if bound is None else f"{op} {bound:g}", ok))

    if case_name == "case1":
        add("peak |x_Q|", float(np.max(np.abs(x))), "m", 1.0)
        add("|x_Q| at end", abs(float(x[-1])), "m", 0.1)
        add("peak |z_Q|", float(np.max(np.abs(z))), "m", 0.2)
        add("peak |theta|", deg(float(np.max(np.abs(theta)))), "deg", 30.0)
        add("RMS swing, last 10 s", deg(_rms(phi[t >= t[-1] - 10.0])), "deg", 2.0)
        add("RMS swing-rate estimation error", _rms(rate_error), "rad/s", 0.25)
    elif case_name == "case2":
        cruise = (t >= 30.0) & (t <= 50.0)
        add("|mean speed 30-50 s - 3 m/s|", abs(float(np.mean(col["plant.vx_Q"][cruise])) - 3.0), "m/s", 0.1)
        add("RMS swing, 30-50 s", deg(_rms(phi[cruise])), "deg", 2.0)
        add("RMS swing, 90-100 s", deg(_rms(phi[t >= 90.0])), "deg", 2.0)
        add("|x_Q - 150 m| at end", abs(float(x[-1]) - 150.0), "m", 0.2)
        add("peak |z_Q|", float(np.max(np.abs(z))), "m", 0.3)
        add("peak |theta|", deg(float(np.max(np.abs(theta)))), "deg", 35.0)
        add("RMS swing-rate estimation error", _rms(rate_error), "rad/s", 0.25)
    elif case_name == "case3":
        last = t >= t[-1] - 10.0
        add("RMS phi_l, last 10 s", deg(_rms(phi[last])), "deg", 2.0)
        add("RMS theta_l, last 10 s", deg(_rms(col["plant.theta_l"][last])), "deg", 2.0)
        add("peak |x_Q|", float(np.max(np.abs(x))), "m", 1.0)
        add("peak |y_Q|", float(np.max(np.abs(col["plant.y_Q"]))), "m", 1.0)
        add("peak |z_Q|", float(np.max(np.abs(z))), "m")
        add("peak |phi| (roll)", deg(float(np.max(np.abs(col["plant.phi"])))), "deg")
        add("peak |theta| (pitch)", deg(float(np.max(np.abs(theta)))), "deg")
        add("RMS phi_l_dot estimation error", _rms(rate_error), "rad/s")
        add("RMS theta_l_dot estimation error",
            _rms(col["estimator_lat.phi_l_dot_hat"] - col["plant.theta_l_dot"]), "rad/s")
    else:
        add("peak |x_Q - x_d|", float(np.max(np.abs(x - col["controller.x_d"]))), "m")
        add("peak |theta|", deg(float(np.max(np.abs(theta)))), "deg")
        add("RMS swing-rate estimation error", _rms(rate_error), "rad/s")
    if "plant.cable_slack" in col:
        add("steps with a slack cable", float(np.sum(col["plant.cable_slack"] > 0.5)), "", 0.0)
    return rows


def format_metrics(rows, extra=()):
    lines = [f"{'metric':<34} {'value':>12}  {'unit':<6} {'bound':<8} ok"]
    for label, value, unit, bound, ok in list(rows) + list(extra):
        mark = "" if ok is None else ("yes" if ok else "NO")
        lines.append(f"{label:<34} {value:>12.4g}  {unit:<6} {bound:<8} {mark}")
    return "\n".join(lines)
