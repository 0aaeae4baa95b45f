"""The mission: the commanded trajectory of the planar system, a function of time.

The raw command is a step from the quad's start position to ``(x_ref,
z_ref)``, plus a cruise at ``vx_cruise`` along x from the start until
``t_hover``; it passes through the critically damped third-order filter
``omega_ref^3 / (s + omega_ref)^3``, evaluated in closed form
(:mod:`fmus.trajectories`).  The outputs are the shaped position, velocity
and acceleration along each axis, which any controller can follow.

The start position is the quad's position at the start time (the inputs
``x_Q, z_Q``, read once), so the shaped step leaves from where the quad is.
"""
from .. import controls
from ..checks import check_parameters, require_finite
from ..trajectories import ShapedReference

#: The trajectory's parameters (the case's schedule), declared once for the model and its FMU.
PARAMETERS = controls.TRAJECTORY

#: the outputs, in the order :meth:`ReferenceTrajectory.__call__` returns them
OUTPUT_NAMES = ("x_d", "vx_d", "ax_d", "z_d", "vz_d", "az_d")


class ReferenceTrajectory:
    """Call :meth:`start` once with the start position, then the object at
    any time: ``(x_d, vx_d, ax_d, z_d, vz_d, az_d)``."""

    def __init__(self, **params):
        p = check_parameters(PARAMETERS, params, "trajectory parameter")
        self.__dict__.update(p)
        # the state, plain floats: the start time and position (fixed by start())
        self.t0 = self.x_0 = self.z_0 = 0.0

    def start(self, t, x_start, z_start):
        """Fix the start time and position; return the command at ``t``."""
        require_finite("x_Q", x_start)
        require_finite("z_Q", z_start)
        self.t0, self.x_0, self.z_0 = float(t), float(x_start), float(z_start)
        return self(t)

    def __call__(self, t):
        return ShapedReference((self.x_0, self.z_0), (self.x_ref, self.z_ref), self.vx_cruise, self.t_hover,
                               self.omega_ref, t0=self.t0)(t)
