"""What the swing filters (the CDKF, the planar EKF and the spatial EKF) share:
the declarations of a swing axis (its prior, its outputs) and of the
measurement noise, the prior built from them, the white-acceleration process
noise, and the Gaussian itself.

A swing axis ``<a>`` (``phi_l``; ``theta_l`` too in 3D) has the state
``(<a>, <a>_dot)``, the prior ``<a>_hat_0``, ``<a>_dot_hat_0``, ``P_<a>_0``,
``P_<a>_dot_0`` and the outputs ``<a>_hat``, ``<a>_dot_hat``,
``<a>_ddot_hat``, ``P_<a>``, ``P_<a>_dot``: the same names in every filter.

Two Gaussians over them:

- :class:`SwingGaussian`: one axis, ``(phi_l, phi_l_dot)``, written out in
  plain floats (a 2x2 filter costs a few microseconds a step this way, against
  ~35 us with numpy arrays), Joseph-form update: the CDKF and the planar EKF;
- :class:`SwingAxesGaussian`: several axes as one block, the state
  ``(angles..., rates...)`` and its full covariance: the spatial EKF, whose
  Jacobian couples the two axes (the thrust axis, the Coriolis terms), so the
  block is not two independent 2x2 filters.  For one axis its state is
  ``(phi_l, phi_l_dot)`` and its propagation ``F P F^T + Q`` rounds as
  :meth:`SwingGaussian.propagate_covariance` does.
"""
from .checks import Parameter

#: The measurement noise.
R_V = Parameter("r_v", 0.01, "rad2", "variance of the swing-angle measurement noise", "> 0")


def axis_parameters(angle="phi_l", swing="swing"):
    """The prior of one swing axis ``angle``: the means and variances of the
    angle and its rate (``swing`` names it in the descriptions)."""
    return (Parameter(f"{angle}_hat_0", 0.0, "rad", f"prior mean of the {swing} angle"),
            Parameter(f"{angle}_dot_hat_0", 0.0, "rad/s", f"prior mean of the {swing} rate"),
            Parameter(f"P_{angle}_0", 1.0, "rad2", f"prior variance of the {swing} angle", ">= 0"),
            Parameter(f"P_{angle}_dot_0", 1.0, "rad2/s2", f"prior variance of the {swing} rate", ">= 0"))


#: The measurement noise and the prior of the one swing axis, declared once for the planar filters.
PARAMETERS = (R_V,) + axis_parameters()


def prior(p, angle="phi_l"):
    """``(mean angle, mean rate, variance of the angle, variance of the rate)``
    of the axis ``angle`` from the checked parameters ``p``."""
    return (float(p[f"{angle}_hat_0"]), float(p[f"{angle}_dot_hat_0"]),
            float(p[f"P_{angle}_0"]), float(p[f"P_{angle}_dot_0"]))


def process_noise(q_w, dt):
    """``(Q00, Q01, Q11)`` of one axis: a white acceleration of spectral
    density ``q_w`` over ``dt`` (filterpy's ``Q_continuous_white_noise``)."""
    return q_w * dt ** 3 / 3.0, q_w * dt * dt / 2.0, q_w * dt


def axis_outputs(angle="phi_l", swing="swing", acceleration_meaning=None):
    """The outputs of one swing axis as ``{kind: (name, unit, description)}``,
    ``kind`` one of ``angle``, ``rate``, ``acceleration``, ``variance``,
    ``rate_variance``."""
    return {"angle": (f"{angle}_hat", "rad", f"estimated {swing} angle"),
            "rate": (f"{angle}_dot_hat", "rad/s", f"estimated {swing} rate"),
            "acceleration": (f"{angle}_ddot_hat", "rad/s2",
                             acceleration_meaning or f"{swing} acceleration of the filter model"),
            "variance": (f"P_{angle}", "rad2", f"posterior variance of the {swing} angle"),
            "rate_variance": (f"P_{angle}_dot", "rad2/s2", f"posterior variance of the {swing} rate")}


def outputs(acceleration_meaning):
    """The planar filters' outputs as ``(name, unit, description)``, in FMU
    order; what ``phi_l_ddot_hat`` is depends on the filter's model."""
    axis = axis_outputs(acceleration_meaning=acceleration_meaning)
    return tuple(axis[kind] for kind in ("angle", "rate", "acceleration", "variance", "rate_variance"))


def output_values(f):
    """The values of :func:`outputs`, in the same order, of a filter ``f``."""
    return f.m0, f.m1, f.phi_l_ddot_hat, f.P00, f.P11


def output_dict(f):
    """:func:`output_values` by output name, as a component's ``step``
    returns them (a dict display: ``dict(zip(names, values))`` costs half
    as much again as the whole CDKF step, callgrind)."""
    return {"phi_l_hat": f.m0, "phi_l_dot_hat": f.m1, "phi_l_ddot_hat": f.phi_l_ddot_hat, "P_phi_l": f.P00,
            "P_phi_l_dot": f.P11}


class SwingGaussian:
    """One swing axis: mean ``(m0, m1)`` and covariance ``[[P00, P01], [P01, P11]]``."""

    def __init__(self, p):
        self.r_v = p["r_v"]
        self.m0, self.m1, self.P00, self.P11 = prior(p)
        self.P01 = 0.0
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


class SwingAxesGaussian:
    """The swing axes ``AXES`` as one block: the mean ``x = [angles..., rates...]``
    and its full covariance ``P`` (lists), from each axis's prior (no
    correlation between them at first); ``q_w`` and ``r_v`` the same on every
    axis."""
    AXES = ("phi_l",)

    def __init__(self, p):
        priors = [prior(p, angle) for angle in self.AXES]
        n = len(priors)
        self.r_v, self.q_w = p["r_v"], p["q_w"]
        self.x = [axis[0] for axis in priors] + [axis[1] for axis in priors]
        variances = [axis[2] for axis in priors] + [axis[3] for axis in priors]
        self.P = [[variances[i] if i == j else 0.0 for j in range(2 * n)] for i in range(2 * n)]
        self._dt = None

    def process_noise(self, dt):
        """``Q``: :func:`process_noise` on each axis (its angle ``i`` and rate
        ``i + n``), none between axes; computed once per ``dt``."""
        if dt != self._dt:
            n = len(self.AXES)
            q = process_noise(self.q_w, dt)
            self._Q = [[q[i // n + j // n] if i % n == j % n else 0.0 for j in range(2 * n)] for i in range(2 * n)]
            self._dt = dt
        return self._Q

    def propagate_covariance(self, F, Q):
        """``P <- F P F^T + Q``, made exactly symmetric (the upper triangle kept)."""
        P, m = self.P, range(len(self.P))
        FP = [[sum(F[i][k] * P[k][j] for k in m) for j in m] for i in m]
        P = [[sum(FP[i][k] * F[j][k] for k in m) + Q[i][j] for j in m] for i in m]
        self.P = [[P[i][j] if i <= j else P[j][i] for j in m] for i in m]

    def sequential_update(self, angles_measured):
        """Each axis's measured angle (variance ``r_v``, independent noises), one
        after the other (``H = e_i``): for a diagonal R the same as one joint update."""
        m = range(len(self.x))
        for i, y in enumerate(angles_measured):
            P, r = self.P, self.r_v
            Pi = [P[k][i] for k in m]
            s = Pi[i] + r
            K = [v / s for v in Pi]
            innovation = y - self.x[i]
            self.x = [self.x[k] + K[k] * innovation for k in m]
            # (I - K H) P with the optimal gain: P - P_i P_i^T / s (filterpy's
            # Joseph form gives the same to rounding)
            self.P = [[P[j][k] - Pi[j] * Pi[k] / s for k in m] for j in m]
