"""Commanded trajectories shared by the controllers: shaped steps and cruises.

A function of time alone, so that parameter values define a case: the raw
command (a step from the start position to the target, plus a cruise at
``vx_cruise`` along x from ``t0`` until ``t0 + t_hover``) is passed through the
critically damped third-order filter ``omega_ref^3 / (s + omega_ref)^3``,
evaluated in closed form.  A filter with a non-negative impulse response keeps
a monotone command monotone, so the shaped cruise-then-hover command
approaches the hover point without overshoot, and its peak acceleration is
``2 e^-2 omega_ref vx_cruise`` (0.81 m/s^2 for 3 m/s at 1 rad/s).
"""
import math


def shaped_step(t, w):
    """Unit step through ``w^3/(s+w)^3``: value, first and second derivative."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    wt = w * t
    e = math.exp(-wt)
    return (1.0 - e * (1.0 + wt + 0.5 * wt * wt),
            0.5 * w * wt * wt * e,
            w * w * e * (wt - 0.5 * wt * wt))


def shaped_ramp(t, w):
    """Unit ramp through the same filter: value and two derivatives."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    wt = w * t
    e = math.exp(-wt)
    value = t - 3.0 / w + e * (3.0 / w + 2.0 * t + 0.5 * w * t * t)
    step, step_dot, _ = shaped_step(t, w)
    return value, step, step_dot


class ShapedReference:
    """Position, velocity and acceleration along each axis, from time alone.

    ``start`` and ``target`` have one value per axis; the cruise is along the
    first axis (x).  Calling it returns ``(p, p_dot, p_ddot)`` for each axis in
    turn, flattened.
    """

    def __init__(self, start, target, vx_cruise, t_hover, omega_ref, t0=0.0):
        self.start = tuple(start)
        self.delta = tuple(b - a for a, b in zip(start, target))
        self.vx, self.t_hover, self.w, self.t0 = vx_cruise, t_hover, omega_ref, t0

    def __call__(self, t):
        tau = t - self.t0
        s, sd, sdd = shaped_step(tau, self.w)
        out = []
        for p0, dp in zip(self.start, self.delta):
            out += [p0 + dp * s, dp * sd, dp * sdd]
        if self.vx != 0.0:
            r1 = shaped_ramp(tau, self.w)
            r2 = shaped_ramp(tau - self.t_hover, self.w)
            for i in range(3):
                out[i] += self.vx * (r1[i] - r2[i])
        return tuple(out)
