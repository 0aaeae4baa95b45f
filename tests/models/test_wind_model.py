"""Tests of the wind field (``fmus/wind/model.py``): mean wind plus Dryden turbulence.

References built here, independently of the model: the Dryden spectra and
correlation functions of MIL-F-8785C in closed form, scipy's ``expm`` for the
matrix exponential and van Loan's construction of the discrete noise
covariance, scipy's Lyapunov solver for the stationary covariance, and the
statistics (mean, variance, Welch spectrum) of a long run against the model's
analytic values.
"""
import math
import re

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm, solve_continuous_lyapunov

from fmus.checks import ModelInputError
from fmus.wind.model import FirstOrderDryden, SecondOrderDryden, WindField, low_altitude_dryden
from make_references import van_loan

FT, KT = 0.3048, 1852.0 / 3600.0
DT = 0.01


# -- MIL-F-8785C in closed form -------------------------------------------------
def dryden_psd(kind, sigma, L, V, omega):
    """One-sided temporal spectrum (per rad/s) at ``omega``: the spatial spectrum
    Phi(Omega) at Omega = omega / V, divided by V (frozen turbulence)."""
    Om = np.asarray(omega, float) / V
    if kind == "u":
        spatial = sigma ** 2 * (2.0 * L / math.pi) / (1.0 + (L * Om) ** 2)
    else:
        spatial = sigma ** 2 * (L / math.pi) * (1.0 + 3.0 * (L * Om) ** 2) / (1.0 + (L * Om) ** 2) ** 2
    return spatial / V


def dryden_correlation(kind, sigma, L, V, tau):
    """Autocorrelation at lag ``tau`` (s): exp(-x) (u) and exp(-x)(1 - x/2) (v, w), x = V tau / L."""
    x = V * np.abs(np.asarray(tau, float)) / L
    return sigma ** 2 * np.exp(-x) * (1.0 if kind == "u" else (1.0 - x / 2.0))


def filter_for(kind, sigma, L, V, dt=DT):
    return (FirstOrderDryden if kind == "u" else SecondOrderDryden)(sigma, L, V, dt)


CASES = [("u", 1.5, 67.4, 8.0), ("v", 1.5, 67.4, 8.0), ("w", 0.8, 10.0, 8.0),
         ("u", 2.0, 3.0, 40.0), ("w", 1.0, 1.0, 60.0), ("v", 0.3, 500.0, 0.5)]


# -- the low-altitude model --------------------------------------------------------
def test_low_altitude_scale_lengths_and_intensities():
    # at 1000 ft the low-altitude model meets the medium-altitude one: all
    # scale lengths 1000 ft, all intensities 0.1 W_20
    for level, w20_kt in ((1, 15.0), (2, 30.0), (3, 45.0)):
        s_u, s_v, s_w, L_u, L_v, L_w = low_altitude_dryden(1000 * FT, level)
        assert (L_u, L_v, L_w) == pytest.approx((1000 * FT,) * 3, rel=1e-12)
        assert (s_u, s_v, s_w) == pytest.approx((0.1 * w20_kt * KT,) * 3, rel=1e-12)
    # at 50 ft (spec formulas, h in ft)
    h = 50.0
    s_u, s_v, s_w, L_u, L_v, L_w = low_altitude_dryden(h * FT, 2)
    assert L_w == pytest.approx(h * FT, rel=1e-14)
    assert L_u == L_v == pytest.approx(h / (0.177 + 0.000823 * h) ** 1.2 * FT, rel=1e-14)
    assert s_w == pytest.approx(0.1 * 30 * KT, rel=1e-14)
    assert s_u == s_v == pytest.approx(s_w / (0.177 + 0.000823 * h) ** 0.4, rel=1e-14)
    assert low_altitude_dryden(h * FT, 0)[:3] == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("altitude", [1.0, 305.0, math.nan])
def test_altitude_outside_the_low_altitude_model_is_refused(altitude):
    with pytest.raises(ModelInputError, match=r"^altitude must be .*got " + re.escape(repr(altitude))):
        WindField(turbulence_level=1, altitude=altitude)


@pytest.mark.parametrize("name, value", [("sigma_u", -0.1), ("sigma_v", -1.0), ("sigma_w", -2.0),
                                         ("L_w", 0.0), ("L_u", -3.0), ("mean_speed", -5.0),
                                         ("airspeed", 0.0), ("mean_direction", math.inf)])
def test_bad_parameters_are_refused_with_their_name_and_value(name, value):
    with pytest.raises(ModelInputError, match=rf"^{name} must be .*got {re.escape(repr(value))}$"):
        WindField(custom_turbulence=True, **{name: value})


@pytest.mark.parametrize("level", [-1, 4, 1.5])
def test_unknown_turbulence_level_is_refused(level):
    with pytest.raises(ModelInputError, match=rf"^turbulence_level must be .*got {re.escape(repr(level))}(\.0)?$"):
        WindField(turbulence_level=level)


# -- the shaping filters ---------------------------------------------------------------
@pytest.mark.parametrize("kind, sigma, L, V", CASES)
def test_shaping_filter_has_the_dryden_spectrum(kind, sigma, L, V):
    """|C (j w - A)^-1 B|^2 / pi (unit-intensity noise, one-sided per rad/s) is
    the Dryden spectrum, and the stationary output variance is sigma^2."""
    f = filter_for(kind, sigma, L, V)
    A, B, C = np.array(f.A), np.array(f.B), np.array(f.C).reshape(1, -1)
    omegas = np.geomspace(1e-3, 1e3, 61) * V / L
    H = np.array([(C @ np.linalg.solve(1j * w * np.eye(len(A)) - A, B))[0, 0] for w in omegas])
    np.testing.assert_allclose(np.abs(H) ** 2 / math.pi, dryden_psd(kind, sigma, L, V, omegas), rtol=1e-10)
    P = solve_continuous_lyapunov(A, -B @ B.T)
    np.testing.assert_allclose(np.array(f.P_inf), P, rtol=1e-10, atol=1e-14 * np.abs(P).max())
    assert (C @ P @ C.T)[0, 0] == pytest.approx(sigma ** 2, rel=1e-10)


@pytest.mark.parametrize("dt", [DT, 1e-4, 0.1])
@pytest.mark.parametrize("kind, sigma, L, V", CASES)
def test_discretization_is_exact_against_expm_and_van_loan(kind, sigma, L, V, dt):
    """Phi = expm(A dt) and Q_d = int_0^dt expm(A s) B B^T expm(A s)^T ds from
    van Loan's block matrix expm([[-A, B B^T], [0, A^T]] dt)."""
    f = filter_for(kind, sigma, L, V, dt)
    A, B = np.array(f.A), np.array(f.B)
    Phi, Q_d = van_loan(A, B, dt)
    np.testing.assert_allclose(np.array(f.Phi), expm(A * dt), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.array(f.Phi), Phi, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.array(f.Q_d), Q_d, rtol=1e-11, atol=1e-13 * np.abs(Q_d).max())


@pytest.mark.parametrize("kind, sigma, L, V", CASES)
def test_samples_have_the_continuous_autocorrelation(kind, sigma, L, V):
    """The discrete process is stationary (Phi P Phi^T + Q_d = P) and its
    autocovariance at lag k is the Dryden correlation function at k dt."""
    f = filter_for(kind, sigma, L, V)
    Phi, Q_d, P = np.array(f.Phi), np.array(f.Q_d), np.array(f.P_inf)
    C = np.array(f.C).reshape(1, -1)
    np.testing.assert_allclose(Phi @ P @ Phi.T + Q_d, P, rtol=1e-12, atol=1e-15 * np.abs(P).max())
    lags = np.unique(np.linspace(0, 5 * L / V / DT, 200).astype(int))
    r = [(C @ np.linalg.matrix_power(Phi, k) @ P @ C.T)[0, 0] for k in lags]
    np.testing.assert_allclose(r, dryden_correlation(kind, sigma, L, V, lags * DT), rtol=1e-9,
                               atol=1e-12 * sigma ** 2)


# -- statistics of a long run --------------------------------------------------------------
N_LONG = 2 ** 20       # 10,486 s at 0.01 s
NPERSEG = 2 ** 14      # Welch segments of 164 s: 127 half-overlapping segments


@pytest.fixture(scope="module")
def long_run():
    """A custom field (short scale lengths, so that the run spans thousands of
    correlation times), its mean wind blowing toward 2 rad; the samples
    projected back onto the mean wind's axes."""
    p = dict(mean_speed=4.0, mean_direction=2.0, airspeed=10.0, custom_turbulence=True,
             sigma_u=1.5, sigma_v=1.0, sigma_w=0.7, L_u=20.0, L_v=15.0, L_w=5.0, noise_seed=11)
    field = WindField(**p)
    rows = [field.start()] + [field.advance(DT) for _ in range(N_LONG - 1)]
    x, y, z = np.array(rows).T
    c, s = math.cos(p["mean_direction"]), math.sin(p["mean_direction"])
    return p, {"u": c * x + s * y - p["mean_speed"], "v": -s * x + c * y, "w": z}, (x, y)


def _integral_of_correlation(kind, sigma, L, V, power=1):
    """int_{-inf}^{inf} R(tau)^power d tau, by the closed forms of R."""
    a = V / L
    if kind == "u":
        return 2.0 * sigma ** (2 * power) / (power * a)
    # int_0^inf e^{-x}(1 - x/2) dx = 1/2;  int_0^inf e^{-2x}(1 - x/2)^2 dx = 5/16
    return 2.0 * sigma ** (2 * power) / a * (0.5 if power == 1 else 5.0 / 16.0)


@pytest.mark.parametrize("kind", ["u", "v", "w"])
def test_long_run_mean_and_variance(long_run, kind):
    """Within 4 standard errors of the estimates, which for a run of duration
    T are sqrt(int R / T) (mean) and sqrt(2 int R^2 / T) / sigma^2 (relative,
    variance): 1.9 %, 1.4 % and 0.6 % for u, v and w here."""
    p, turbulence, (x, y) = long_run
    sigma, L = p[f"sigma_{kind}"], p[f"L_{kind}"]
    samples, T = turbulence[kind], N_LONG * DT
    se_mean = math.sqrt(_integral_of_correlation(kind, sigma, L, p["airspeed"]) / T)
    se_var = math.sqrt(2.0 * _integral_of_correlation(kind, sigma, L, p["airspeed"], 2) / T) / sigma ** 2
    assert abs(samples.mean()) <= 4 * se_mean
    assert samples.var() / sigma ** 2 == pytest.approx(1.0, abs=4 * se_var)
    if kind == "u":  # the mean wind, in the world frame
        assert x.mean() == pytest.approx(p["mean_speed"] * math.cos(p["mean_direction"]), abs=4 * se_mean)
        assert y.mean() == pytest.approx(p["mean_speed"] * math.sin(p["mean_direction"]), abs=4 * se_mean)


@pytest.mark.parametrize("kind", ["u", "v", "w"])
def test_long_run_welch_spectrum_is_dryden(long_run, kind):
    """Welch's estimate (Hann, 164 s segments, 127 of them) averaged over
    log-spaced bands of at least 8 bins, against the Dryden spectrum with its
    aliases (the samples are 100 Hz; sum over f + k 100 Hz, |k| <= 500),
    from 0.02 Hz to 45 Hz: within 12 %, three standard errors of a band of 8
    bins of 127 averages (each bin about 9 %, neighbours correlated)."""
    p, turbulence, _ = long_run
    sigma, L, V = p[f"sigma_{kind}"], p[f"L_{kind}"], p["airspeed"]
    f, P = signal.welch(turbulence[kind], fs=1.0 / DT, window="hann", nperseg=NPERSEG, detrend=False)
    fs = 1.0 / DT
    k = np.arange(-500, 501)[:, None]
    # one-sided per Hz: 2 pi Phi(omega); aliases fold |f + k fs| onto f
    aliased = (2 * math.pi * dryden_psd(kind, sigma, L, V, 2 * math.pi * np.abs(f[None, :] + k * fs))).sum(axis=0)
    edges = np.geomspace(0.02, 45.0, 25)
    worst = 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (f >= lo) & (f < hi)
        if band.sum() < 8:
            continue
        ratio = P[band].mean() / aliased[band].mean()
        worst = max(worst, abs(ratio - 1.0))
    assert worst <= 0.12, worst
    # the estimate's total power is the variance
    assert np.trapezoid(P, f) / sigma ** 2 == pytest.approx(1.0, abs=0.08)


# -- the sequence -----------------------------------------------------------------------------
def test_same_seed_same_wind_other_seed_other_wind():
    def run(seed):
        field = WindField(mean_speed=5.0, mean_direction=math.pi, airspeed=8.0, turbulence_level=2,
                          altitude=10.0, noise_seed=seed)
        return [field.start()] + [field.advance(DT) for _ in range(500)]

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_no_turbulence_is_the_mean_wind_exactly():
    field = WindField(mean_speed=5.0, mean_direction=math.pi / 2, turbulence_level=0)
    for wind in [field.start()] + [field.advance(DT) for _ in range(100)]:
        assert wind == (5.0 * math.cos(math.pi / 2), 5.0, 0.0)


def test_another_step_size_discretizes_again():
    """A step of another size re-discretizes, consistently: two steps of dt/2
    compose to one of dt (Phi(dt) = Phi(dt/2)^2, Q_d(dt) = Phi Q_d Phi^T + Q_d at dt/2)."""
    field = WindField(custom_turbulence=True, sigma_u=1.0, sigma_v=1.0, sigma_w=1.0, L_u=10.0, L_v=7.0, L_w=3.0)
    field.start()
    full = [(np.array(f.Phi), np.array(f.Q_d)) for f in field.filters]
    field.advance(DT / 2)
    for f, (Phi, Q_d) in zip(field.filters, full):
        assert f.dt == DT / 2
        half_Phi, half_Q = np.array(f.Phi), np.array(f.Q_d)
        np.testing.assert_allclose(half_Phi @ half_Phi, Phi, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(half_Phi @ half_Q @ half_Phi.T + half_Q, Q_d, rtol=1e-12, atol=1e-18)
