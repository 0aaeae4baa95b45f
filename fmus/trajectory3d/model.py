"""The mission of the spatial system: the planar trajectory plus y and a yaw.

As :mod:`fmus.trajectory.model`: a step from the quad's start position to
``(x_ref, y_ref, z_ref)`` plus a cruise at ``vx_cruise`` along x until
``t_hover``, through ``omega_ref^3 / (s + omega_ref)^3`` in closed form; the
commanded yaw is ``psi_ref``, held.
"""
from .. import controls
from ..checks import Parameter, check_parameters, require_finite
from ..trajectories import ShapedReference

PARAMETERS = (
    Parameter("y_ref", 0.0, "m", "commanded position along y"),
    Parameter("psi_ref", 0.0, "rad", "commanded yaw"),
) + controls.TRAJECTORY

#: the outputs, in the order :meth:`ReferenceTrajectory3D.__call__` returns them
OUTPUT_NAMES = ("x_d", "vx_d", "ax_d", "y_d", "vy_d", "ay_d", "z_d", "vz_d", "az_d", "psi_d")


class ReferenceTrajectory3D:
    """Call :meth:`start` once with the start position, then the object at
    any time: :data:`OUTPUT_NAMES`' values."""

    def __init__(self, **params):
        p = check_parameters(PARAMETERS, params, "trajectory parameter")
        self.__dict__.update(p)
        # the state, plain floats: the start time and position (fixed by start())
        self.t0 = self.x_0 = self.y_0 = self.z_0 = 0.0

    def start(self, t, x_start, y_start, z_start):
        """Fix the start time and position; return the command at ``t``."""
        for name, value in (("x_Q", x_start), ("y_Q", y_start), ("z_Q", z_start)):
            require_finite(name, value)
        self.t0, self.x_0, self.y_0, self.z_0 = float(t), float(x_start), float(y_start), float(z_start)
        return self(t)

    def __call__(self, t):
        shape = ShapedReference((self.x_0, self.y_0, self.z_0), (self.x_ref, self.y_ref, self.z_ref),
                                self.vx_cruise, self.t_hover, self.omega_ref, t0=self.t0)
        return shape(t) + (self.psi_ref,)
