"""Quadratic air drag on the quad and on the payload, shared by both plants.

Each body feels ``F = -1/2 rho_air (C_d A) |v - w| (v - w)``, with ``v`` its
velocity and ``w`` the wind (the same at both bodies: they are a cable length
apart, far less than the wind's scale lengths).  The plants take ``w`` as
inputs and pass the two Cartesian forces into their dynamics, where they enter
as generalized forces ``Q = J_Q^T F_Q + J_l^T F_l`` (the plant READMEs derive it).
Both drag areas 0, the default, is the paper's model: no forces at all.
"""
import math

from .checks import Parameter, check_parameters, require_finite

#: The air's parameters, declared once for both plants and their FMUs.
AIR_PARAMETERS = (
    Parameter("cd_area_Q", 0.0, "m2", "drag area C_d A of the quad (0: no drag, the paper's model)", ">= 0"),
    Parameter("cd_area_l", 0.0, "m2", "drag area C_d A of the payload (0: no drag, the paper's model)", ">= 0"),
    Parameter("rho_air", 1.225, "kg/m3", "air density", ">= 0"),
)


class Drag:
    """The drag law of both bodies: ``forces(wind)`` is the callable the
    plants' dynamics take, or None when neither body has a drag area."""

    def __init__(self, **parameters):
        p = check_parameters(AIR_PARAMETERS, parameters, "air parameter")
        self.cd_area_Q, self.cd_area_l, self.rho_air = p["cd_area_Q"], p["cd_area_l"], p["rho_air"]
        self.k_Q = 0.5 * self.rho_air * self.cd_area_Q
        self.k_l = 0.5 * self.rho_air * self.cd_area_l
        self.active = self.k_Q > 0.0 or self.k_l > 0.0

    def forces(self, wind):
        """``forces(X_Q, V_Q, X_l, V_l) -> (F_Q, F_l)`` for the wind vector
        ``wind`` (2 or 3 components, as the plant's velocities), held over a step."""
        if not self.active:
            return None
        for axis, value in zip("xyz" if len(wind) == 3 else "xz", wind):
            require_finite(f"wind_{axis}", value)
        k_Q, k_l, w = self.k_Q, self.k_l, tuple(wind)

        def forces(X_Q, V_Q, X_l, V_l):
            return drag(k_Q, V_Q, w), drag(k_l, V_l, w)

        return forces


def drag(k, v, w):
    """``-k |v - w| (v - w)``, componentwise for 2 or 3 components."""
    rel = [vi - wi for vi, wi in zip(v, w)]
    speed = math.sqrt(sum(r * r for r in rel))
    return tuple(-k * speed * r for r in rel)
