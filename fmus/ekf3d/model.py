"""Extended Kalman filter of both swing angles, driven by the thrust and the attitude.

The spatial plant's cable direction (``fmus/plant3d/model.py``) is
``q = (-cos(theta_l) sin(phi_l), sin(theta_l), -cos(theta_l) cos(phi_l))``.
For a point-mass payload, quad and payload pull on each other only along the
cable, so the cable's tangential acceleration is the quad's, reversed:
``l (q_ddot . e) = -(F . e) / m_Q`` for the tangent directions
``e1 = dq/dtheta_l`` and ``e2 = (dq/dphi_l) / cos(theta_l)`` (``F = u1 b3``, the
thrust along the body z axis ``b3`` of the Z-Y-X Euler angles).  Written out,
a spherical pendulum on a thrust-driven pivot::

    theta_l_ddot = -sin(theta_l) cos(theta_l) phi_l_dot^2 - k u1 (b3 . e1)
    phi_l_ddot   = (2 sin(theta_l) theta_l_dot phi_l_dot - k u1 (b3 . e2)) / cos(theta_l),

``k = 1/(m_Q l)``, ``e1 = (sin(theta_l) sin(phi_l), cos(theta_l), sin(theta_l) cos(phi_l))``,
``e2 = (-cos(phi_l), 0, sin(phi_l))``: the payload mass and gravity drop out
as in the plane, where (``theta_l = 0``, roll and yaw 0) it is the planar
filter's ``phi_l_ddot = -k u1 sin(phi_l - theta)``.  The tests check it
against the spatial plant's own accelerations.

The filter.  State ``(phi_l, theta_l, phi_l_dot, theta_l_dot)``, the two
swing axes of :class:`fmus.swing_kalman.SwingAxesGaussian` as one block (the
Jacobian couples them), each with the planar filter's prior under its own
name (``phi_l_hat_0``, ``P_phi_l_0``..., ``theta_l_hat_0``, ``P_theta_l_0``...).
Over a step the thrust is held and the Euler angles are linear between their
values at both ends; the prediction is one RK4 step, its Jacobian ``F`` by
complex-step differentiation of that step (exact to rounding: four
evaluations of the step in complex arithmetic, no finite-difference error),
``P <- F P F^T + Q`` with the planar filter's white acceleration noise ``q_w``
on each angle (:func:`fmus.swing_kalman.process_noise`, filterpy's
``Q_continuous_white_noise`` per angle).  Then the two measured angles, whose
noises are independent, update one after the other (``H = e_i``, variance
``r_v`` each; for a diagonal R the same as one joint update).  Plain Python
floats and the standard library (cmath), as every FMU's run time.
"""
import cmath
import math

from .. import swing_kalman
from ..cable import LENGTH_RANGE, MASS_RANGE
from ..checks import ModelInputError, Parameter, check_parameters, require_finite

#: The swing axes, in the state's order: (phi_l, theta_l, phi_l_dot, theta_l_dot).
SWING_AXES = (("phi_l", "longitudinal swing"), ("theta_l", "lateral swing"))

#: The filter's parameters, declared once for the model and its FMU: the
#: planar filter's names, each axis's prior under its own angle's name.
PARAMETERS = (
    Parameter("m_Q", 1.0, "kg", "quadcopter mass of the filter model", "> 0", range=MASS_RANGE),
    Parameter("l", 0.75, "m", "cable length of the filter model (a point-mass payload)", "> 0", range=LENGTH_RANGE),
    Parameter("q_w", 3e-4, "rad2/s3",
              "spectral density of the process noise on each swing acceleration (rad^2/s^4 per Hz)", ">= 0"),
    swing_kalman.R_V._replace(description="variance of each swing-angle measurement's noise"),
) + sum((swing_kalman.axis_parameters(angle, swing) for angle, swing in SWING_AXES), ())
INPUT_NAMES = ("phi_l_meas", "theta_l_meas", "u1", "phi", "theta", "psi")


def thrust_axis(phi, theta, psi):
    """The body z axis ``b3`` of the Z-Y-X Euler angles."""
    sf, cf, st, ct, ss, cs = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), math.sin(psi), math.cos(psi)
    return cs * st * cf + ss * sf, ss * st * cf - cs * sf, ct * cf


def swing_accelerations(x, ku, b3, lib=math):
    """``(phi_l_ddot, theta_l_ddot)`` at ``x = (phi_l, theta_l, phi_l_dot,
    theta_l_dot)``, ``ku = u1/(m_Q l)``; ``lib`` = cmath for complex ``x``."""
    p, t, pd, td = x
    sp, cp, st, ct = lib.sin(p), lib.cos(p), lib.sin(t), lib.cos(t)
    bx, by, bz = b3
    tdd = -st * ct * pd * pd - ku * (bx * st * sp + by * ct + bz * st * cp)
    pdd = (2.0 * st * td * pd - ku * (bz * sp - bx * cp)) / ct
    return pdd, tdd


def rk4_step(x, ku, b3_stages, dt, lib=math):
    """One RK4 step of ``(phi_l, theta_l, phi_l_dot, theta_l_dot)``; ``b3_stages``
    = the thrust axis at the step's start, middle and end."""
    b_a, b_m, b_b = b3_stages
    h2 = 0.5 * dt
    p, t, pd, td = x
    a1 = swing_accelerations(x, ku, b_a, lib)
    x2 = (p + h2 * pd, t + h2 * td, pd + h2 * a1[0], td + h2 * a1[1])
    a2 = swing_accelerations(x2, ku, b_m, lib)
    x3 = (p + h2 * x2[2], t + h2 * x2[3], pd + h2 * a2[0], td + h2 * a2[1])
    a3 = swing_accelerations(x3, ku, b_m, lib)
    x4 = (p + dt * x3[2], t + dt * x3[3], pd + dt * a3[0], td + dt * a3[1])
    a4 = swing_accelerations(x4, ku, b_b, lib)
    h6 = dt / 6.0
    return (p + h6 * (pd + 2.0 * (x2[2] + x3[2]) + x4[2]),
            t + h6 * (td + 2.0 * (x2[3] + x3[3]) + x4[3]),
            pd + h6 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0]),
            td + h6 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1]))


#: complex-step size: the derivative is Im f(x + i h e_j) / h, exact to rounding for any tiny h
_H = 1e-30


def step_and_jacobian(x, ku, b3_stages, dt):
    """The RK4 step and its Jacobian ``F[i][j] = d x_new[i] / d x[j]`` (complex step)."""
    x_new = rk4_step(x, ku, b3_stages, dt)
    columns = []
    for j in range(4):
        xc = [complex(v) for v in x]
        xc[j] += 1j * _H
        columns.append([v.imag / _H for v in rk4_step(xc, ku, b3_stages, dt, cmath)])
    return x_new, [[columns[j][i] for j in range(4)] for i in range(4)]


class CableAngleEKF3D(swing_kalman.SwingAxesGaussian):
    """Both swing angles and rates: :meth:`start` once, then :meth:`advance`."""
    AXES = tuple(angle for angle, _ in SWING_AXES)

    def __init__(self, **parameters):
        p = check_parameters(PARAMETERS, parameters, "filter parameter")
        super().__init__(p)
        self.k = 1.0 / (p["m_Q"] * p["l"])
        self.attitude = None
        self.u1 = 0.0

    def predict(self, dt, u1, attitude):
        """Propagate over ``dt`` with ``u1`` held and the Euler angles going
        linearly from the last ones to ``attitude``."""
        a = self.attitude
        mid = tuple(0.5 * (u + v) for u, v in zip(a, attitude))
        stages = (thrust_axis(*a), thrust_axis(*mid), thrust_axis(*attitude))
        x_new, F = step_and_jacobian(tuple(self.x), self.k * u1, stages, dt)
        self.x = list(x_new)
        self.propagate_covariance(F, self.process_noise(dt))
        self.attitude, self.u1 = tuple(attitude), u1

    def update(self, phi_l_meas, theta_l_meas):
        """The two angle measurements, one after the other (``H = e_0``, then ``e_1``)."""
        self.sequential_update((phi_l_meas, theta_l_meas))

    def _check(self, values):
        for name, value in zip(INPUT_NAMES, values):
            require_finite(name, value)

    def start(self, t, phi_l_meas, theta_l_meas, u1, phi, theta, psi):
        """First measurement update, at the start time."""
        self._check((phi_l_meas, theta_l_meas, u1, phi, theta, psi))
        self.attitude, self.u1 = (phi, theta, psi), u1
        self.update(phi_l_meas, theta_l_meas)

    def advance(self, t, dt, phi_l_meas, theta_l_meas, u1, phi, theta, psi):
        """Predict from ``t`` to ``t + dt`` and update with the measurements there."""
        if self.attitude is None:
            raise ModelInputError("advance() called before start()")
        self._check((phi_l_meas, theta_l_meas, u1, phi, theta, psi))
        require_finite("dt", dt)
        if dt > 0.0:
            self.predict(dt, u1, (phi, theta, psi))
        self.update(phi_l_meas, theta_l_meas)

    @property
    def estimates(self):
        """``(phi_l, phi_l_dot, theta_l, theta_l_dot)`` estimated."""
        x = self.x
        return x[0], x[2], x[1], x[3]

    @property
    def variances(self):
        """Posterior variances of ``(phi_l, phi_l_dot, theta_l, theta_l_dot)``."""
        P = self.P
        return P[0][0], P[2][2], P[1][1], P[3][3]

    @property
    def accelerations(self):
        """``(phi_l_ddot, theta_l_ddot)`` of the model at the estimate and the last inputs."""
        return swing_accelerations(tuple(self.x), self.k * self.u1, thrust_axis(*self.attitude))
