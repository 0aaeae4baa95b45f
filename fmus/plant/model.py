"""Planar quadcopter with a cable-suspended payload (the paper's Sec. III).

Generalized coordinates ``q = (x_Q, z_Q, phi_l, theta)``; z points up, gravity
along -z.  The payload hangs at ``x_l = x_Q - l sin(phi_l)``,
``z_l = z_Q - l cos(phi_l)`` (paper eq. 2 with theta_l = 0).  Thrust ``u1`` acts
along the body axis, ``F = u1 (sin theta, cos theta)`` (eq. 13), and
``I_yy theta_ddot = tau_y`` (eq. 12).

Equations of motion, derived from the Lagrangian (see ``tests/test_plant_model``
for the independent symbolic derivation they are checked against), with
``M = m_Q + m_l`` and ``J = m_l l^2 + I_l``::

    M x_ddot - m_l l cos(phi) phi_ddot = u1 sin(theta) - m_l l sin(phi) phi_dot^2
    M z_ddot + m_l l sin(phi) phi_ddot = u1 cos(theta) - M g - m_l l cos(phi) phi_dot^2
    -m_l l cos(phi) x_ddot + m_l l sin(phi) z_ddot + J phi_ddot = -m_l g l sin(phi)

The paper's eqs. (9) and (10) have the sign of the ``phi_ddot`` terms swapped
with respect to its own eq. (2); the equations above are the consistent ones and
reproduce its eqs. (11), (16), (24) and (25).  Eliminating ``x_ddot`` and
``z_ddot`` gives the closed form used here::

    phi_ddot = -m_l l u1 sin(phi - theta) / (M J - (m_l l)^2)

which for ``I_l = 0`` is the paper's eq. (16), ``-u1 sin(phi - theta)/(m_Q l)``.

The state vector is ``(x_Q, z_Q, phi_l, theta, vx_Q, vz_Q, phi_l_dot, omega_y)``.
"""
import math
from math import cos, sin

from .. import cable
from ..cable import CABLE_PARAMETERS, I_L_PARAMETER, INERTIA_RANGE, MASS_PARAMETERS, TAUT, unwrap
from ..checks import Parameter, defaults, require_finite
from ..integration import Dynamics, derivative_function, fused_step_function, fused_substep_function

STATE_NAMES = ("x_Q", "z_Q", "phi_l", "theta", "vx_Q", "vz_Q", "phi_l_dot", "omega_y")
#: The slack phase's state: the quad's coordinates and the payload's own position, then their rates.
SLACK_NAMES = ("x_Q", "z_Q", "theta", "x_l", "z_l", "vx_Q", "vz_Q", "omega_y", "vx_l", "vz_l")

#: The plant's parameters, declared once for the model and its FMU: the
#: paper's masses, length and gravity; the paper gives no inertia, so I_yy is
#: our choice and the payload is a point mass.
PARAMETERS = MASS_PARAMETERS + (
    Parameter("I_yy", 0.02, "kg.m2", "quad pitch inertia (not in the paper)", "> 0", range=INERTIA_RANGE), I_L_PARAMETER)
DEFAULTS = defaults(PARAMETERS)

#: Classical RK4 substeps per communication step.  With two substeps the
#: open-loop error against a 1e-12 DOP853 reference over 2 s of 0.01 s steps
#: was 2.2e-7 for the paper's parameters but 3.2e-6 for a 0.31 m cable at
#: 1.26 x hover thrust (the error grows with the swing frequency); three keep
#: both inside the 1e-6 budget (tests/test_plant_model.py measures it).
SUBSTEPS = 3


class PlanarSystem:
    """The planar dynamics with the inputs and external forces held over a
    step: what :class:`fmus.cable.Motion` integrates.

    ``forces(X_Q, V_Q, X_l, V_l) -> ((F_Qx, F_Qz), (F_lx, F_lz))``, if given,
    are Cartesian forces on the quad and on the payload (drag, wind), evaluated
    at every RK4 stage.  Taut, they enter as generalized forces ``Q = J^T F``
    (``J`` the Jacobian of the two positions in ``q``); slack, directly.
    Without them the arithmetic is exactly the unforced model's."""

    #: the taut state whose derivative is constant over a step: omega_y (tau_y / I_yy)
    constant_rates = (7,)

    def __init__(self, plant, u1, tau_y, forces=None, phi_ref=0.0):
        self.plant, self.u1, self.tau_y, self.forces, self.phi_ref = plant, u1, tau_y, forces, phi_ref
        self.m_Q, self.m_l, self.l = plant.m_Q, plant.m_l, plant.l
        self.at = tau_y / plant.I_yy  # constant over the step
        self._k = (plant._phi_gain * u1, u1, plant.mll, plant.M, plant.M * plant.g)
        if forces is not None:
            self.taut_f, self.tension, self.slack_f = self._taut_forced, self._tension_forced, self._slack_forced
            self.taut_substep = self.taut_step = None

    # -- taut -----------------------------------------------------------------
    #: the taut derivative (generated from TAUT_DYNAMICS: see below the class), a
    #: whole RK4 substep with its tension, and a whole step of substeps (both None
    #: with external forces)
    taut_f = taut_substep = taut_step = None

    def tension(self, y, dy):
        """``T = m_l (x_ddot sin(phi) + (z_ddot + g) cos(phi) + l phi_dot^2)``,
        from the payload's equation along the cable."""
        phi, pd = y[2], y[6]
        p = self.plant
        return p.m_l * (dy[4] * math.sin(phi) + (dy[5] + p.g) * math.cos(phi) + p.l * pd * pd)

    def _forces_taut(self, y):
        x, z, phi, _, vx, vz, pd, _ = y
        l = self.l
        s, c = math.sin(phi), math.cos(phi)
        return s, c, self.forces((x, z), (vx, vz), (x - l * s, z - l * c), (vx - l * c * pd, vz + l * s * pd))

    def _taut_forced(self, y):
        th, vx, vz, pd, om = y[3], y[4], y[5], y[6], y[7]
        p, u1 = self.plant, self.u1
        s, c, ((FQx, FQz), (Flx, Flz)) = self._forces_taut(y)
        Fx = u1 * math.sin(th) + FQx + Flx
        Fz = u1 * math.cos(th) + FQz + Flz
        mll, M = p.mll, p.M
        # Eliminating x_ddot, z_ddot from the three equations with Q = J^T F
        # (Q_phi = l (sin(phi) F_lz - cos(phi) F_lx)); gravity cancels.
        phi_ddot = (M * p.l * (s * Flz - c * Flx) + mll * (c * Fx - s * Fz)) / (M * p.J - mll * mll)
        pd2 = pd * pd
        x_ddot = (Fx - mll * s * pd2 + mll * c * phi_ddot) / M
        z_ddot = (Fz - M * p.g - mll * c * pd2 - mll * s * phi_ddot) / M
        return (vx, vz, pd, om, x_ddot, z_ddot, phi_ddot, self.at)

    def _tension_forced(self, y, dy):
        s, c, (_, (Flx, Flz)) = self._forces_taut(y)
        p, pd = self.plant, y[6]
        return p.m_l * (dy[4] * s + (dy[5] + p.g) * c + p.l * pd * pd) - (Flx * s + Flz * c)

    # -- slack ----------------------------------------------------------------
    def slack_f(self, z):
        th = z[2]
        p, u1 = self.plant, self.u1
        return (z[5], z[6], z[7], z[8], z[9],
                u1 * math.sin(th) / p.m_Q, u1 * math.cos(th) / p.m_Q - p.g, self.at, 0.0, -p.g)

    def _slack_forced(self, z):
        th = z[2]
        p, u1 = self.plant, self.u1
        (FQx, FQz), (Flx, Flz) = self.forces((z[0], z[1]), (z[5], z[6]), (z[3], z[4]), (z[8], z[9]))
        return (z[5], z[6], z[7], z[8], z[9], (u1 * math.sin(th) + FQx) / p.m_Q,
                (u1 * math.cos(th) + FQz) / p.m_Q - p.g, self.at, Flx / p.m_l, Flz / p.m_l - p.g)

    # -- the events' conversions ---------------------------------------------------
    def to_slack(self, y):
        x, z, phi, th, vx, vz, pd, om = y
        l = self.l
        s, c = math.sin(phi), math.cos(phi)
        self.phi_ref = phi
        return (x, z, th, x - l * s, z - l * c, vx, vz, om, vx - l * c * pd, vz + l * s * pd)

    def to_taut(self, z):
        phi, phi_dot, _ = self.plant.swing(z, self.phi_ref)
        return (z[0], z[1], phi, z[2], z[5], z[6], phi_dot, z[7])

    @staticmethod
    def split(z):
        return (z[0], z[1]), (z[5], z[6]), (z[3], z[4]), (z[8], z[9])

    @staticmethod
    def join(z, V_Q, V_l):
        return tuple(z[:5]) + (V_Q[0], V_Q[1], z[7], V_l[0], V_l[1])


#: The unforced taut dynamics, written once: ``phi_ddot`` in closed form
#: (module docstring), then ``x_ddot`` and ``z_ddot`` from the first two
#: equations; ``gain = -m_l l / (M J - (m_l l)^2) u1``, ``at = tau_y / I_yy``.
TAUT_DYNAMICS = Dynamics(
    state=("x", "z", "phi", "th", "vx", "vz", "pd", "om"),
    constants=("gain", "u1", "mll", "M", "Mg", "at"),
    lines=("s, c = sin(phi), cos(phi)",
           "phi_ddot = gain * sin(phi - th)",
           "pd2 = pd * pd",
           "x_ddot = (u1 * sin(th) - mll * s * pd2 + mll * c * phi_ddot) / M",
           "z_ddot = (u1 * cos(th) - Mg - mll * c * pd2 - mll * s * phi_ddot) / M"),
    derivative=("vx", "vz", "pd", "om", "x_ddot", "z_ddot", "phi_ddot", "at"))
_PRELUDE = ("gain, u1, mll, M, Mg = self._k", "at = self.at")
PlanarSystem.taut_f = derivative_function(TAUT_DYNAMICS, _PRELUDE, {"sin": sin, "cos": cos})
# The substep's tension is PlanarSystem.tension at its end, from the same sin and cos of phi.
_TENSION = (_PRELUDE + ("p = self.plant", "m_l, g, l = p.m_l, p.g, p.l"),
            "m_l * (x_ddot * s + (z_ddot + g) * c + l * pd * pd)", {"sin": sin, "cos": cos})
PlanarSystem.taut_substep = fused_substep_function(TAUT_DYNAMICS, PlanarSystem.constant_rates, *_TENSION)
PlanarSystem.taut_step = fused_step_function(TAUT_DYNAMICS, PlanarSystem.constant_rates, *_TENSION)


class PlanarPlant(cable.CablePlantModel):
    """The planar quad-payload dynamics, with a fixed-step integrator.

    scipy's ``solve_ivp`` is not used inside the step: each call costs tens of
    microseconds of setup for an 8-state system stepped 10,000 times, and
    importing scipy at FMU run time is what makes native FMI hosts crash at
    exit.  Accuracy is checked against ``solve_ivp`` in the tests.
    """

    def __init__(self, **parameters):
        p = self._checked(PARAMETERS + CABLE_PARAMETERS, parameters)
        m_Q, m_l, l = self.m_Q, self.m_l, self.l = p["m_Q"], p["m_l"], p["l"]
        self.g, self.I_yy, self.I_l = p["g"], p["I_yy"], p["I_l"]
        self.M = m_Q + m_l
        self.J = m_l * l * l + self.I_l
        self.mll = m_l * l
        self._phi_gain = -self.mll / (self.M * self.J - self.mll * self.mll)

    def system(self, u1, tau_y, forces=None, phi_ref=0.0):
        return PlanarSystem(self, u1, tau_y, forces, phi_ref)

    # -- dynamics (taut) --------------------------------------------------------
    def accelerations(self, phi, theta, phi_dot, u1, tau_y):
        """Return ``(x_ddot, z_ddot, phi_ddot, theta_ddot)``."""
        d = self.system(u1, tau_y).taut_f((0.0, 0.0, phi, theta, 0.0, 0.0, phi_dot, 0.0))
        return d[4], d[5], d[6], d[7]

    def step(self, state, u1, tau_y, dt, substeps=SUBSTEPS, forces=None):
        """Advance a taut ``state`` by ``dt`` with inputs held (the rigid rod).

        Returns the new state and the smallest cable tension seen at the
        substep boundaries (so a slack episode inside a step is not missed).
        """
        sys = self.system(u1, tau_y, forces)
        new_state, t_min, _ = cable.integrate(sys.taut_f, sys.tension, state, dt, substeps, sys.constant_rates)
        return new_state, t_min

    # -- the hybrid cable ------------------------------------------------------
    def swing(self, z, phi_ref):
        """``(phi_l, phi_l_dot, distance)`` of a slack state, geometrically
        from the positions: ``phi_l = atan2(x_Q - x_l, z_Q - z_l)`` (the branch
        nearest ``phi_ref``), its rate, and ``|X_Q - X_l|``."""
        rx, rz = z[0] - z[3], z[1] - z[4]
        wx, wz = z[5] - z[8], z[6] - z[9]
        d2 = rx * rx + rz * rz
        return unwrap(math.atan2(rx, rz), phi_ref), (wx * rz - wz * rx) / d2, math.sqrt(d2)

    def outputs(self, motion, phi_ref):
        """The taut state's 8 values (swing geometric when slack), then
        ``(x_l, z_l, vx_l, vz_l, distance)``."""
        y = motion.y
        if motion.mode == TAUT:
            x, z, phi, _, vx, vz, pd, _ = y
            s, c = math.sin(phi), math.cos(phi)
            l = self.l
            return tuple(y), (x - l * s, z - l * c, vx - l * c * pd, vz + l * s * pd, l)
        phi, pd, d = self.swing(y, phi_ref)
        return (y[0], y[1], phi, y[2], y[5], y[6], pd, y[7]), (y[3], y[4], y[8], y[9], d)

    # -- diagnostics ----------------------------------------------------------
    def payload_position(self, state):
        x, z, phi = state[0], state[1], state[2]
        return x - self.l * math.sin(phi), z - self.l * math.cos(phi)

    def energy(self, state):
        """Total mechanical energy (J), potential energy zero at z = 0."""
        x, z, phi, th, vx, vz, pd, om = state
        vxl = vx - self.l * math.cos(phi) * pd
        vzl = vz + self.l * math.sin(phi) * pd
        kinetic = 0.5 * (self.m_Q * (vx * vx + vz * vz) + self.m_l * (vxl * vxl + vzl * vzl)
                         + self.I_l * pd * pd + self.I_yy * om * om)
        potential = self.m_Q * self.g * z + self.m_l * self.g * (z - self.l * math.cos(phi))
        return kinetic + potential

    def power(self, state, u1, tau_y):
        """Power delivered by thrust and pitch torque (W)."""
        th, vx, vz, om = state[3], state[4], state[5], state[7]
        return u1 * (math.sin(th) * vx + math.cos(th) * vz) + tau_y * om

    def energy_slack(self, z):
        """Total mechanical energy (J) of a slack state."""
        x, zq, th, xl, zl, vx, vz, om, vxl, vzl = z
        return (0.5 * (self.m_Q * (vx * vx + vz * vz) + self.m_l * (vxl * vxl + vzl * vzl) + self.I_yy * om * om)
                + self.g * (self.m_Q * zq + self.m_l * zl))


def check_state(state):
    for name, value in zip(STATE_NAMES, state):
        require_finite(name, value)

