"""Planar quadcopter with a cable-suspended payload (the seed paper's Sec. III).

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

from ..checks import ModelInputError, require_finite, require_nonnegative, require_positive
from ..sensors import CableAngleSensor  # noqa: F401  (the plant's sensor, shared with the 3D plant)

STATE_NAMES = ("x_Q", "z_Q", "phi_l", "theta", "vx_Q", "vz_Q", "phi_l_dot", "omega_y")

#: Default parameters: the paper's masses, length and gravity; the paper gives
#: no inertia, so I_yy is our choice and the payload is a point mass.
DEFAULTS = dict(m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_yy=0.02, I_l=0.0)

#: Classical RK4 substeps per communication step.  With two substeps the
#: open-loop error against a 1e-12 DOP853 reference over 2 s of 0.01 s steps
#: was 2.2e-7 for the paper's parameters but 3.2e-6 for a 0.31 m cable at
#: 1.26 x hover thrust (the error grows with the swing frequency); three keep
#: both inside the 1e-6 budget (tests/test_plant_model.py measures it).
SUBSTEPS = 3


class PlanarPlant:
    """The planar quad-payload dynamics, with a fixed-step integrator.

    scipy's ``solve_ivp`` is not used inside the step: each call costs tens of
    microseconds of setup for an 8-state system stepped 10,000 times, and
    importing scipy at FMU run time is what makes native FMI hosts crash at
    exit (issue 5).  Accuracy is checked against ``solve_ivp`` in the tests.
    """

    def __init__(self, m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_yy=0.02, I_l=0.0):
        require_positive("m_Q", m_Q)
        require_nonnegative("m_l", m_l)
        require_positive("l", l)
        require_positive("g", g)
        require_positive("I_yy", I_yy)
        require_nonnegative("I_l", I_l)
        if m_l == 0.0 and I_l == 0.0:
            # The swing coordinate would carry no inertia at all.
            raise ModelInputError("m_l and I_l are both 0: the payload has no inertia")
        self.m_Q, self.m_l, self.l, self.g, self.I_yy, self.I_l = m_Q, m_l, l, g, I_yy, I_l
        self.M = m_Q + m_l
        self.J = m_l * l * l + I_l
        self.mll = m_l * l
        self._phi_gain = -self.mll / (self.M * self.J - self.mll * self.mll)

    # -- dynamics -----------------------------------------------------------
    def accelerations(self, phi, theta, phi_dot, u1, tau_y):
        """Return ``(x_ddot, z_ddot, phi_ddot, theta_ddot)``."""
        s, c = math.sin(phi), math.cos(phi)
        phi_ddot = self._phi_gain * u1 * math.sin(phi - theta)
        mll, M = self.mll, self.M
        pd2 = phi_dot * phi_dot
        x_ddot = (u1 * math.sin(theta) - mll * s * pd2 + mll * c * phi_ddot) / M
        z_ddot = (u1 * math.cos(theta) - M * self.g - mll * c * pd2 - mll * s * phi_ddot) / M
        return x_ddot, z_ddot, phi_ddot, tau_y / self.I_yy

    def derivatives(self, state, u1, tau_y):
        _, _, phi, theta, vx, vz, phi_dot, omega = state
        ax, az, aphi, atheta = self.accelerations(phi, theta, phi_dot, u1, tau_y)
        return (vx, vz, phi_dot, omega, ax, az, aphi, atheta)

    def cable_tension(self, state, u1, tau_y):
        """Axial force in the cable (N); zero or less means the model's
        taut-cable assumption no longer holds.

        From the payload's equation along the cable,
        ``T = m_l (x_ddot sin(phi) + (z_ddot + g) cos(phi) + l phi_dot^2)``.
        """
        phi, phi_dot = state[2], state[6]
        ax, az, _, _ = self.accelerations(phi, state[3], phi_dot, u1, tau_y)
        return self.m_l * (ax * math.sin(phi) + (az + self.g) * math.cos(phi) + self.l * phi_dot * phi_dot)

    def step(self, state, u1, tau_y, dt, substeps=SUBSTEPS):
        """Advance ``state`` by ``dt`` with inputs held; classical RK4.

        Returns the new state and the smallest cable tension seen at the
        substep boundaries (so a slack episode inside a step is not missed).
        """
        h = dt / substeps
        h2 = 0.5 * h
        h6 = h / 6.0
        acc = self.accelerations
        x, z, phi, th, vx, vz, pd, om = state
        at = tau_y / self.I_yy  # constant over the step
        m_l, g, l = self.m_l, self.g, self.l
        t_min = math.inf
        for _ in range(substeps):
            a1x, a1z, a1p, _ = acc(phi, th, pd, u1, tau_y)
            tension = m_l * (a1x * math.sin(phi) + (a1z + g) * math.cos(phi) + l * pd * pd)
            if tension < t_min:
                t_min = tension
            # stage 2
            p2, t2, pd2, om2 = phi + h2 * pd, th + h2 * om, pd + h2 * a1p, om + h2 * at
            a2x, a2z, a2p, _ = acc(p2, t2, pd2, u1, tau_y)
            vx2, vz2 = vx + h2 * a1x, vz + h2 * a1z
            # stage 3
            p3, t3, pd3, om3 = phi + h2 * pd2, th + h2 * om2, pd + h2 * a2p, om + h2 * at
            a3x, a3z, a3p, _ = acc(p3, t3, pd3, u1, tau_y)
            vx3, vz3 = vx + h2 * a2x, vz + h2 * a2z
            # stage 4
            p4, t4, pd4, om4 = phi + h * pd3, th + h * om3, pd + h * a3p, om + h * at
            a4x, a4z, a4p, _ = acc(p4, t4, pd4, u1, tau_y)
            vx4, vz4 = vx + h * a3x, vz + h * a3z
            x += h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4)
            z += h6 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4)
            phi += h6 * (pd + 2.0 * pd2 + 2.0 * pd3 + pd4)
            th += h6 * (om + 2.0 * om2 + 2.0 * om3 + om4)
            vx += h6 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
            vz += h6 * (a1z + 2.0 * a2z + 2.0 * a3z + a4z)
            pd += h6 * (a1p + 2.0 * a2p + 2.0 * a3p + a4p)
            om += h * at
        new_state = (x, z, phi, th, vx, vz, pd, om)
        # kept for the FMU, which reports the tension at the communication point
        end_tension = self.end_tension = self.cable_tension(new_state, u1, tau_y)
        return new_state, min(t_min, end_tension)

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

    def hover_thrust(self):
        return self.M * self.g


def check_state(state):
    for name, value in zip(STATE_NAMES, state):
        require_finite(name, value)

