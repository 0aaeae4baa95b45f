"""Continuous-discrete Kalman filter (CDKF) for the payload swing angle.

The paper's filter model (Sec. III): ``phi_ddot = -(g/l) phi + w``, ``w`` white
with spectral density ``q_w`` (rad^2/s^4), and the measurement
``phi_meas = phi + v``, ``v`` white with variance ``r_v`` (rad^2).  The state is
``(phi_l, phi_l_dot)``.  The mean and covariance are propagated continuously
between measurement updates, which happen every ``update_period`` seconds.

For this linear time-invariant model the continuous propagation over an
interval ``dt`` is exactly the discrete map ``m <- Phi m``,
``P <- Phi P Phi^T + Q_d`` with ``Phi = expm(A dt)`` and the van Loan integral
``Q_d = int_0^dt expm(A s) G q_w G^T expm(A s)^T ds``.  Both have closed forms
for the undamped oscillator, written out in :func:`discretize`.  The tests
check them against filterpy's ``van_loan_discretization`` and against scipy
integrating the mean and Riccati ODEs, and the whole filter against filterpy's
``KalmanFilter``.  The filter computes them itself instead of calling scipy or
filterpy at run time, because an FMU that imports scipy.linalg (filterpy does)
crashes native FMI hosts at process exit (issue 5), and because a 2x2 filter
in plain floats costs a few microseconds a step.
"""
import math

from ..checks import ModelInputError, Parameter, check_parameters, require_finite

#: The filter's parameters, declared once for the model and its FMU.
PARAMETERS = (
    Parameter("g", 9.81, "m/s2", "gravitational acceleration of the filter model", "> 0"),
    Parameter("l", 0.75, "m", "cable length of the filter model", "> 0"),
    Parameter("q_w", 0.25, "rad2/s3",
              "spectral density of the process noise on the swing acceleration (rad^2/s^4 per Hz)", ">= 0"),
    Parameter("r_v", 0.01, "rad2", "variance of the swing-angle measurement noise", "> 0"),
    Parameter("update_period", 0.01, "s", "time between measurement updates", "> 0"),
    Parameter("phi_l_hat_0", 0.0, "rad", "prior mean of the swing angle"),
    Parameter("phi_l_dot_hat_0", 0.0, "rad/s", "prior mean of the swing rate"),
    Parameter("P_phi_l_0", 1.0, "rad2", "prior variance of the swing angle", ">= 0"),
    Parameter("P_phi_l_dot_0", 1.0, "rad2/s2", "prior variance of the swing rate", ">= 0"),
)


def discretize(g, l, q_w, dt):
    """Return ``(Phi, Q_d)`` as nested tuples for the pendulum model."""
    w = math.sqrt(g / l)
    c, s = math.cos(w * dt), math.sin(w * dt)
    s2 = math.sin(2.0 * w * dt) / (4.0 * w)
    phi = ((c, s / w), (-w * s, c))
    q00 = q_w * (0.5 * dt - s2) / (w * w)
    q01 = q_w * s * s / (2.0 * w * w)
    q11 = q_w * (0.5 * dt + s2)
    return phi, ((q00, q01), (q01, q11))


class CableAngleCDKF:
    """The filter state and its two operations, ``predict`` and ``update``."""

    def __init__(self, **parameters):
        p = check_parameters(PARAMETERS, parameters, "filter parameter")
        g, l, q_w, r_v = p["g"], p["l"], p["q_w"], p["r_v"]
        update_period, phi_l_hat_0, phi_l_dot_hat_0 = p["update_period"], p["phi_l_hat_0"], p["phi_l_dot_hat_0"]
        P_phi_l_0, P_phi_l_dot_0 = p["P_phi_l_0"], p["P_phi_l_dot_0"]
        self.g, self.l, self.q_w, self.r_v = g, l, q_w, r_v
        self.update_period = update_period
        self.m0, self.m1 = float(phi_l_hat_0), float(phi_l_dot_hat_0)
        self.P00, self.P01, self.P11 = float(P_phi_l_0), 0.0, float(P_phi_l_dot_0)
        self._cached_dt = None
        self._t_last_update = None

    def _matrices(self, dt):
        # Communication steps are nearly always equal: discretize once per dt.
        if dt != self._cached_dt:
            self._Phi, self._Qd = discretize(self.g, self.l, self.q_w, dt)
            self._cached_dt = dt
        return self._Phi, self._Qd

    def predict(self, dt):
        """Propagate mean and covariance over ``dt`` seconds."""
        if dt <= 0.0:
            return
        ((a, b), (c, d)), ((q00, q01), (q11_, q11)) = self._matrices(dt)
        m0, m1 = self.m0, self.m1
        self.m0, self.m1 = a * m0 + b * m1, c * m0 + d * m1
        P00, P01, P11 = self.P00, self.P01, self.P11
        # Phi P Phi^T for symmetric P, written out.
        t00, t01 = a * P00 + b * P01, a * P01 + b * P11
        t10, t11 = c * P00 + d * P01, c * P01 + d * P11
        self.P00 = t00 * a + t01 * b + q00
        self.P01 = t00 * c + t01 * d + q01
        self.P11 = t10 * c + t11 * d + q11

    def update(self, phi_l_meas):
        """Measurement update with ``phi_l_meas`` (rad), Joseph form."""
        require_finite("phi_l_meas", phi_l_meas)
        P00, P01, P11, r = self.P00, self.P01, self.P11, self.r_v
        s = P00 + r
        k0, k1 = P00 / s, P01 / s
        innovation = phi_l_meas - self.m0
        self.m0 += k0 * innovation
        self.m1 += k1 * innovation
        # Joseph form (I-KH) P (I-KH)^T + K r K^T keeps P symmetric positive
        # semi-definite, and is what filterpy's KalmanFilter.update computes.
        i0 = 1.0 - k0
        self.P00 = i0 * i0 * P00 + k0 * k0 * r
        self.P01 = i0 * (P01 - k1 * P00) + k0 * k1 * r
        self.P11 = P11 - 2.0 * k1 * P01 + k1 * k1 * P00 + k1 * k1 * r

    # -- the schedule the FMU follows -------------------------------------------
    def start(self, t, phi_l_meas):
        """First measurement update, at the start time."""
        self.update(phi_l_meas)
        self._t_last_update = t

    def advance(self, t, dt, phi_l_meas):
        """Propagate from ``t`` to ``t + dt``; update there if one is due.

        An update is due once ``update_period`` has elapsed since the last
        one; with a period that is not a whole number of steps, the updates
        fall on the first communication point after each period.
        """
        if self._t_last_update is None:
            raise ModelInputError("advance() called before start()")
        require_finite("dt", dt)
        self.predict(dt)
        t_end = t + dt
        # The tolerance covers the rounding of t itself, which grows with |t|.
        slack = 1e-6 * self.update_period + 8.0 * abs(t_end) * 2.2e-16
        if t_end - self._t_last_update >= self.update_period - slack:
            self.update(phi_l_meas)
            self._t_last_update = t_end

    @property
    def phi_l_ddot_hat(self):
        """Swing acceleration from the filter's model (the paper's
        linear-pendulum approximation)."""
        return -(self.g / self.l) * self.m0
