"""The cooperative-transport cases (docs/coop.md): their metrics and bounds.

Imported by :mod:`cosim.cases`, which adds :data:`COOP_CASES` to its table.
"""
import math

import numpy as np

from cosim.cases import Case, Metric, peak
from fmus.coop_rotortm import defaults

#: The closest two quads' centres may come (m): RotorTM's snapdragonfly has
#: 0.1075 m arms, so two vehicles' rotor discs stay clear of each other with
#: margin above this.
SAFETY_DISTANCE = 0.4


def _n(r):
    """The number of vehicles of a run."""
    n = 0
    while f"plant.x_Q_{n + 1}" in r:
        n += 1
    return n


def _position_error(r):
    return np.sqrt(sum((r[f"plant.{a}_l"] - r[f"allocation.{a}_l_ref"]) ** 2 for a in "xyz"))


def _min_distance(r):
    n = _n(r)
    d = np.inf
    for i in range(1, n + 1):
        for j in range(i + 1, n + 1):
            dij = np.sqrt(sum((r[f"plant.{a}_Q_{i}"] - r[f"plant.{a}_Q_{j}"]) ** 2 for a in "xyz"))
            d = min(d, float(np.min(dij)))
    return d


def _min_taut_tension(r):
    """The smallest cable tension at the communication points where that cable was taut throughout the step."""
    n, low = _n(r), np.inf
    for i in range(1, n + 1):
        taut = r[f"plant.cable_slack_{i}"] < 0.5
        if np.any(taut):
            low = min(low, float(np.min(r[f"plant.cable_tension_{i}"][taut])))
    return low


def _slack_steps(r):
    return float(sum(np.sum(r[f"plant.cable_slack_{i}"] > 0.5) for i in range(1, _n(r) + 1)))


def _deg_peak(name, start=None):
    return lambda r: math.degrees(peak(r[name][r.window(start)]))


COOP_METRICS = (
    Metric("peak payload position error", "m", lambda r: float(np.max(_position_error(r))), 0.25),
    Metric("payload position error at end", "m", lambda r: float(_position_error(r)[-1]), 0.02),
    Metric("peak |payload roll|", "deg", _deg_peak("plant.roll_l"), 8.0),
    Metric("peak |payload yaw|", "deg", _deg_peak("plant.yaw_l"), 8.0),
    Metric("smallest tension of a taut cable", "N", _min_taut_tension, 0.1, op=">="),
    Metric("steps with a slack cable", "", _slack_steps, 0.0),
    Metric("closest approach of two quads", "m", _min_distance, SAFETY_DISTANCE, op=">="),
    Metric("peak |quad tilt|", "deg", lambda r: max(
        math.degrees(peak(np.arccos(np.clip(np.cos(r[f"plant.phi_{i}"]) * np.cos(r[f"plant.theta_{i}"]), -1, 1))))
        for i in range(1, _n(r) + 1)), 30.0),
)

def _slack_steps_last(seconds):
    return lambda r: float(sum(np.sum(r[f"plant.cable_slack_{i}"][r.last(seconds)] > 0.5)
                               for i in range(1, _n(r) + 1)))


#: The dash of case 10: the cables' episode, and that the system settles after it.
SLACK_DASH_METRICS = (
    Metric("steps with a slack cable", "", _slack_steps, 1.0, op=">="),
    Metric("steps with a slack cable, last 20 s", "", _slack_steps_last(20.0), 0.0),
    Metric("energy lost in the jerks", "J", lambda r: float(r["plant.cable_energy_lost"][-1]), 1e-4, op=">="),
    Metric("smallest tension of a taut cable", "N", _min_taut_tension, 0.05, op=">="),
    Metric("closest approach of two quads", "m", _min_distance, SAFETY_DISTANCE, op=">="),
    Metric("payload position error at end", "m", lambda r: float(_position_error(r)[-1]), 0.02),
    Metric("peak |payload yaw|, last 10 s", "deg", lambda r: math.degrees(peak(r["plant.yaw_l"][r.last(10.0)])),
           2.0),
)

_ALPHA = math.radians(20.0)

def spread_start(n, alpha):
    """The plant's initial cable angles that put each quad where the
    allocation keeps it at rest: its cable ``alpha`` from vertical, outwards
    from the payload's centre over its attachment point (the plant's
    ``theta_l_i_0``, ``phi_l_i_0``: the cable's direction ``(cos theta_l
    sin phi_l, -sin theta_l, cos theta_l cos phi_l)`` from the attachment point)."""
    values = {}
    for i, (r, _) in enumerate(defaults(n)[2], start=1):
        h = np.array([r[0], r[1]]) / math.hypot(r[0], r[1])
        values[f"theta_l_{i}_0"] = math.asin(-math.sin(alpha) * h[1])
        values[f"phi_l_{i}_0"] = math.atan2(math.sin(alpha) * h[0], math.cos(alpha))
    return values


COOP_CASES = {
    "case8": Case(
        title="Case 8: two quads carry RotorTM's bar 3 m along x (the trajectory component's shaped step)",
        stop_time=20.0,
        # the quads start where the allocation keeps them: cables spread by alpha = 20 deg; the
        # trajectory commands the payload (reference_mode 1): its shaped step from the start
        parameters={"plant": {"theta_l_1_0": _ALPHA, "theta_l_2_0": -_ALPHA},
                    "trajectory": {"x_ref": 3.0, "omega_ref": 1.0},
                    "allocation": {"alpha": _ALPHA, "reference_mode": 1}},
        system="coop2",
        metrics=COOP_METRICS,
    ),
    "case9": Case(
        title="Case 9: three quads carry RotorTM's triangular plate on 1.2, 0.8 and 1.0 m cables 3 m along x "
              "and 2 m along y (the trajectory component's shaped step)",
        stop_time=20.0,
        parameters={"plant": spread_start(3, _ALPHA),
                    "trajectory": {"x_ref": 3.0, "y_ref": 2.0, "omega_ref": 1.0},
                    "allocation": {"alpha": _ALPHA, "reference_mode": 1}},
        system="coop3",
        metrics=COOP_METRICS,
    ),
    "case10": Case(
        title="Case 10: three quads dash the triangle 6 m along x (omega_ref = 3 rad/s): cables go slack as "
              "they accelerate and snap taut",
        stop_time=30.0,
        parameters={"plant": spread_start(3, _ALPHA),
                    # the allocation's own reference: the dash from a settled hover at t = 5 s, which the
                    # trajectory component (its step starts at the start) cannot command (docs/coop.md)
                    "allocation": {"alpha": _ALPHA, "x_ref": 6.0, "t_move": 5.0, "omega_ref": 3.0}},
        system="coop3",
        metrics=SLACK_DASH_METRICS,
    ),
}


# -- case 11: four quads carry RotorTM's box along a path (docs/coop.md, "Case 11") --------------------------
#: The vehicles' attitude gains for the box: a bandwidth of 30 rad/s, critically damped (k_Omega = 2 sqrt(k_R)).
#: At the default 12 rad/s the four quads pitching (or rolling) in phase with the box, whose attachment points
#: sit 0.23 m above its centre, make a mode at 1.75 Hz that grows at 1.7 /s, in hover too; the linearised closed
#: loop is stable from about 19 rad/s, and at 30 rad/s its least damped oscillation (2.5 Hz) has zeta = 0.19
#: (tests/models/test_coop_box.py).
BOX_ATTITUDE_GAINS = {"k_R": 900.0, "k_Omega": 60.0}


BOX_METRICS = (
    Metric("peak payload position error", "m", lambda r: float(np.max(_position_error(r))), 0.15),
    Metric("payload position error at end", "m", lambda r: float(_position_error(r)[-1]), 0.02),
    Metric("peak |payload roll|", "deg", _deg_peak("plant.roll_l"), 12.0),
    Metric("peak |payload pitch|", "deg", _deg_peak("plant.pitch_l"), 12.0),
    Metric("peak |payload yaw|", "deg", _deg_peak("plant.yaw_l"), 8.0),
) + COOP_METRICS[4:]

COOP_CASES["case11"] = Case(
    title="Case 11: four quads carry RotorTM's box 3 m along x, 2 m along y and 1 m up (the trajectory "
          "component's shaped step)",
    stop_time=20.0,
    parameters={"plant": spread_start(4, _ALPHA),
                "trajectory": {"x_ref": 3.0, "y_ref": 2.0, "z_ref": 1.0, "omega_ref": 1.0},
                "allocation": {"alpha": _ALPHA, "reference_mode": 1},
                **{f"vehicle_{i}": dict(BOX_ATTITUDE_GAINS) for i in range(1, 5)}},
    system="coop4",
    metrics=BOX_METRICS,
)
