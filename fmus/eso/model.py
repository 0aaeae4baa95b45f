"""Extended state observer (ESO) for the payload swing angle.

The paper names the ESO as the comparison for its Kalman filter.  The
observer's model is the filter's pendulum with the unmodelled part of the swing
acceleration as an extra state ``d`` (the "total disturbance"):

    phi_ddot = -(g/l) phi + d,    d_dot = 0,    y = phi_l_meas = phi + noise

It is a discrete observer in predictor-corrector form, like the CDKF's
predict/update: over each step the model is propagated exactly,
``x- = Phi x`` (closed form below), and the measurement at the step's end
corrects it, ``x = x- + L (y - x-[0])``.  The gain ``L`` places the three
eigenvalues of the error dynamics ``(I - L C) Phi`` at ``exp(-omega_o dt)``
(the discrete image of the bandwidth parametrization of linear ESOs: a triple
pole at ``-omega_o``), by Ackermann's formula.  No covariance, no noise model:
one tuning knob, ``omega_o``.
"""
import math

from ..cable import GRAVITY_RANGE, LENGTH_RANGE
from ..checks import Parameter, check_parameters

#: The observer's parameters, declared once for the model and its FMU.
PARAMETERS = (
    Parameter("g", 9.81, "m/s2", "gravitational acceleration of the observer model", "> 0", range=GRAVITY_RANGE),
    Parameter("l", 0.75, "m", "cable length of the observer model", "> 0", range=LENGTH_RANGE),
    Parameter("omega_o", 4.0, "rad/s", "observer bandwidth: the error dynamics have a triple pole at -omega_o",
              "> 0"),
    Parameter("phi_l_hat_0", 0.0, "rad", "initial swing-angle estimate (replaced by the first measurement)"),
    Parameter("phi_l_dot_hat_0", 0.0, "rad/s", "initial swing-rate estimate"),
)


def transition(g, l, dt):
    """``expm(A dt)`` for ``A = [[0,1,0],[-g/l,0,1],[0,0,0]]``, in closed form."""
    w = math.sqrt(g / l)
    c, s = math.cos(w * dt), math.sin(w * dt)
    return ((c, s / w, (1.0 - c) / (w * w)),
            (-w * s, c, s / w),
            (0.0, 0.0, 1.0))


def gain(Phi, pole):
    """Ackermann gain for the current-estimator error dynamics ``(I - L C) Phi``
    with ``C = [1, 0, 0]``: all three eigenvalues at ``pole``."""
    import numpy as np  # numpy.linalg, unlike scipy.linalg, is safe in native hosts

    F = np.array(Phi)
    Cp = F[0]  # C Phi: the error dynamics are F - L (C F)
    O = np.vstack([Cp, Cp @ F, Cp @ F @ F])
    I3 = np.eye(3)
    alpha = (F - pole * I3) @ (F - pole * I3) @ (F - pole * I3)
    L = alpha @ np.linalg.solve(O, np.array([0.0, 0.0, 1.0]))
    return tuple(float(v) for v in L)


class CableAngleESO:
    def __init__(self, **parameters):
        p = check_parameters(PARAMETERS, parameters, "observer parameter")
        g, l, omega_o, phi_l_hat_0, phi_l_dot_hat_0 = (p[name] for name in ("g", "l", "omega_o", "phi_l_hat_0",
                                                                             "phi_l_dot_hat_0"))
        self.g, self.l, self.omega_o = g, l, omega_o
        self.x = [float(phi_l_hat_0), float(phi_l_dot_hat_0), 0.0]
        self._dt = None

    def _matrices(self, dt):
        if dt != self._dt:
            self._Phi = transition(self.g, self.l, dt)
            self._L = gain(self._Phi, math.exp(-self.omega_o * dt))
            self._dt = dt
        return self._Phi, self._L

    def start(self, t, phi_l_meas):
        """Take the first measurement as the angle (nothing else is known)."""
        self.x[0] = phi_l_meas

    def advance(self, t, dt, phi_l_meas):
        if dt <= 0.0:
            return
        (r0, r1, r2), L = self._matrices(dt)
        x0, x1, x2 = self.x
        p = [r0[0] * x0 + r0[1] * x1 + r0[2] * x2,
             r1[0] * x0 + r1[1] * x1 + r1[2] * x2,
             x2]
        innovation = phi_l_meas - p[0]
        self.x = [p[0] + L[0] * innovation, p[1] + L[1] * innovation, p[2] + L[2] * innovation]

    @property
    def phi_l_ddot_hat(self):
        return -(self.g / self.l) * self.x[0] + self.x[2]
