"""Commanded trajectories: shaped steps and cruises (the trajectory components' and the controllers' models').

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


def _shaped(t, w):
    """The unit step through ``w^3/(s+w)^3`` (value, first and second
    derivative), then the unit ramp's value, from one exponential (the
    reference evaluates both at every communication point)."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    wt = w * t
    e = math.exp(-wt)
    return (1.0 - e * (1.0 + wt + 0.5 * wt * wt),
            0.5 * w * wt * wt * e,
            w * w * e * (wt - 0.5 * wt * wt),
            t - 3.0 / w + e * (3.0 / w + 2.0 * t + 0.5 * w * t * t))


def shaped_step(t, w):
    """Unit step through ``w^3/(s+w)^3``: value, first and second derivative."""
    return _shaped(t, w)[:3]


def shaped_ramp(t, w):
    """Unit ramp through the same filter: value and two derivatives."""
    step, step_dot, _, value = _shaped(t, w)
    return value, step, step_dot

#: the commanded trajectory's signals, ``(name, unit, meaning)``, in the order
#: the planar control law takes them: the trajectory component's outputs and
#: the controller's inputs, one table for both ends of the connection
COMMAND_SIGNALS = (
    ("x_d", "m", "commanded position along x"),
    ("vx_d", "m/s", "commanded velocity along x"),
    ("ax_d", "m/s2", "commanded acceleration along x"),
    ("z_d", "m", "commanded altitude"),
    ("vz_d", "m/s", "commanded vertical velocity"),
    ("az_d", "m/s2", "commanded vertical acceleration"),
)

#: the same for the spatial system: y between x and z, and the yaw
COMMAND_SIGNALS_3D = COMMAND_SIGNALS[:3] + (
    ("y_d", "m", "commanded position along y"),
    ("vy_d", "m/s", "commanded velocity along y"),
    ("ay_d", "m/s2", "commanded acceleration along y"),
    ("z_d", "m", "commanded altitude (z up)"),
) + COMMAND_SIGNALS[4:] + (("psi_d", "rad", "commanded yaw"),)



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
        s, sd, sdd, ramp = _shaped(tau, self.w)
        out = []
        for p0, dp in zip(self.start, self.delta):
            out += [p0 + dp * s, dp * sd, dp * sdd]
        if self.vx != 0.0:  # the cruise: the ramp from t0 less the ramp from t0 + t_hover
            s2, sd2, _, ramp2 = _shaped(tau - self.t_hover, self.w)
            vx = self.vx
            out[0] += vx * (ramp - ramp2)
            out[1] += vx * (s - s2)
            out[2] += vx * (sd - sd2)
        return tuple(out)
