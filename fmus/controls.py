"""Pieces both controllers share: the pitch (attitude) command filter, the
online estimates of the total mass and of the external force, and the
parameters that declare them.

The command filter is critically damped, ``c'' = w^2 (target - c) - 2 w c'``,
with the target held between samples and solved exactly over ``dt``:
``expm(A dt) = exp(-w dt) (I + (A + w I) dt)`` for the error ``c - target``.

The total-mass estimate.  Summed over quad and payload, the vertical momentum
balance is ``F_z = M (z_Q_ddot + g) + S_z``, where ``F_z`` is the vertical
thrust and ``S_z`` the payload's swing term (``m_l l`` times the cable
direction's vertical acceleration; the planar ``m_l l f1``), known to the
controller from the command it issued.  Over one sample, with the thrust held,
``M_meas = (u1 b3_z - S_z) / ((v_z(t) - v_z(t - dt))/dt + g)`` is the mass the
plant behaved with (``b3_z`` the thrust axis's vertical component averaged
over the step), and the estimate follows it through a first-order lag of time
constant ``tau_M``: ``M_hat += (1 - exp(-dt/tau_M)) (M_meas - M_hat)``.  The
update uses the thrust that was applied (the clipped command), so a
saturated command does not wind it up; still, while the thrust or the tilt
command was saturated over the step the estimate is frozen, since the
momentum balance then has the quad far from the small-swing regime where the
controller's swing term is right.  ``tau_M = 0`` switches it off: the
controller keeps the nominal ``m_Q + m_l`` (the paper's law, bit for bit).

The external-force estimate (an extended state observer of the translational
dynamics, reduced to first order because the velocity is measured).  With an
external force ``d`` (drag on quad and payload, anything the model lacks) the
momentum balance summed over quad and payload is, per axis,
``M (v_dot + g e_z) + S = F + d``, ``F`` the thrust vector applied and ``S``
the controller's swing term.  Taking ``d`` as an extra state with
``d_dot = 0`` and the velocity as measured, the reduced-order observer with
its one pole at ``-1/tau_d`` is ``d_hat_dot = (d_meas - d_hat) / tau_d`` with
``d_meas = M (v_dot + g e_z) + S - F`` (its Luenberger form needs no
derivative of ``v``; sampled, ``v_dot`` is the difference quotient over the
step, exact for a force held over it), solved exactly over each step:
``d_hat += (1 - exp(-dt/tau_d)) (d_meas - d_hat)``.  The controller subtracts
``d_hat`` from the thrust vector it would command.  It is frozen, like the
mass estimate, while the command was saturated (thrust or tilt) over the step:
the cancellation cannot be applied then, and freezing keeps ``d_hat`` from
chasing a force the rotors cannot hold (anti-windup).  With the mass estimate
on, the two would read one vertical residual (at hover a mass error ``dM`` is
the vertical force ``-dM g``): the vertical axis is then the mass estimate's
and ``d_hat_z`` stays 0.  ``tau_d = 0`` switches it off (the paper's law, bit
for bit).  Derivation, alternatives measured, tuning:
``fmus/controller/README.md``.
"""
import math

from .cable import GRAVITY_RANGE, LENGTH_RANGE, MASS_RANGE, PAYLOAD_RANGE
from .checks import Parameter

#: What both controllers assume of the system (each adds its inertias).
MODEL = (
    # the plants' valid ranges (fmus/plant/README.md, "Valid ranges"): a model
    # the controller assumes outside them is no plant these components simulate
    Parameter("m_Q", 1.0, "kg", "quadcopter mass assumed by the controller", "> 0", range=MASS_RANGE),
    Parameter("m_l", 0.5, "kg", "payload mass assumed by the controller", ">= 0", range=PAYLOAD_RANGE),
    Parameter("l", 0.75, "m", "cable length assumed by the controller", "> 0", range=LENGTH_RANGE),
    Parameter("g", 9.81, "m/s2", "gravitational acceleration", "> 0", range=GRAVITY_RANGE),
)

#: The commanded trajectory of both controllers (:mod:`fmus.trajectories`; the 3D one adds y and yaw).
TRAJECTORY = (
    Parameter("x_ref", 0.0, "m", "commanded hover position along x (start of the cruise)"),
    Parameter("z_ref", 0.0, "m", "commanded altitude"),
    Parameter("vx_cruise", 0.0, "m/s", "cruise speed along x from t = 0 until t_hover (0: hover)"),
    Parameter("t_hover", 0.0, "s", "time at which the cruise ends and the quad is commanded to hover", ">= 0"),
    Parameter("omega_ref", 1.0, "rad/s", "bandwidth of the third-order shaping of the commanded trajectory",
              "> 0"),
)

#: The parameters of the mass estimate, the force estimate and the thrust limit.
PARAMETERS = (
    Parameter("tau_M", 0.0, "s", "time constant of the online total-mass estimate (0: off, the nominal "
              "m_Q + m_l as in the paper)", ">= 0"),
    Parameter("tau_d", 0.0, "s", "time constant of the online external-force estimate fed forward into the "
              "thrust (0: off, as in the paper)", ">= 0"),
    Parameter("tau_trail", 0.0, "s", "time constant of the slow mean of the swing about which the swing is "
              "damped, the trailing angle in a wind (0: about 0, as in the paper)", ">= 0"),
    Parameter("u1_max", 30.0, "N", "largest thrust the rotors give (the command is clipped to [0, u1_max])",
              "> 0"),
)


def advance_command_filter(c, c_dot, target, w, dt):
    """The critically damped command filter with ``target`` held, solved
    exactly over ``dt``: the new ``(c, c_dot)``."""
    e, ed = c - target, c_dot
    k = math.exp(-w * dt)
    e_new = k * (e * (1.0 + w * dt) + ed * dt)
    ed_new = k * (-w * w * dt * e + ed * (1.0 - w * dt))
    return target + e_new, ed_new


def backstepping_axis(angle, rate, c, c_dot, target, w, lam, lam_rate):
    """The desired angular acceleration of one axis of the nested
    backstepping loop (the paper's pitch loop; each Euler angle's in 3D), on
    the command-filtered target ``c`` (``c_dot``), the filter's ``target``
    and bandwidth ``w``: the angle error decays at ``lam``, the rate error
    about the rate that makes it so at ``lam_rate``."""
    c_ddot = w * w * (target - c) - 2.0 * w * c_dot
    rate_d = -lam * (angle - c) + c_dot
    rate_d_dot = -lam * (rate - c_dot) + c_ddot
    return -lam_rate * (rate - rate_d) + rate_d_dot


def clip_thrust(u1, u1_max, saturated):
    """``u1`` clipped to ``[0, u1_max]``, and whether the command saturated
    (``saturated`` already, or clipped here)."""
    if u1 < 0.0:
        return 0.0, True
    if u1 > u1_max:
        return u1_max, True
    return u1, saturated


class MassEstimate:
    """``M_hat`` from the vertical momentum balance (module docstring)."""

    def __init__(self, M, tau, g):
        self.M_hat = M
        self.tau, self.g = tau, g
        self._dt = self._gain = None
        self._vz = None

    @property
    def active(self):
        return self.tau > 0.0

    def start(self, vz):
        self._vz = vz

    def update(self, dt, vz, vertical_thrust, swing_term, frozen):
        """Take one sample: ``vertical_thrust`` = ``u1 b3_z`` applied over the
        last ``dt``, ``swing_term`` = ``S_z`` of that command."""
        if dt <= 0.0:
            return self.M_hat
        a = (vz - self._vz) / dt + self.g
        self._vz = vz
        # A quad falling at near g carries no information about its mass.
        if frozen or a < 0.25 * self.g:
            return self.M_hat
        if dt != self._dt:
            self._dt, self._gain = dt, 1.0 - math.exp(-dt / self.tau)
        self.M_hat += self._gain * ((vertical_thrust - swing_term) / a - self.M_hat)
        return self.M_hat


class DisturbanceEstimate:
    """``d_hat``, the external force on quad and payload, per axis (module
    docstring); the last axis is the vertical one."""

    def __init__(self, M, tau, g, axes, vertical=True):
        self.d_hat = [0.0] * axes
        self.tau, self.g = tau, g
        #: the vertical axis is estimated (False while the mass estimate owns it)
        self.vertical = vertical
        self._dt = self._gain = None
        self._v = None

    @property
    def active(self):
        return self.tau > 0.0

    def start(self, v):
        self._v = tuple(v)

    def update(self, dt, v, M, force, swing_term, frozen):
        """Take one sample: ``v`` the velocity now, ``M`` the total mass the
        command was computed with, ``force`` the thrust vector applied over
        the last ``dt`` and ``swing_term`` the swing term ``S`` of that command."""
        if dt <= 0.0:
            return self.d_hat
        v_old, self._v = self._v, tuple(v)
        if frozen:
            return self.d_hat
        if dt != self._dt:
            self._dt, self._gain = dt, 1.0 - math.exp(-dt / self.tau)
        last = len(v) - 1
        for i in range(last if not self.vertical else last + 1):
            gravity = self.g if i == last else 0.0
            d_meas = M * ((v[i] - v_old[i]) / dt + gravity) + swing_term[i] - force[i]
            self.d_hat[i] += self._gain * (d_meas - self.d_hat[i])
        return self.d_hat


class SlowMean:
    """A first-order lag of a measured signal, solved exactly over each step:
    the swing coordinates' slow mean, which in a steady wind is the trailing
    angle's (``fmus/controller/README.md``).  Starts at 0, the hanging
    equilibrium without wind."""

    def __init__(self, tau, size):
        self.tau = tau
        self.value = [0.0] * size
        self._dt = self._gain = None

    @property
    def active(self):
        return self.tau > 0.0

    def update(self, dt, signal):
        if dt <= 0.0:
            return self.value
        if dt != self._dt:
            self._dt, self._gain = dt, 1.0 - math.exp(-dt / self.tau)
        for i, x in enumerate(signal):
            self.value[i] += self._gain * (x - self.value[i])
        return self.value
