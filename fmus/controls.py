"""Pieces both controllers share: the pitch (attitude) command filter, the
online estimate of the total mass, and the parameters that declare them.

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
"""
import math

from .checks import Parameter

#: What both controllers assume of the system (each adds its inertias).
MODEL = (
    Parameter("m_Q", 1.0, "kg", "quadcopter mass assumed by the controller", "> 0"),
    Parameter("m_l", 0.5, "kg", "payload mass assumed by the controller", ">= 0"),
    Parameter("l", 0.75, "m", "cable length assumed by the controller", "> 0"),
    Parameter("g", 9.81, "m/s2", "gravitational acceleration", "> 0"),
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

#: The parameters of the mass estimate and the thrust limit.
PARAMETERS = (
    Parameter("tau_M", 0.0, "s", "time constant of the online total-mass estimate (0: off, the nominal "
              "m_Q + m_l as in the paper)", ">= 0"),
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
