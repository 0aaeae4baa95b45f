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

#: Where the drag model is valid (the plant READMEs, "Valid ranges"): a drag
#: area up to 10 m^2 (a 3.5 m parachute's C_d A; a quad's is some 0.03 m^2)
#: and an air density up to 100 kg/m^3 (Venus's surface atmosphere is 65;
#: Earth's air is about 1.2).
DRAG_AREA_RANGE, DENSITY_RANGE = (0.0, 10.0), (0.0, 100.0)

#: The air's parameters, declared once for both plants and their FMUs.
AIR_PARAMETERS = (
    Parameter("cd_area_Q", 0.0, "m2", "drag area C_d A of the quad (0: no drag, the paper's model)", ">= 0",
              range=DRAG_AREA_RANGE),
    Parameter("cd_area_l", 0.0, "m2", "drag area C_d A of the payload (0: no drag, the paper's model)", ">= 0",
              range=DRAG_AREA_RANGE),
    Parameter("rho_air", 1.225, "kg/m3", "air density", ">= 0", range=DENSITY_RANGE),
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
        k_Q, k_l = self.k_Q, self.k_l
        sqrt = math.sqrt
        # written out per dimension: the plants call this at every RK4 stage
        if len(wind) == 2:
            w_x, w_z = wind

            def forces(X_Q, V_Q, X_l, V_l):
                qx, qz, lx, lz = V_Q[0] - w_x, V_Q[1] - w_z, V_l[0] - w_x, V_l[1] - w_z
                c_Q, c_l = k_Q * sqrt(qx * qx + qz * qz), k_l * sqrt(lx * lx + lz * lz)
                return (-c_Q * qx, -c_Q * qz), (-c_l * lx, -c_l * lz)
        else:
            w_x, w_y, w_z = wind

            def forces(X_Q, V_Q, X_l, V_l):
                qx, qy, qz = V_Q[0] - w_x, V_Q[1] - w_y, V_Q[2] - w_z
                lx, ly, lz = V_l[0] - w_x, V_l[1] - w_y, V_l[2] - w_z
                c_Q, c_l = k_Q * sqrt(qx * qx + qy * qy + qz * qz), k_l * sqrt(lx * lx + ly * ly + lz * lz)
                return (-c_Q * qx, -c_Q * qy, -c_Q * qz), (-c_l * lx, -c_l * ly, -c_l * lz)

        return forces
