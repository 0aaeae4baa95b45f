"""A swing-angle estimator as an FMI 3.0 co-simulation FMU, written with
plain pythonfmu3: a discrete Kalman filter whose model is the payload's
pendulum linearized about hover.

Build it with ``python -m pythonfmu3 build -f SwingKalmanFilter.py`` and swap it in with
``python cosim/run.py case1 --swap estimator=SwingKalmanFilter.fmu``.

The state is ``x = (phi_l, phi_l_dot)``.  About hover the swing is the
pendulum ``phi_l_ddot = -omega^2 phi_l`` with ``omega^2 = (m_Q + m_l) g /
(m_Q l)`` (the paper's eq. 16 with ``u1 = (m_Q + m_l) g``, ``sin x = x`` and
the pitch left out: the filter sees the swing alone), plus a random swing
acceleration held over each step, of standard deviation ``sigma_a``, for
what that model leaves out; the sensor adds white noise of standard
deviation ``sigma_v``.  Over a step ``h``::

    F = [[cos(omega h), sin(omega h) / omega], [-omega sin(omega h), cos(omega h)]]
    Q = sigma_a^2 G G',  G = (h^2 / 2, h)          H = [1, 0],  R = sigma_v^2

Leaving initialization, the filter starts at the first measurement,
``x = (phi_l_meas, 0)``, ``P = diag(sigma_v^2, sigma_rate0^2)``.  Each step
predicts over ``h`` and updates with the measurement at its end (the input
as the step starts); the covariance update is Joseph's form.
"""
import math

import numpy as np
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Float64
from pythonfmu3.unit import Unit

#: name, start value, unit, meaning
PARAMETERS = (
    ("m_Q", 1.0, "kg", "quadcopter mass"),
    ("m_l", 0.5, "kg", "payload mass"),
    ("l", 0.75, "m", "cable length"),
    ("g", 9.81, "m/s2", "gravitational acceleration"),
    ("sigma_v", 0.1, "rad", "standard deviation of the measurement noise"),
    ("sigma_a", 3.0, "rad/s2", "standard deviation of the unmodelled swing acceleration held over a step"),
    ("sigma_rate0", 1.0, "rad/s", "standard deviation of the initial swing-rate estimate"),
)
H = np.array([[1.0, 0.0]])


class SwingKalmanFilter(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "quadpayload-fmi examples"
        self.description = ("Discrete Kalman filter of the payload swing angle and rate, pendulum about hover "
                            "(pythonfmu3)")
        self.register_units([Unit("rad", rad=1), Unit("rad/s", rad=1, s=-1), Unit("rad/s2", rad=1, s=-2),
                             Unit("s", s=1), Unit("kg", kg=1), Unit("m", m=1), Unit("m/s2", m=1, s=-2)])
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, unit="s"))
        for name, start, unit, meaning in PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Float64(name, start=start, unit=unit, description=meaning,
                                           causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed))
        self.phi_l_meas = 0.0
        self.register_variable(Float64("phi_l_meas", start=0.0, unit="rad", description="measured swing angle",
                                       causality=Fmi3Causality.input, variability=Fmi3Variability.continuous))
        self.phi_l_hat = self.phi_l_dot_hat = self.P_phi_l = self.P_phi_l_dot = 0.0
        for name, unit, meaning in (("phi_l_hat", "rad", "estimated swing angle"),
                                    ("phi_l_dot_hat", "rad/s", "estimated swing rate"),
                                    ("P_phi_l", None, "variance of the angle estimate (rad2)"),
                                    ("P_phi_l_dot", None, "variance of the rate estimate (rad2/s2)")):
            self.register_variable(Float64(name, unit=unit, description=meaning, causality=Fmi3Causality.output,
                                           variability=Fmi3Variability.continuous))
        self.x = np.zeros(2)
        self.P = np.eye(2)

    def exit_initialization_mode(self):
        for name, _, _, _ in PARAMETERS:
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                self.refuse(f"parameter {name} must be > 0 and finite, got {value!r}")
        z = self._measurement()
        self.x = np.array([z, 0.0])
        self.P = np.diag([self.sigma_v ** 2, self.sigma_rate0 ** 2])
        self._publish()

    def do_step(self, current_time, step_size):
        if not step_size > 0:
            self.refuse(f"the step size must be > 0, got {step_size!r}")
        h = step_size
        omega = math.sqrt((self.m_Q + self.m_l) * self.g / (self.m_Q * self.l))
        cos_wh, sin_wh = math.cos(omega * h), math.sin(omega * h)
        F = np.array([[cos_wh, sin_wh / omega], [-omega * sin_wh, cos_wh]])
        G = np.array([[0.5 * h * h], [h]])
        # predict over the step
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + self.sigma_a ** 2 * (G @ G.T)
        # update with the measurement at the end of the step
        S = (H @ self.P @ H.T)[0, 0] + self.sigma_v ** 2
        K = (self.P @ H.T) / S
        self.x = self.x + K[:, 0] * (self._measurement() - self.x[0])
        A = np.eye(2) - K @ H
        self.P = A @ self.P @ A.T + self.sigma_v ** 2 * (K @ K.T)
        self.time = current_time + step_size
        self._publish()
        return True

    def _measurement(self):
        if not math.isfinite(self.phi_l_meas):
            self.refuse(f"input phi_l_meas must be finite, got {self.phi_l_meas!r}")
        return float(self.phi_l_meas)

    def _publish(self):
        self.phi_l_hat, self.phi_l_dot_hat = float(self.x[0]), float(self.x[1])
        self.P_phi_l, self.P_phi_l_dot = float(self.P[0, 0]), float(self.P[1, 1])

    def refuse(self, message):
        """Log ``message`` as an error and raise it: the host shows the log, and
        pythonfmu3 turns the exception into the call's error status."""
        self.log(message, Fmi3Status.error)
        raise ValueError(message)
