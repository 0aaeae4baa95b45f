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
crashed native FMI hosts at process exit with pythonfmu 0.7.0, and because a 2x2 filter
in plain floats costs a few microseconds a step.
"""
import math

from .. import swing_kalman
from ..cable import GRAVITY_RANGE, LENGTH_RANGE
from ..checks import ModelInputError, Parameter, check_parameters, require_finite

#: The filter's parameters, declared once for the model and its FMU.
PARAMETERS = (
    Parameter("g", 9.81, "m/s2", "gravitational acceleration of the filter model", "> 0", range=GRAVITY_RANGE),
    Parameter("l", 0.75, "m", "cable length of the filter model", "> 0", range=LENGTH_RANGE),
    Parameter("q_w", 0.25, "rad2/s3",
              "spectral density of the process noise on the swing acceleration (rad^2/s^4 per Hz)", ">= 0"),
    Parameter("update_period", 0.01, "s", "time between measurement updates", "> 0"),
) + swing_kalman.PARAMETERS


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


class CableAngleCDKF(swing_kalman.SwingGaussian):
    """The filter state and its two operations, ``predict`` and ``update``."""

    def __init__(self, **parameters):
        p = check_parameters(PARAMETERS, parameters, "filter parameter")
        super().__init__(p)
        self.g, self.l, self.q_w = p["g"], p["l"], p["q_w"]
        self.update_period = p["update_period"]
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
        self.propagate_covariance(a, b, c, d, q00, q01, q11)

    def update(self, phi_l_meas):
        """Measurement update with ``phi_l_meas`` (rad), Joseph form."""
        require_finite("phi_l_meas", phi_l_meas)
        self.joseph_update(phi_l_meas)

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
