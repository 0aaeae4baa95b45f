"""A wind field: mean wind plus Dryden turbulence (MIL-F-8785C), sampled exactly.

The mean wind blows with speed ``mean_speed`` toward ``mean_direction``
(radians from +x, in the horizontal plane).  The turbulence has three
components in the mean wind's axes: ``u`` along ``mean_direction``, ``v``
horizontal and 90 deg to its left, ``w`` vertical (z up).  Their spatial
spectra are Dryden's (MIL-F-8785C, one-sided in the spatial frequency Omega,
rad/m)::

    Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2    (w alike)

Frozen turbulence (Taylor): the vehicle crosses the field at the speed
``airspeed`` = V, so it sees the temporal frequency ``omega = V Omega``.  V is a
parameter, not an input: the shaping filters are then time invariant and
discretized once, exactly.  With ``a = V / L`` and unit-intensity white noise
``eta`` (``E[eta(t) eta(s)] = delta(t - s)``) the shaping filters are

    u:    x' = -a x + sigma_u sqrt(2 a) eta,                 u = x
    v, w: x1' = x2,  x2' = -a^2 x1 - 2 a x2 + eta,            v = sigma_v sqrt(a) (a x1 + sqrt(3) x2)

(transfer functions ``sigma sqrt(2a) / (s + a)`` and
``sigma sqrt(a) (sqrt(3) s + a) / (s + a)^2``; the output's one-sided spectrum
in rad/s is ``|H(j omega)|^2 / pi``, which is Phi(omega / V) / V).

Exact discretization: over a step ``T`` the state of a linear system driven by
white noise moves by ``x_{k+1} = Phi x_k + w_k`` with ``Phi = expm(A T)`` and
``w_k ~ N(0, Q_d)``, ``Q_d = int_0^T expm(A s) B B^T expm(A s)^T ds`` (van
Loan's integral), so the samples have exactly the joint distribution of the
continuous process at the sample times.  Both are in closed form below (the
double pole makes ``expm(A s) = exp(-a s) (I + s (A + a I))``), and the state
starts from the stationary distribution, so the process is stationary from t = 0.

Scale lengths and intensities at low altitude (MIL-F-8785C, h in ft, 10 ft <= h
<= 1000 ft)::

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W_20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

with the wind speed at 20 ft ``W_20`` = 15, 30, 45 knots for light, moderate
and severe turbulence.  MIL-HDBK-1797 writes the v and w spectra with ``2 L``
in place of ``L`` and halves ``L_v`` and ``L_w``: the same spectra.
"""
import math

from ..checks import ModelInputError, Parameter, check_parameters, require_finite, require_positive

FOOT = 0.3048            # m
KNOT = 1852.0 / 3600.0   # m/s

#: Turbulence levels: name and the wind speed at 20 ft (MIL-F-8785C).
LEVELS = {0: ("none", 0.0), 1: ("light", 15.0 * KNOT), 2: ("moderate", 30.0 * KNOT), 3: ("severe", 45.0 * KNOT)}

#: The low-altitude model's range of altitudes.
ALTITUDE_RANGE = (10.0 * FOOT, 1000.0 * FOOT)

#: Where the model is valid (README, "Valid ranges"): speeds up to 100 m/s
#: (above the strongest gusts measured, 113 m/s aside), turbulence
#: intensities up to 20 m/s (MIL-F-8785C's severe level at 10 m is 4.3 m/s
#: vertically), scale lengths of 1 m to 10 km.
SPEED_RANGE, SIGMA_RANGE, SCALE_RANGE = (0.0, 100.0), (0.0, 20.0), (1.0, 10_000.0)

#: The mean wind's direction, one turn either way: the cosine and sine of a
#: larger angle keep fewer of its digits (of 1e300 rad, none).
DIRECTION_RANGE = (-2 * math.pi, 2 * math.pi)

#: The wind's parameters, declared once for the model and its FMU.
PARAMETERS = (
    Parameter("mean_speed", 0.0, "m/s", "mean wind speed", ">= 0", range=SPEED_RANGE),
    Parameter("mean_direction", 0.0, "rad",
              "direction the mean wind blows toward, from +x in the horizontal plane (pi: toward -x)",
              range=DIRECTION_RANGE),
    Parameter("airspeed", 5.0, "m/s",
              "speed V of the vehicle through the frozen turbulence (relative to the mean wind): omega = V Omega",
              "> 0", range=(0.1, SPEED_RANGE[1])),
    Parameter("turbulence_level", 0, None, "0 none, 1 light, 2 moderate, 3 severe (MIL-F-8785C low altitude)",
              ">= 0", type="Integer"),
    Parameter("altitude", 10.0, "m", "altitude of the low-altitude Dryden scales and intensities, 3.048 to 304.8 m",
              "> 0"),
    Parameter("custom_turbulence", False, None,
              "true: use sigma_u, sigma_v, sigma_w, L_u, L_v, L_w as given instead of altitude and level",
              type="Boolean"),
    Parameter("sigma_u", 0.0, "m/s", "custom: longitudinal (along the mean wind) turbulence intensity", ">= 0",
              range=SIGMA_RANGE),
    Parameter("sigma_v", 0.0, "m/s", "custom: lateral turbulence intensity", ">= 0", range=SIGMA_RANGE),
    Parameter("sigma_w", 0.0, "m/s", "custom: vertical turbulence intensity", ">= 0", range=SIGMA_RANGE),
    Parameter("L_u", 200.0, "m", "custom: longitudinal scale length", "> 0", range=SCALE_RANGE),
    Parameter("L_v", 200.0, "m", "custom: lateral scale length", "> 0", range=SCALE_RANGE),
    Parameter("L_w", 50.0, "m", "custom: vertical scale length", "> 0", range=SCALE_RANGE),
    Parameter("noise_seed", 0, None, "seed of the turbulence's white noise", ">= 0", type="Integer"),
)


def low_altitude_dryden(altitude, level):
    """``(sigma_u, sigma_v, sigma_w, L_u, L_v, L_w)`` in m/s and m, MIL-F-8785C's
    low-altitude model at ``altitude`` (m) and turbulence ``level`` (0-3)."""
    if level not in LEVELS:
        raise ModelInputError(f"turbulence_level must be 0 (none), 1 (light), 2 (moderate) or 3 (severe), "
                              f"got {level!r}")
    require_finite("altitude", altitude)
    low, high = ALTITUDE_RANGE
    if not low <= altitude <= high:
        raise ModelInputError(
            f"altitude must be within the low-altitude Dryden model's {low:g} m to {high:g} m (10 to 1000 ft), "
            f"got {altitude!r}; set custom_turbulence with sigma_u, sigma_v, sigma_w, L_u, L_v, L_w otherwise")
    h = altitude / FOOT
    base = 0.177 + 0.000823 * h
    sigma_w = 0.1 * LEVELS[level][1]
    sigma_uv = sigma_w / base ** 0.4
    L_uv = h / base ** 1.2 * FOOT
    return sigma_uv, sigma_uv, sigma_w, L_uv, L_uv, altitude


def _tail(beta, k):
    """``1 - exp(-beta) sum_{j <= k} beta^j / j!`` (the regularized lower
    incomplete gamma P(k+1, beta)) without cancellation for small beta."""
    if beta > 1.0:
        term, partial = 1.0, 1.0
        for j in range(1, k + 1):
            term *= beta / j
            partial += term
        return 1.0 - math.exp(-beta) * partial
    # exp(-beta) sum_{j > k} beta^j / j!: positive terms only
    term = 1.0
    for j in range(1, k + 1):
        term *= beta / j
    total, j = 0.0, k
    while True:
        j += 1
        term *= beta / j
        total += term
        if term < 1e-17 * total:
            return math.exp(-beta) * total


class FirstOrderDryden:
    """The longitudinal shaping filter, sampled exactly every ``dt``."""

    n_noise = 1

    def __init__(self, sigma, L, V, dt):
        self.sigma, self.a = sigma, V / L
        a = self.a
        self.A, self.B, self.C = ((-a,),), ((sigma * math.sqrt(2.0 * a),),), (1.0,)
        self.P_inf = ((sigma * sigma,),)
        self.x = 0.0
        self.discretize(dt)

    def discretize(self, dt):
        a, sigma = self.a, self.sigma
        self.dt = dt
        self.Phi = ((math.exp(-a * dt),),)
        # Q_d = sigma^2 (1 - exp(-2 a dt)); stationary variance sigma^2
        self.Q_d = ((-sigma * sigma * math.expm1(-2.0 * a * dt),),)
        self._phi, self._q = self.Phi[0][0], math.sqrt(self.Q_d[0][0])

    def start(self, n):
        self.x = self.sigma * n[0]

    def advance(self, n):
        self.x = self._phi * self.x + self._q * n[0]

    @property
    def output(self):
        return self.x


class SecondOrderDryden:
    """The lateral or vertical shaping filter, sampled exactly every ``dt``."""

    n_noise = 2

    def __init__(self, sigma, L, V, dt):
        self.sigma, self.a = sigma, V / L
        a = self.a
        self.A = ((0.0, 1.0), (-a * a, -2.0 * a))
        self.B = ((0.0,), (1.0,))
        gain = sigma * math.sqrt(a)
        self.C = (gain * a, gain * math.sqrt(3.0))
        # stationary covariance of x1'' + 2 a x1' + a^2 x1 = eta
        self.P_inf = ((1.0 / (4.0 * a ** 3), 0.0), (0.0, 1.0 / (4.0 * a)))
        self._p0 = (math.sqrt(self.P_inf[0][0]), math.sqrt(self.P_inf[1][1]))
        self.x1 = self.x2 = 0.0
        self.discretize(dt)

    def discretize(self, dt):
        a = self.a
        self.dt = dt
        e = math.exp(-a * dt)
        self.Phi = ((e * (1.0 + a * dt), e * dt), (-e * a * a * dt, e * (1.0 - a * dt)))
        # expm(A s) B = exp(-a s) (s, 1 - a s): Q_d from I_k = int_0^dt s^k exp(-2 a s) ds
        beta = 2.0 * a * dt
        I0, I1, I2 = (math.factorial(k) / (2.0 * a) ** (k + 1) * _tail(beta, k) for k in range(3))
        q11, q12, q22 = I2, I1 - a * I2, I0 - 2.0 * a * I1 + a * a * I2
        self.Q_d = ((q11, q12), (q12, q22))
        l11 = math.sqrt(q11)
        l21 = q12 / l11
        self._chol = (l11, l21, math.sqrt(q22 - l21 * l21))

    def start(self, n):
        self.x1, self.x2 = self._p0[0] * n[0], self._p0[1] * n[1]

    def advance(self, n):
        (p11, p12), (p21, p22) = self.Phi
        l11, l21, l22 = self._chol
        x1, x2 = self.x1, self.x2
        self.x1 = p11 * x1 + p12 * x2 + l11 * n[0]
        self.x2 = p21 * x1 + p22 * x2 + l21 * n[0] + l22 * n[1]

    @property
    def output(self):
        return self.C[0] * self.x1 + self.C[1] * self.x2


class WindField:
    """Mean wind plus Dryden turbulence, one sample per communication point.

    The noise is numpy's PCG64 seeded with ``noise_seed``: five standard
    normals per sample (one for u, two each for v and w), so the same seed
    gives the same wind, and ``start`` draws the stationary initial state.
    """

    def __init__(self, dt=0.01, **parameters):
        p = check_parameters(PARAMETERS, parameters, "wind parameter")
        require_positive("dt", dt)
        if p["custom_turbulence"]:
            self.intensities = tuple(float(p[n]) for n in ("sigma_u", "sigma_v", "sigma_w"))
            self.scale_lengths = tuple(float(p[n]) for n in ("L_u", "L_v", "L_w"))
        else:
            values = low_altitude_dryden(p["altitude"], p["turbulence_level"])
            self.intensities, self.scale_lengths = values[:3], values[3:]
        seed = p["noise_seed"]
        if not float(seed).is_integer():
            raise ModelInputError(f"noise_seed must be a non-negative integer, got {seed!r}")
        mean_speed, mean_direction, airspeed = p["mean_speed"], p["mean_direction"], p["airspeed"]
        import numpy  # the only third-party import at FMU run time

        self.mean_speed, self.mean_direction, self.airspeed, self.dt = mean_speed, mean_direction, airspeed, dt
        self._cos, self._sin = math.cos(mean_direction), math.sin(mean_direction)
        (s_u, s_v, s_w), (L_u, L_v, L_w) = self.intensities, self.scale_lengths
        self.filters = (FirstOrderDryden(s_u, L_u, airspeed, dt), SecondOrderDryden(s_v, L_v, airspeed, dt),
                        SecondOrderDryden(s_w, L_w, airspeed, dt))
        self._normal = numpy.random.Generator(numpy.random.PCG64(int(seed))).standard_normal

    def _draws(self):
        n = self._normal(5).tolist()
        return n[0:1], n[1:3], n[3:5]

    def start(self):
        for f, n in zip(self.filters, self._draws()):
            f.start(n)
        return self.wind()

    def advance(self, dt):
        """Advance by ``dt``: exact for any step; a step other than the last
        one discretizes the filters again (the state carries over)."""
        if dt != self.dt:
            require_positive("communication step", dt)
            for f in self.filters:
                f.discretize(dt)
            self.dt = dt
        for f, n in zip(self.filters, self._draws()):
            f.advance(n)
        return self.wind()

    def turbulence(self):
        """``(u, v, w)``: the turbulence in the mean wind's axes (m/s)."""
        return tuple(f.output for f in self.filters)

    def wind(self):
        """``(wind_x, wind_y, wind_z)`` in the world frame (m/s)."""
        u, v, w = self.turbulence()
        along = self.mean_speed + u
        return along * self._cos - v * self._sin, along * self._sin + v * self._cos, w
