"""One vehicle's controller in the cooperative system (docs/coop.md).

The payload-level allocation (:mod:`fmus.coop_allocation`) gives each vehicle
the force ``mu`` its cable is to apply to the payload, the position ``X_d``
where the quad keeps its cable along ``mu`` (the attachment point plus
``l mu/|mu|``), that point's velocity ``V_d`` and the payload's commanded
acceleration ``a_d``.  The quad then asks for the force

    F = mu + m_Q (a_d + g e_3) - m_Q k_p (X - X_d) - m_Q k_d (V - V_d)

(``mu`` pulls the cable, ``m_Q (a_d + g e_3)`` carries the quad itself along
the payload's motion, the feedback keeps the cable's direction: on a taut
cable ``X - X_d = l (q - q_d)``), as in Lee, Sreenath and Kumar (2013), whose
cable-direction error ``e_q`` is this position error divided by ``l``, and
tracks it with the geometric attitude controller of Lee, Leok and McClamroch
(2010): body z axis along ``F`` (tilt bounded by ``theta_max``), yaw
``psi_d``, ``tau = J (-k_R e_R - k_Omega Omega) + Omega x J Omega``, thrust
``u1 = F . R e_3``; and the rotor thrusts ``f_1 .. f_4`` that give
``(u1, tau)`` through the + configuration of the cooperative plant's rotor
form (:func:`rotor_thrusts`).  Where it departs: no desired angular velocity (the
sampled command is held over the 0.01 s step, and the desired attitude's
rate would be a finite difference of it), and the cable direction's
derivative enters only through ``V_d``.
"""
import math

from ..checks import ModelInputError, Parameter, check_parameters

INPUT_NAMES = ("x_Q", "y_Q", "z_Q", "vx_Q", "vy_Q", "vz_Q", "phi", "theta", "psi", "omega_x", "omega_y", "omega_z",
               "x_d", "y_d", "z_d", "vx_d", "vy_d", "vz_d", "ax_d", "ay_d", "az_d", "mu_x", "mu_y", "mu_z")
OUTPUT_NAMES = ("u1", "tau_x", "tau_y", "tau_z", "f_1", "f_2", "f_3", "f_4")  # CoopVehicleController.outputs

#: The smallest vertical force commanded, in quad weights (see CoopVehicleController.force).
MIN_THRUST = 0.1

PARAMETERS = (
    Parameter("m_Q", 0.25, "kg", "quad mass assumed by the controller", "> 0", range=(0.01, 1000.0)),
    Parameter("I_xx", 0.000601, "kg.m2", "roll inertia assumed by the controller", "> 0", range=(1e-6, 1000.0)),
    Parameter("I_yy", 0.000589, "kg.m2", "pitch inertia assumed by the controller", "> 0", range=(1e-6, 1000.0)),
    Parameter("I_zz", 0.001076, "kg.m2", "yaw inertia assumed by the controller", "> 0", range=(1e-6, 1000.0)),
    Parameter("g", 9.81, "m/s2", "gravitational acceleration", "> 0", range=(0.1, 100.0)),
    Parameter("k_p", 16.0, "1/s2", "position (cable-direction) gain", "> 0"),
    # overdamped (zeta = 1.5): at 8 (zeta = 1) the triangle's torsion and the quads kept a 1.5 Hz limit
    # cycle after case 10's dash
    Parameter("k_d", 12.0, "1/s", "velocity gain", "> 0"),
    # a bandwidth of 40 rad/s, critically damped (k_Omega = 2 sqrt(k_R)): one choice for every N and payload,
    # from the linearised hover of every cooperative case and of N = 1..6, whose every eigenvalue then has
    # Re s <= -0.05 /s (tests/models/test_coop_hover.py); at 12 rad/s the box of case 11 is unstable
    Parameter("k_R", 1600.0, "1/s2", "attitude gain (per unit inertia)", "> 0"),
    Parameter("k_Omega", 80.0, "1/s", "body-rate gain (per unit inertia)", "> 0"),
    Parameter("theta_max", math.radians(40.0), "rad", "bound on the tilt of the commanded force from vertical",
              "> 0", below=0.5 * math.pi),
    Parameter("psi_d", 0.0, "rad", "commanded yaw"),
    # the rotor-thrust outputs' geometry: the cooperative plant's rotor form's (RotorTM's snapdragonfly arm)
    Parameter("L", 0.1075, "m", "arm length assumed for the rotor thrusts", "> 0", range=(1e-3, 100.0)),
    Parameter("k_Q", 0.016, "m", "rotor drag moment per unit thrust assumed for the rotor thrusts", "> 0",
              range=(1e-6, 10.0)),
)


def rotor_thrusts(u1, tau, L, k_Q):
    """The rotor thrusts ``(f_1, f_2, f_3, f_4)`` that give thrust ``u1`` and body torques ``tau``: the
    inverse of the + configuration (rotor 1 on the body's +x arm, 2 on -y, 3 on -x, 4 on +y; rotors 2 and 4
    with drag moment ``+k_Q f_j`` about body z), ``u1 = sum f_j``, ``tau_x = L (f_4 - f_2)``,
    ``tau_y = L (f_3 - f_1)``, ``tau_z = k_Q (-f_1 + f_2 - f_3 + f_4)``.  Not clipped: the plant holds
    the rotors' limits."""
    a, b, c = tau[0] / L, tau[1] / L, tau[2] / k_Q
    return (0.25 * (u1 - c) - 0.5 * b, 0.25 * (u1 + c) - 0.5 * a, 0.25 * (u1 - c) + 0.5 * b,
            0.25 * (u1 + c) + 0.5 * a)


def rotation(phi, theta, psi):
    """``R_z(psi) R_y(theta) R_x(phi)`` as three rows."""
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), \
        math.sin(psi)
    return ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf))


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(a):
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    return (a[0] / n, a[1] / n, a[2] / n)


def desired_rotation(F, psi_d):
    """``R_d`` (three columns) with body z along ``F`` and its x axis in the
    plane of ``(cos psi_d, sin psi_d, 0)`` and ``F`` (Lee et al. 2010)."""
    b3 = _unit(F)
    b2 = _unit(_cross(b3, (math.cos(psi_d), math.sin(psi_d), 0.0)))
    b1 = _cross(b2, b3)
    return b1, b2, b3


def attitude_error(R, Rd_columns):
    """``e_R = 1/2 vee(R_d^T R - R^T R_d)`` (``R`` as rows, ``R_d`` as columns)."""
    # M = R_d^T R: M[i][j] = b_i . (column j of R)
    cols = tuple(tuple(R[k][j] for k in range(3)) for j in range(3))
    M = [[sum(Rd_columns[i][k] * cols[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
    return (0.5 * (M[2][1] - M[1][2]), 0.5 * (M[0][2] - M[2][0]), 0.5 * (M[1][0] - M[0][1]))


class CoopVehicleController:
    """The law of the module docstring; :meth:`control` maps the inputs
    (:data:`INPUT_NAMES`, by name) to ``(u1, tau_x, tau_y, tau_z)``, :meth:`outputs` to those and the
    rotor thrusts ``(f_1, f_2, f_3, f_4)`` (:data:`OUTPUT_NAMES`)."""

    def __init__(self, **parameters):
        p = check_parameters(PARAMETERS, parameters, "controller parameter")
        self.p = p
        self.J = (p["I_xx"], p["I_yy"], p["I_zz"])
        self._tan_max = math.tan(p["theta_max"])

    def force(self, v):
        """The commanded force ``F`` (world frame), its tilt bounded."""
        p = self.p
        m, kp, kd = p["m_Q"], p["k_p"], p["k_d"]
        F = [v["mu_x"] + m * (v["ax_d"] - kp * (v["x_Q"] - v["x_d"]) - kd * (v["vx_Q"] - v["vx_d"])),
             v["mu_y"] + m * (v["ay_d"] - kp * (v["y_Q"] - v["y_d"]) - kd * (v["vy_Q"] - v["vy_d"])),
             v["mu_z"] + m * (v["az_d"] + p["g"] - kp * (v["z_Q"] - v["z_d"]) - kd * (v["vz_Q"] - v["vz_d"]))]
        # a rotor only pushes: at least a tenth of the quad's weight along its
        # axis (the axis is where F points), and the tilt within theta_max,
        # the horizontal direction kept
        F[2] = max(F[2], MIN_THRUST * m * p["g"])
        horizontal = math.hypot(F[0], F[1])
        if horizontal > self._tan_max * F[2]:
            k = self._tan_max * F[2] / horizontal
            F[0], F[1] = k * F[0], k * F[1]
        return F

    def control(self, v):
        for name in INPUT_NAMES:
            if not math.isfinite(v[name]):
                raise ModelInputError(f"input {name} must be finite, got {v[name]!r}")
        F = self.force(v)
        R = rotation(v["phi"], v["theta"], v["psi"])
        Rd = desired_rotation(F, self.p["psi_d"])
        eR = attitude_error(R, Rd)
        W = (v["omega_x"], v["omega_y"], v["omega_z"])
        J, kR, kW = self.J, self.p["k_R"], self.p["k_Omega"]
        JW = (J[0] * W[0], J[1] * W[1], J[2] * W[2])
        gyro = _cross(W, JW)
        tau = tuple(J[i] * (-kR * eR[i] - kW * W[i]) + gyro[i] for i in range(3))
        u1 = max(F[0] * R[0][2] + F[1] * R[1][2] + F[2] * R[2][2], 0.0)
        return (u1,) + tau

    def outputs(self, v):
        """:meth:`control`'s ``(u1, tau_x, tau_y, tau_z)`` and the rotor thrusts ``(f_1, f_2, f_3, f_4)`` of them."""
        u1, *tau = self.control(v)
        return (u1, *tau) + rotor_thrusts(u1, tau, self.p["L"], self.p["k_Q"])
