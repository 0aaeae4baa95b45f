"""What the swing filters (the CDKF and the EKF) share: the Gaussian over
``(phi_l, phi_l_dot)`` with its prior, its covariance propagation through a
2x2 transition, the scalar Joseph-form update with ``phi_l_meas``, and the
declarations of the prior, the measurement noise and the outputs.

Written out in plain floats: a 2x2 filter costs a few microseconds a step this
way, against ~35 us with numpy arrays.
"""
from .checks import Parameter

#: The measurement noise and the prior, declared once for both filters.
PARAMETERS = (
    Parameter("r_v", 0.01, "rad2", "variance of the swing-angle measurement noise", "> 0"),
    Parameter("phi_l_hat_0", 0.0, "rad", "prior mean of the swing angle"),
    Parameter("phi_l_dot_hat_0", 0.0, "rad/s", "prior mean of the swing rate"),
    Parameter("P_phi_l_0", 1.0, "rad2", "prior variance of the swing angle", ">= 0"),
    Parameter("P_phi_l_dot_0", 1.0, "rad2/s2", "prior variance of the swing rate", ">= 0"),
)



def outputs(acceleration_meaning):
    """The filters' outputs as ``(name, unit, description)``, in FMU order;
    what ``phi_l_ddot_hat`` is depends on the filter's model."""
    return (("phi_l_hat", "rad", "estimated swing angle"), ("phi_l_dot_hat", "rad/s", "estimated swing rate"),
            ("phi_l_ddot_hat", "rad/s2", acceleration_meaning),
            ("P_phi_l", "rad2", "posterior variance of the swing angle"),
            ("P_phi_l_dot", "rad2/s2", "posterior variance of the swing rate"))


def output_values(f):
    """The values of :func:`outputs`, in the same order, of a filter ``f``."""
    return f.m0, f.m1, f.phi_l_ddot_hat, f.P00, f.P11


class SwingGaussian:
    """Mean ``(m0, m1)`` and covariance ``[[P00, P01], [P01, P11]]``."""

    def __init__(self, p):
        self.r_v = p["r_v"]
        self.m0, self.m1 = float(p["phi_l_hat_0"]), float(p["phi_l_dot_hat_0"])
        self.P00, self.P01, self.P11 = float(p["P_phi_l_0"]), 0.0, float(p["P_phi_l_dot_0"])
        #: of the last update (NIS = innovation^2 / S)
        self.innovation = self.S = float("nan")

    def propagate_covariance(self, a, b, c, d, q00, q01, q11):
        """``P <- F P F^T + Q`` with ``F = [[a, b], [c, d]]``."""
        P00, P01, P11 = self.P00, self.P01, self.P11
        # F P F^T for symmetric P, written out.
        t00, t01 = a * P00 + b * P01, a * P01 + b * P11
        t10, t11 = c * P00 + d * P01, c * P01 + d * P11
        self.P00 = t00 * a + t01 * b + q00
        self.P01 = t00 * c + t01 * d + q01
        self.P11 = t10 * c + t11 * d + q11

    def joseph_update(self, phi_l_meas):
        """Measurement update with ``phi_l_meas`` (rad), ``H = [1, 0]``, Joseph form."""
        P00, P01, P11, r = self.P00, self.P01, self.P11, self.r_v
        s = P00 + r
        k0, k1 = P00 / s, P01 / s
        innovation = phi_l_meas - self.m0
        self.innovation, self.S = innovation, s
        self.m0 += k0 * innovation
        self.m1 += k1 * innovation
        # Joseph form (I-KH) P (I-KH)^T + K r K^T keeps P symmetric positive
        # semi-definite, and is what filterpy's KalmanFilter.update computes.
        i0 = 1.0 - k0
        self.P00 = i0 * i0 * P00 + k0 * k0 * r
        self.P01 = i0 * (P01 - k1 * P00) + k0 * k1 * r
        self.P11 = P11 - 2.0 * k1 * P01 + k1 * k1 * P00 + k1 * k1 * r
