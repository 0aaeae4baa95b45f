"""The simulation cases: each is parameter values, a system, a stop time, and
the metrics it is judged by, with their bounds.

A :class:`Metric` is a number computed from a run's columns and an optional
bound; ``run.py`` prints them, the sweeps tabulate them, the tests assert them.
A case's metrics describe the whole case: a run stopped early is judged by
:data:`GENERIC_METRICS` instead.
"""
import math
from typing import Callable, Dict, NamedTuple, Optional, Tuple

import numpy as np

from fmus.coop_rotortm import defaults


class Metric(NamedTuple):
    label: str
    unit: str
    #: ``value(run)`` with ``run`` a :class:`Run`
    value: Callable
    bound: Optional[float] = None
    op: str = "<="  # the bound holds if value <op> bound
    #: left out of the table of a run that lacks its columns (a swapped FMU
    #: need not have every output of ours); otherwise such a run fails it
    optional: bool = False

    def holds(self, value):
        if self.bound is None:
            return None
        if self.op not in ("<=", ">="):
            raise ValueError(f"metric {self.label!r}: op must be '<=' or '>=', got {self.op!r}")
        return bool(value <= self.bound) if self.op == "<=" else bool(value >= self.bound)

    @property
    def bound_text(self):
        return "" if self.bound is None else f"{self.op} {self.bound:g}"


class Run:
    """A run's columns by name, for the metrics: ``run["plant.x_Q"]``, ``run.t``."""

    def __init__(self, columns, data):
        self._columns = {name: data[:, i] for i, name in enumerate(columns)}
        self.t = self._columns["time"]

    def __getitem__(self, name):
        try:
            return self._columns[name]
        except KeyError:
            raise KeyError(f"the run recorded no {name}") from None

    def __contains__(self, name):
        return name in self._columns

    def window(self, start=None, stop=None):
        """Boolean mask of the communication points with start <= t <= stop."""
        mask = np.ones(len(self.t), dtype=bool)
        if start is not None:
            mask &= self.t >= start
        if stop is not None:
            mask &= self.t <= stop
        return mask

    def last(self, seconds):
        return self.t >= self.t[-1] - seconds


def rms(values):
    return math.sqrt(float(np.mean(np.square(values)))) if len(values) else math.nan


def peak(values):
    return float(np.max(np.abs(values)))


def _deg_rms(name, mask):
    return lambda r: math.degrees(rms(r[name][mask(r)]))


def _rate_error(estimator="estimator", angle="phi_l"):
    return lambda r: rms(r[f"{estimator}.phi_l_dot_hat"] - r[f"plant.{angle}_dot"])


def _lateral_rate_error(r):
    # One estimator of both swings (the 3D EKF) reports theta_l itself; else estimator_lat does.
    if "estimator.theta_l_dot_hat" in r:
        return rms(r["estimator.theta_l_dot_hat"] - r["plant.theta_l_dot"])
    return _rate_error("estimator_lat", "theta_l")(r)


def _slack_steps(r):
    if "plant.cable_slack" not in r and "plant.cable_slack_1" in r:  # a cooperative plant: one flag per cable
        return float(sum(np.sum(r[f"plant.cable_slack_{i}"] > 0.5) for i in range(1, _cables(r) + 1)))
    return float(np.sum(r["plant.cable_slack"] > 0.5))


def _cables(r):
    """The number of cables of a cooperative run (its plant's ``cable_slack_<i>``)."""
    n = 0
    while f"plant.cable_slack_{n + 1}" in r:
        n += 1
    return n


#: Every case with a plant that flags a slack cable adds this one.
SLACK = Metric("steps with a slack cable", "", _slack_steps, 0.0, optional=True)

CASE1_METRICS = (
    Metric("peak |x_Q|", "m", lambda r: peak(r["plant.x_Q"]), 1.0),
    Metric("|x_Q| at end", "m", lambda r: abs(float(r["plant.x_Q"][-1])), 0.1),
    Metric("peak |z_Q|", "m", lambda r: peak(r["plant.z_Q"]), 0.2),
    Metric("peak |theta|", "deg", lambda r: math.degrees(peak(r["plant.theta"])), 30.0),
    Metric("RMS swing, last 10 s", "deg", _deg_rms("plant.phi_l", lambda r: r.last(10.0)), 2.0),
    Metric("RMS swing-rate estimation error", "rad/s", _rate_error(), 0.25),
    SLACK,
)

CASE2_METRICS = (
    Metric("|mean speed 30-50 s - 3 m/s|", "m/s",
           lambda r: abs(float(np.mean(r["plant.vx_Q"][r.window(30.0, 50.0)])) - 3.0), 0.1),
    Metric("RMS swing, 30-50 s", "deg", _deg_rms("plant.phi_l", lambda r: r.window(30.0, 50.0)), 2.0),
    Metric("RMS swing, 90-100 s", "deg", _deg_rms("plant.phi_l", lambda r: r.window(90.0)), 2.0),
    Metric("|x_Q - 150 m| at end", "m", lambda r: abs(float(r["plant.x_Q"][-1]) - 150.0), 0.2),
    Metric("peak |z_Q|", "m", lambda r: peak(r["plant.z_Q"]), 0.3),
    Metric("peak |theta|", "deg", lambda r: math.degrees(peak(r["plant.theta"])), 35.0),
    Metric("RMS swing-rate estimation error", "rad/s", _rate_error(), 0.25),
    SLACK,
)

def _mean_deg(name, start, stop):
    return lambda r: math.degrees(float(np.mean(r[name][r.window(start, stop)])))


def _deg_about_trailing(start, stop):
    """RMS of the swing about the trailing angle of the window (the window's
    mean swing; README, case 5)."""
    return lambda r: math.degrees(float(np.std(r["plant.phi_l"][r.window(start, stop)])))


def _unbounded(metric, note):
    return metric._replace(label=f"{metric.label} {note}", bound=None)


#: RMS of the swing about 0 in the wind measures the trailing angle no
#: controller can remove at constant velocity: printed, not bounded.
_ABOUT_ZERO = {"RMS swing, 30-50 s", "RMS swing, 90-100 s"}

#: Case 2's bounds, the swing judged about the trailing angle (the window's
#: mean swing, the quasi-static angle under the window's mean drag), and what
#: the wind did.  The trailing-angle bounds come from the reference loop (the
#: true drag force and the true swing fed to this controller,
#: ``benchmarks/case5_wind.py``): its worst over wind seeds 0-19 (4.90 and
#: 2.21 deg) plus 10%, rounded up to 0.1 deg; the issue's 2 deg is out of
#: reach in turbulence (the reference misses it in 15 of 20 seeds; README, case 5).
CASE5_METRICS = tuple(_unbounded(m, "(about 0)") if m.label in _ABOUT_ZERO else m for m in CASE2_METRICS) + (
    Metric("RMS swing about trail, 30-50 s", "deg", _deg_about_trailing(30.0, 50.0), 5.4),
    Metric("RMS swing about trail, 90-100 s", "deg", _deg_about_trailing(90.0, None), 2.5),
    Metric("trailing angle, 30-50 s", "deg", _mean_deg("plant.phi_l", 30.0, 50.0)),
    Metric("trailing angle, 90-100 s", "deg", _mean_deg("plant.phi_l", 90.0, None)),
    Metric("mean wind_x", "m/s", lambda r: float(np.mean(r["wind.wind_x"])), optional=True),
    Metric("RMS gust along x", "m/s", lambda r: float(np.std(r["wind.wind_x"])), optional=True),
    Metric("RMS gust along z", "m/s", lambda r: float(np.std(r["wind.wind_z"])), optional=True),
    # where the envelope ends (README, case 5): the command at the tilt or thrust limit
    Metric("peak |theta_d| (tilt limit 30 deg)", "deg", lambda r: math.degrees(peak(r["controller.theta_d"]))),
    Metric("peak u1 (thrust limit 30 N)", "N", lambda r: float(np.max(r["controller.u1"]))),
)

CASE3_METRICS = (
    Metric("RMS phi_l, last 10 s", "deg", _deg_rms("plant.phi_l", lambda r: r.last(10.0)), 2.0),
    Metric("RMS theta_l, last 10 s", "deg", _deg_rms("plant.theta_l", lambda r: r.last(10.0)), 2.0),
    Metric("peak |x_Q|", "m", lambda r: peak(r["plant.x_Q"]), 1.0),
    Metric("peak |y_Q|", "m", lambda r: peak(r["plant.y_Q"]), 1.0),
    Metric("peak |z_Q|", "m", lambda r: peak(r["plant.z_Q"])),
    Metric("peak |phi| (roll)", "deg", lambda r: math.degrees(peak(r["plant.phi"]))),
    Metric("peak |theta| (pitch)", "deg", lambda r: math.degrees(peak(r["plant.theta"]))),
    Metric("RMS phi_l_dot estimation error", "rad/s", _rate_error()),
    Metric("RMS theta_l_dot estimation error", "rad/s", _lateral_rate_error),
    SLACK,
)

def _deg_std_last(name, seconds=10.0):
    return lambda r: math.degrees(float(np.std(r[name][r.last(seconds)])))


#: Case 3's metrics in a crosswind: the final position and the swing about
#: the trailing angles (each angle's mean over the last 10 s), bounded; case
#: 3's about 0, printed.  The lateral swing's bound is the reference's (the
#: true drag and swing fed to the controller, ``benchmarks/case5_wind.py
#: --case7``) worst over wind seeds 0-9, 2.43 deg, plus 10%, rounded up: the
#: issue's 2 deg is out of its reach in seed 2.
CASE7_METRICS = (
    Metric("|x_Q| at end", "m", lambda r: abs(float(r["plant.x_Q"][-1])), 0.1),
    Metric("|y_Q| at end", "m", lambda r: abs(float(r["plant.y_Q"][-1])), 0.1),
    Metric("RMS phi_l about trail, last 10 s", "deg", _deg_std_last("plant.phi_l"), 2.0),
    Metric("RMS theta_l about trail, last 10 s", "deg", _deg_std_last("plant.theta_l"), 2.7),
    Metric("trailing phi_l, last 10 s", "deg", lambda r: math.degrees(float(np.mean(r["plant.phi_l"][r.last(10.0)])))),
    Metric("trailing theta_l, last 10 s", "deg",
           lambda r: math.degrees(float(np.mean(r["plant.theta_l"][r.last(10.0)])))),
) + tuple(_unbounded(m, "(about 0)") if m.label.startswith("RMS ") and "last 10 s" in m.label else m
          for m in CASE3_METRICS) + (
    Metric("mean wind_y", "m/s", lambda r: float(np.mean(r["wind.wind_y"])), optional=True),
    Metric("RMS gust along y", "m/s", lambda r: float(np.std(r["wind.wind_y"])), optional=True),
)


def _last(name, seconds=10.0):
    return lambda r: r[name][r.last(seconds)]


def _jerk_energies(r):
    """The energy lost at each jerk: the steps of ``plant.cable_energy_lost``."""
    steps = np.diff(r["plant.cable_energy_lost"])
    return steps[steps > 0.0]


#: A case whose cable goes slack: the other cases' bounds, over the last 10 s,
#: and what the slack phases and jerks were.
CABLE_METRICS = (
    Metric("peak |x_Q - x_d|, last 10 s", "m",
           lambda r: peak(_last("plant.x_Q")(r) - _last("trajectory.x_d")(r)), 1.0),
    Metric("|x_Q - x_d| at end", "m", lambda r: abs(float(r["plant.x_Q"][-1] - r["trajectory.x_d"][-1])), 0.1),
    Metric("|z_Q - z_d| at end", "m", lambda r: abs(float(r["plant.z_Q"][-1] - r["trajectory.z_d"][-1])), 0.2),
    Metric("peak |z_Q - z_d|, last 10 s", "m",
           lambda r: peak(_last("plant.z_Q")(r) - _last("trajectory.z_d")(r)), 0.2),
    Metric("peak |theta|, last 10 s", "deg", lambda r: math.degrees(peak(_last("plant.theta")(r))), 30.0),
    Metric("RMS swing, last 10 s", "deg", _deg_rms("plant.phi_l", lambda r: r.last(10.0)), 2.0),
    Metric("RMS rate estimation error, last 10 s", "rad/s",
           lambda r: rms(_last("estimator.phi_l_dot_hat")(r) - _last("plant.phi_l_dot")(r)), 0.25),
    Metric("steps with a slack cable, last 10 s", "", lambda r: float(np.sum(_last("plant.cable_slack")(r) > 0.5)),
           0.0),
    Metric("steps with a slack cable", "", _slack_steps),
    Metric("peak cable tension", "N", lambda r: float(np.max(r["plant.cable_tension"]))),
    Metric("jerks", "", lambda r: float(len(_jerk_energies(r)))),
    Metric("energy lost at the first jerk", "J",
           lambda r: float(_jerk_energies(r)[0]) if len(_jerk_energies(r)) else 0.0),
    Metric("energy lost at the jerks", "J", lambda r: float(r["plant.cable_energy_lost"][-1])),
)

def _position_error(r):
    """The distance of the quad from its reference position: x, z (and y in
    the spatial system), the vertical as much as the horizontal; in a
    cooperative run (several quads, one payload) the payload's distance from
    its commanded position, which is what that system is commanded."""
    if "plant.x_Q" not in r and "allocation.x_l_ref" in r:
        return float(np.max(np.sqrt(sum(np.square(r[f"plant.{a}_l"] - r[f"allocation.{a}_l_ref"]) for a in "xyz"))))
    spatial = "trajectory.y_d" in r  # a planar mission commands y = 0, whatever plant flies it
    axes = ("x", "y", "z") if spatial or "plant.y_Q" in r else ("x", "z")
    return float(np.max(np.sqrt(sum(np.square(r[f"plant.{a}_Q"] - (r[f"trajectory.{a}_d"] if a != "y" or spatial else 0.0))
                                    for a in axes))))


#: The generic bound on the position error: a quad this far from its
#: reference has left any scenario of the paper (the largest error of the
#: cases, case 6's 8 m dash, is 5.6 m).
GENERIC_POSITION_BOUND = 10.0

#: What a run that is not a whole case (``--stop-time``) is judged by.
GENERIC_METRICS = (
    Metric("peak |p_Q - p_d|", "m", _position_error, GENERIC_POSITION_BOUND),
    Metric("peak |theta|", "deg", lambda r: math.degrees(peak(r["plant.theta"]))),
    Metric("RMS swing-rate estimation error", "rad/s", _rate_error()),
    SLACK,
)


class Case(NamedTuple):
    title: str
    stop_time: float
    #: instance -> {parameter: value}; every other parameter keeps the FMU's default
    parameters: Dict[str, Dict[str, float]]
    system: str = "planar"  # a key of cosim.system.SYSTEMS
    metrics: Tuple[Metric, ...] = GENERIC_METRICS
    #: a figure function of cosim.plots to use instead of the system's
    plot: Optional[str] = None
    #: further runs drawn with the case's: (name, parameter changes), written
    #: to ``<case>_<name>.csv``
    overlays: Tuple[Tuple[str, Dict[str, Dict[str, float]]], ...] = ()


CASES = {
    "case1": Case(
        title="Case 1: hover at the origin, payload released at phi_l = 30 deg",
        stop_time=30.0,
        parameters={"plant": {"phi_l_0": math.radians(30.0)}},
        metrics=CASE1_METRICS,
    ),
    "case2": Case(
        title="Case 2: cruise at 3 m/s along x from hover, commanded to hover at t = 50 s",
        stop_time=100.0,
        parameters={"trajectory": {"vx_cruise": 3.0, "t_hover": 50.0}},
        metrics=CASE2_METRICS,
    ),
    "case3": Case(
        title="Case 3: hover, payload released at theta_l = 20 deg, phi_l = 30 deg (3D plant and controller)",
        stop_time=30.0,
        parameters={"plant": {"theta_l_0": math.radians(20.0), "phi_l_0": math.radians(30.0)}},
        system="spatial",
        metrics=CASE3_METRICS,
    ),
    "case4": Case(
        title="Case 4: hover, payload released at phi_l = 120 deg: the cable goes slack and snaps taut",
        stop_time=30.0,
        parameters={"plant": {"phi_l_0": math.radians(120.0), "cable_model": 1}},
        metrics=CABLE_METRICS,
        plot="plot_cable",
        overlays=(("rigid", {"plant": {"cable_model": 0}}),),
    ),
    "case5": Case(
        title="Case 5: case 2 into a 5 m/s headwind with moderate Dryden turbulence, drag on quad and payload",
        stop_time=100.0,
        parameters={"trajectory": {"vx_cruise": 3.0, "t_hover": 50.0},
                    "controller": {"tau_d": 0.05, "tau_trail": 10.0},
                    "plant": {"cd_area_Q": 0.03, "cd_area_l": 0.01},
                    # toward -x: a headwind; 8 m/s through the air while cruising
                    "wind": {"mean_speed": 5.0, "mean_direction": math.pi, "turbulence_level": 2,
                             "altitude": 10.0, "airspeed": 8.0}},
        system="planar_wind",
        metrics=CASE5_METRICS,
    ),
    "case6": Case(
        title="Case 6: an 8 m dash along x (omega_ref = 6 rad/s): the cable goes slack while braking",
        stop_time=30.0,
        parameters={"plant": {"cable_model": 1}, "trajectory": {"x_ref": 8.0, "omega_ref": 6.0}},
        metrics=CABLE_METRICS,
        plot="plot_cable",
        overlays=(("rigid", {"plant": {"cable_model": 0}}),),
    ),
    "case7": Case(
        title="Case 7: case 3's hover in a 5 m/s crosswind along y with moderate Dryden turbulence "
              "(3D, force estimate on)",
        stop_time=30.0,
        parameters={"plant": {"theta_l_0": math.radians(20.0), "phi_l_0": math.radians(30.0),
                              "cd_area_Q": 0.03, "cd_area_l": 0.01},
                    "controller": {"tau_d": 0.05, "tau_trail": 10.0},
                    # toward +y; hovering, the quad moves through the frozen turbulence at the wind's speed
                    "wind": {"mean_speed": 5.0, "mean_direction": 0.5 * math.pi, "turbulence_level": 2,
                             "altitude": 10.0, "airspeed": 5.0}},
        system="spatial_wind",
        metrics=CASE7_METRICS,
    ),
}


# -- cooperative transport (docs/coop.md): cases 8 and on, their metrics and bounds --------

#: The closest two quads' centres may come (m): RotorTM's snapdragonfly has
#: 0.1075 m arms, so two vehicles' rotor discs stay clear of each other with
#: margin above this.
SAFETY_DISTANCE = 0.4


def vehicle_count(columns):
    """The number of vehicles of a cooperative run: its plant's ``x_Q_1``,
    ``x_Q_2``, ... among ``columns`` (a run's names, or a mapping by them)."""
    n = 0
    while f"plant.x_Q_{n + 1}" in columns:
        n += 1
    return n


def _coop_position_error(r):
    return np.sqrt(sum((r[f"plant.{a}_l"] - r[f"allocation.{a}_l_ref"]) ** 2 for a in "xyz"))


def _min_distance(r):
    n = vehicle_count(r)
    d = np.inf
    for i in range(1, n + 1):
        for j in range(i + 1, n + 1):
            dij = np.sqrt(sum((r[f"plant.{a}_Q_{i}"] - r[f"plant.{a}_Q_{j}"]) ** 2 for a in "xyz"))
            d = min(d, float(np.min(dij)))
    return d


def _min_taut_tension(r):
    """The smallest cable tension at the communication points where that cable was taut throughout the step."""
    n, low = vehicle_count(r), np.inf
    for i in range(1, n + 1):
        taut = r[f"plant.cable_slack_{i}"] < 0.5
        if np.any(taut):
            low = min(low, float(np.min(r[f"plant.cable_tension_{i}"][taut])))
    return low


def _coop_slack_steps(r):
    return float(sum(np.sum(r[f"plant.cable_slack_{i}"] > 0.5) for i in range(1, vehicle_count(r) + 1)))


def _deg_peak(name, start=None):
    return lambda r: math.degrees(peak(r[name][r.window(start)]))


COOP_METRICS = (
    Metric("peak payload position error", "m", lambda r: float(np.max(_coop_position_error(r))), 0.25),
    Metric("payload position error at end", "m", lambda r: float(_coop_position_error(r)[-1]), 0.02),
    Metric("peak |payload roll|", "deg", _deg_peak("plant.roll_l"), 8.0),
    Metric("peak |payload yaw|", "deg", _deg_peak("plant.yaw_l"), 8.0),
    Metric("smallest tension of a taut cable", "N", _min_taut_tension, 0.1, op=">="),
    Metric("steps with a slack cable", "", _coop_slack_steps, 0.0),
    Metric("closest approach of two quads", "m", _min_distance, SAFETY_DISTANCE, op=">="),
    Metric("peak |quad tilt|", "deg", lambda r: max(
        math.degrees(peak(np.arccos(np.clip(np.cos(r[f"plant.phi_{i}"]) * np.cos(r[f"plant.theta_{i}"]), -1, 1))))
        for i in range(1, vehicle_count(r) + 1)), 30.0),
)

def _coop_slack_steps_last(seconds):
    return lambda r: float(sum(np.sum(r[f"plant.cable_slack_{i}"][r.last(seconds)] > 0.5)
                               for i in range(1, vehicle_count(r) + 1)))


#: The dash of case 10: the cables' episode, and that the system settles after it.
SLACK_DASH_METRICS = (
    Metric("steps with a slack cable", "", _coop_slack_steps, 1.0, op=">="),
    Metric("steps with a slack cable, last 20 s", "", _coop_slack_steps_last(20.0), 0.0),
    Metric("energy lost in the jerks", "J", lambda r: float(r["plant.cable_energy_lost"][-1]), 1e-4, op=">="),
    Metric("smallest tension of a taut cable", "N", _min_taut_tension, 0.05, op=">="),
    Metric("closest approach of two quads", "m", _min_distance, SAFETY_DISTANCE, op=">="),
    Metric("payload position error at end", "m", lambda r: float(_coop_position_error(r)[-1]), 0.02),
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


BOX_METRICS = (
    Metric("peak payload position error", "m", lambda r: float(np.max(_coop_position_error(r))), 0.15),
    Metric("payload position error at end", "m", lambda r: float(_coop_position_error(r)[-1]), 0.02),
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
                "allocation": {"alpha": _ALPHA, "reference_mode": 1}},
    system="coop4",
    metrics=BOX_METRICS,
)


CASES.update(COOP_CASES)


def get_case(name):
    try:
        return CASES[name]
    except KeyError:
        raise KeyError(f"unknown case {name!r}; known cases: {', '.join(CASES)}") from None


class NotAvailable(float):
    """The value of a metric the run's columns cannot give: NaN (so every
    table and sum treats it as one) with the reason, which the printout shows."""

    def __new__(cls, reason):
        value = super().__new__(cls, math.nan)
        value.reason = reason
        return value


def evaluate(metrics, columns, data):
    """``[(metric, value, ok), ...]``.  A metric whose columns the run lacks
    (a swapped FMU need not have our components' extra outputs) is
    :class:`NotAvailable`, with the missing column as the reason, and its
    bound is not met; an optional one is left out."""
    run = Run(columns, data)
    rows = []
    for metric in metrics:
        try:
            value = float(metric.value(run))
        except KeyError as missing:
            if metric.optional:
                continue
            rows.append((metric, NotAvailable(missing.args[0]), None if metric.bound is None else False))
            continue
        rows.append((metric, value, metric.holds(value)))
    return rows


def case_metrics(case, columns, data, whole=True):
    """The metrics a run is judged by: the case's own for a whole case run,
    the generic ones for a run stopped early (``whole`` false)."""
    return evaluate(case.metrics if whole else GENERIC_METRICS, columns, data)
