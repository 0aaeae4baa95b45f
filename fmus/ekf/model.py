"""Extended Kalman filter (EKF) of the payload swing, driven by the thrust and the pitch.

The swing model.  In the plant's coordinates (``fmus/plant/model.py``: z up,
``x_l = x_Q - l sin(phi_l)``, ``z_l = z_Q - l cos(phi_l)``, thrust ``u1``
along the body axis ``(sin theta, cos theta)``), eliminating the quad's
accelerations from the three Euler-Lagrange equations of ``x_Q``, ``z_Q`` and
``phi_l`` leaves the swing alone::

    phi_l_ddot = -k u1 sin(phi_l - theta),   k = m_l l / (M J - (m_l l)^2),

with ``M = m_Q + m_l`` and ``J = m_l l^2 + I_l``.  For a point-mass payload
(``I_l = 0``) ``M J - (m_l l)^2 = m_Q m_l l^2``, so ``k = 1/(m_Q l)`` and
``m_Q l phi_l_ddot = -u1 sin(phi_l - theta)``: the payload mass drops out, and
gravity too (the pivot falls with the payload; only the thrust, which the
controller commands, swings the cable relative to the quad).  The paper's
pendulum ``-(g/l) phi_l`` is the special case of hover (``u1 = M g``,
``theta = 0``, ``m_l << m_Q``...) that the CDKF must cover with a large
process noise; this filter knows ``u1`` and ``theta`` instead.  The tests
check ``k`` against an independent sympy derivation and against the plant.

The filter.  State ``x = (phi_l, phi_l_dot)``.  Over a step ``dt`` the thrust
is the command the plant held over it, and the pitch is interpolated linearly
between its values at both ends (the filter keeps the last one).  The
prediction is one classical RK4 step of the swing equation, ``x- = f(x)``,
with ``F = df/dx`` computed exactly alongside it (forward-mode through the
four stages), ``P- = F P F^T + Q``; then the update with ``phi_l_meas``
(``H = [1, 0]``, Joseph form, as filterpy's ``ExtendedKalmanFilter``).  The
process noise is a white swing acceleration of spectral density ``q_w``
(rad^2/s^4 per Hz), discretized as ``Q = q_w [[dt^3/3, dt^2/2], [dt^2/2, dt]]``
(filterpy's ``Q_continuous_white_noise``); it covers what the model does not
know: a plant whose cable length or payload inertia differ from the
filter's (README: the tuning).

With ``q_kappa > 0`` the gain is ``k = kappa k_model`` and ``kappa`` a third
state (a random walk), for a plant whose cable differs from the model's
(README: estimating the swing gain); ``q_kappa = 0`` is the 2-state filter.

Everything is plain Python floats: numpy on 2x2 arrays costs ~30 us a step,
this ~4 us (benchmarks/bench_ekf.py).
"""
import math

from .. import swing_kalman
from ..swing_kalman import process_noise  # shared with the spatial EKF
from ..cable import INERTIA_RANGE, LENGTH_RANGE, MASS_RANGE, PAYLOAD_RANGE
from ..checks import ModelInputError, Parameter, check_parameters, require_finite

#: The filter's parameters, declared once for the model and its FMU.
PARAMETERS = (
    Parameter("m_Q", 1.0, "kg", "quadcopter mass of the filter model", "> 0", range=MASS_RANGE),
    Parameter("m_l", 0.5, "kg", "payload mass of the filter model (drops out for a point mass, I_l = 0)", ">= 0", range=PAYLOAD_RANGE),
    Parameter("l", 0.75, "m", "cable length of the filter model", "> 0", range=LENGTH_RANGE),
    Parameter("I_l", 0.0, "kg.m2", "payload inertia about its centre of the filter model", ">= 0", range=(0.0, INERTIA_RANGE[1])),
    Parameter("q_w", 3e-4, "rad2/s3",
              "spectral density of the process noise on the swing acceleration (rad^2/s^4 per Hz)", ">= 0"),
    Parameter("q_kappa", 0.0, "1/s", "0: the model's swing gain k is known; > 0: k = kappa k_model with kappa "
              "estimated as a third state, a random walk of this spectral density (prior 1 +- 0.5)", ">= 0"),
) + swing_kalman.PARAMETERS

#: Prior variance of kappa when it is estimated: the cable length known to about +-50 %.
KAPPA_PRIOR_VARIANCE = 0.25


def swing_gain(m_Q, m_l, l, I_l):
    """``k`` in ``phi_l_ddot = -k u1 sin(phi_l - theta)``."""
    mll = m_l * l
    return mll / ((m_Q + m_l) * (m_l * l * l + I_l) - mll * mll)


def rk4_step(k, x0, x1, u1, theta_a, theta_b, dt, with_k=False):
    """One RK4 step of the swing equation and its Jacobian.

    ``theta`` goes linearly from ``theta_a`` to ``theta_b`` over the step.
    Returns ``(phi, phi_dot, F00, F01, F10, F11)``, and with ``with_k`` also
    ``(d phi / d k, d phi_dot / d k)`` (forward mode through the stages).
    """
    h2 = 0.5 * dt
    ku = k * u1
    tm = 0.5 * (theta_a + theta_b)
    # Stage 1: x; d(stage state)/dx = I.
    s = x0 - theta_a
    sn1 = math.sin(s)
    a1 = -ku * sn1
    c1 = -ku * math.cos(s)  # d a / d phi at the stage
    # k1 = (x1, a1); dk1/dx = [[0, 1], [c1, 0]]
    # Stage 2: x + h2 k1
    p2 = x0 + h2 * x1
    v2 = x1 + h2 * a1
    s = p2 - tm
    sn2 = math.sin(s)
    a2 = -ku * sn2
    c2 = -ku * math.cos(s)
    # d(p2, v2)/dx = [[1, h2], [h2 c1, 1]]
    # dk2/dx = [[h2 c1, 1], [c2, c2 h2]]
    # Stage 3: x + h2 k2
    p3 = x0 + h2 * v2
    v3 = x1 + h2 * a2
    s = p3 - tm
    sn3 = math.sin(s)
    a3 = -ku * sn3
    c3 = -ku * math.cos(s)
    # d p3/dx = (1 + h2^2 c1, h2);  d v3/dx = (h2 c2, 1 + h2^2 c2)
    dp3_0 = 1.0 + h2 * h2 * c1
    dv3_0 = h2 * c2
    dv3_1 = 1.0 + h2 * h2 * c2
    # dk3/dx = [[dv3_0, dv3_1], [c3 dp3_0, c3 h2]]
    # Stage 4: x + dt k3
    p4 = x0 + dt * v3
    v4 = x1 + dt * a3
    s = p4 - theta_b
    sn4 = math.sin(s)
    a4 = -ku * sn4
    c4 = -ku * math.cos(s)
    dp4_0 = 1.0 + dt * dv3_0
    dp4_1 = dt * dv3_1
    # dk4/dx = [[dv4_0, dv4_1], [c4 dp4_0, c4 dp4_1]] with dv4 = e2 + dt dk3[1]
    dv4_0 = dt * c3 * dp3_0
    dv4_1 = 1.0 + dt * c3 * h2
    h6 = dt / 6.0
    phi = x0 + h6 * (x1 + 2.0 * (v2 + v3) + v4)
    phi_dot = x1 + h6 * (a1 + 2.0 * (a2 + a3) + a4)
    # F = I + h6 (dk1 + 2 dk2 + 2 dk3 + dk4)
    F00 = 1.0 + h6 * (2.0 * (h2 * c1 + dv3_0) + dv4_0)
    F01 = h6 * (1.0 + 2.0 * (1.0 + dv3_1) + dv4_1)
    F10 = h6 * (c1 + 2.0 * (c2 + c3 * dp3_0) + c4 * dp4_0)
    F11 = 1.0 + h6 * (2.0 * (c2 * h2 + c3 * h2) + c4 * dp4_1)
    if not with_k:
        return phi, phi_dot, F00, F01, F10, F11
    # d a_i / d k = -u1 sin(s_i) + c_i d p_i / d k; the stage states' k-sensitivities
    da1 = -u1 * sn1
    dv2 = h2 * da1
    da2 = -u1 * sn2
    dp3, dv3 = h2 * dv2, h2 * da2
    da3 = -u1 * sn3 + c3 * dp3
    dp4, dv4 = dt * dv3, dt * da3
    da4 = -u1 * sn4 + c4 * dp4
    return (phi, phi_dot, F00, F01, F10, F11,
            h6 * (2.0 * (dv2 + dv3) + dv4), h6 * (da1 + 2.0 * (da2 + da3) + da4))


class CableAngleEKF(swing_kalman.SwingGaussian):
    """The filter state and its schedule: :meth:`start` once, then :meth:`advance`."""

    def __init__(self, **parameters):
        p = check_parameters(PARAMETERS, parameters, "filter parameter")
        if p["m_l"] == 0.0 and p["I_l"] == 0.0:
            raise ModelInputError("m_l and I_l are both 0: the payload has no inertia")
        super().__init__(p)
        self.k_model = self.k = swing_gain(p["m_Q"], p["m_l"], p["l"], p["I_l"])
        self.q_w, self.q_kappa = p["q_w"], p["q_kappa"]
        # the third state (kappa = k / k_model) and its covariances, when estimated
        self.kappa, self.P02, self.P12, self.P22 = 1.0, 0.0, 0.0, KAPPA_PRIOR_VARIANCE
        if self.q_kappa > 0.0:
            self.predict, self.update = self._predict_kappa, self._update_kappa
        self.theta = None
        self.u1 = 0.0
        self._dt = None

    def predict(self, dt, u1, theta):
        """Propagate over ``dt`` with ``u1`` held and the pitch going from the
        last one to ``theta``."""
        if dt != self._dt:
            self._Q = process_noise(self.q_w, dt)
            self._dt = dt
        q00, q01, q11 = self._Q
        self.m0, self.m1, a, b, c, d = rk4_step(self.k, self.m0, self.m1, u1, self.theta, theta, dt)
        self.theta, self.u1 = theta, u1
        self.propagate_covariance(a, b, c, d, q00, q01, q11)

    update = swing_kalman.SwingGaussian.joseph_update

    def _predict_kappa(self, dt, u1, theta):
        """:meth:`predict` with ``kappa`` a state: ``F = [[a, b, e], [c, d, f], [0, 0, 1]]``."""
        if dt != self._dt:
            self._Q = process_noise(self.q_w, dt)
            self._dt = dt
        q00, q01, q11 = self._Q
        km = self.k_model
        self.m0, self.m1, a, b, c, d, e, f = rk4_step(self.k, self.m0, self.m1, u1, self.theta, theta, dt, True)
        e, f = e * km, f * km  # d/d kappa = k_model d/dk
        self.theta, self.u1 = theta, u1
        P00, P01, P11, P02, P12, P22 = self.P00, self.P01, self.P11, self.P02, self.P12, self.P22
        t00, t01, t02 = a * P00 + b * P01 + e * P02, a * P01 + b * P11 + e * P12, a * P02 + b * P12 + e * P22
        t10, t11, t12 = c * P00 + d * P01 + f * P02, c * P01 + d * P11 + f * P12, c * P02 + d * P12 + f * P22
        self.P00 = t00 * a + t01 * b + t02 * e + q00
        self.P01 = t00 * c + t01 * d + t02 * f + q01
        self.P11 = t10 * c + t11 * d + t12 * f + q11
        self.P02, self.P12 = t02, t12
        self.P22 = P22 + self.q_kappa * dt

    def _update_kappa(self, phi_l_meas):
        """:meth:`update` with ``kappa`` a state (``H = [1, 0, 0]``; ``P - P_0 P_0^T / S``)."""
        P00, P01, P02, r = self.P00, self.P01, self.P02, self.r_v
        s = P00 + r
        innovation = phi_l_meas - self.m0
        self.innovation, self.S = innovation, s
        self.m0 += P00 / s * innovation
        self.m1 += P01 / s * innovation
        self.kappa += P02 / s * innovation
        self.k = self.kappa * self.k_model
        self.P11 -= P01 * P01 / s
        self.P12 -= P01 * P02 / s
        self.P22 -= P02 * P02 / s
        self.P00, self.P01, self.P02 = P00 - P00 * P00 / s, P01 - P00 * P01 / s, P02 - P00 * P02 / s

    def start(self, t, phi_l_meas, theta, u1):
        """First measurement update, at the start time."""
        for name, value in (("phi_l_meas", phi_l_meas), ("theta", theta), ("u1", u1)):
            require_finite(name, value)
        self.theta, self.u1 = theta, u1
        self.update(phi_l_meas)

    def advance(self, t, dt, phi_l_meas, theta, u1):
        """Predict from ``t`` to ``t + dt`` and update with the measurement there."""
        if self.theta is None:
            raise ModelInputError("advance() called before start()")
        if not math.isfinite(phi_l_meas + theta + u1 + dt):  # one test: a sum is finite iff all terms are
            for name, value in (("phi_l_meas", phi_l_meas), ("theta", theta), ("u1", u1), ("dt", dt)):
                require_finite(name, value)
        if dt > 0.0:
            self.predict(dt, u1, theta)
        self.update(phi_l_meas)

    @property
    def phi_l_ddot_hat(self):
        """Swing acceleration of the model at the estimate, the last ``u1`` and ``theta``."""
        return -self.k * self.u1 * math.sin(self.m0 - self.theta)
