"""Tests of the swing-angle CDKF (fmus/estimator/model.py) against independent
references: filterpy's van Loan discretization and KalmanFilter, scipy's expm,
ODE integration and discrete algebraic Riccati solver, and Monte Carlo
consistency (NEES/NIS) on data drawn from the filter's own model."""
import math

import numpy as np
import pytest
from filterpy.common import van_loan_discretization
from filterpy.kalman import KalmanFilter
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_discrete_are
from scipy.stats import binom, chi2

from fmus.checks import ModelInputError
from fmus.estimator.model import CableAngleCDKF, discretize
from helpers import bad_value_pattern

H = np.array([[1.0, 0.0]])


def A_of(g, l):
    return np.array([[0.0, 1.0], [-g / l, 0.0]])


def reference_discretization(g, l, q_w, dt):
    """(Phi, Q_d) from filterpy's van Loan method (noise scaled into G)."""
    G = np.array([[0.0], [math.sqrt(q_w)]])
    return van_loan_discretization(A_of(g, l), G, dt)


def mean_cov(f):
    return np.array([f.m0, f.m1]), np.array([[f.P00, f.P01], [f.P01, f.P11]])


# -- 1. discretize -------------------------------------------------------------

DISCRETIZE_CASES = [
    (9.81, 0.75, 0.25, 0.01),
    (9.81, 0.75, 0.25, 0.1),
    (9.81, 0.75, 0.25, 1.0),
    (9.81, 0.75, 0.25, 5.0),
    (1.62, 3.0, 2.0, 0.1),
    (9.81, 0.2, 0.01, 0.37),
    (9.81, 10.0, 0.0, 0.05),
    (9.81, 0.75, 0.25, 1e-3),
]


@pytest.mark.parametrize("g,l,q_w,dt", DISCRETIZE_CASES)
def test_discretize_matches_filterpy_van_loan_and_scipy_expm(g, l, q_w, dt):
    """Phi equals expm(A dt) and filterpy's Phi; Q_d equals filterpy's van Loan Q."""
    Phi, Qd = (np.array(m) for m in discretize(g, l, q_w, dt))
    Phi_ref, Qd_ref = reference_discretization(g, l, q_w, dt)
    np.testing.assert_allclose(Phi, expm(A_of(g, l) * dt), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Phi, Phi_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Qd, Qd_ref, rtol=1e-12, atol=1e-12)
    # Normwise relative, so that the test bites when Q_d itself is tiny.
    scale = max(np.abs(Qd_ref).max(), 1e-300)
    assert np.abs(Qd - Qd_ref).max() <= 1e-12 * scale


@pytest.mark.parametrize("dt", [1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0])
def test_discretize_q00_relative_accuracy_small_dt(dt):
    """Q_d[0][0] = q/(4w^3)(x - sin x), x = 2 w dt, matches its Taylor series
    entrywise (the closed form cancels as w dt -> 0; error ~ eps/(w dt)^2)."""
    g, l, q_w = 9.81, 0.75, 0.25
    w = math.sqrt(g / l)
    x = 2.0 * w * dt
    series, term, k = 0.0, x, 1
    while True:  # x - sin x = sum_{k>=1} (-1)^(k+1) x^(2k+1)/(2k+1)!
        term *= x * x / ((2 * k) * (2 * k + 1))
        series += term if k % 2 else -term
        if abs(term) < 1e-20 * abs(series):
            break
        k += 1
    ref = q_w / (4.0 * w ** 3) * series
    q00 = discretize(g, l, q_w, dt)[1][0][0]
    rel = max(1e-12, 4.0 * np.finfo(float).eps / (w * dt) ** 2)
    assert q00 == pytest.approx(ref, rel=rel, abs=0.0)


# -- 2. continuous propagation ------------------------------------------------

@pytest.mark.parametrize("dt", [0.01, 0.1, 1.0])
def test_predict_matches_integrated_mean_and_riccati_odes(dt):
    """predict(dt) equals solve_ivp of m' = A m and P' = A P + P A^T + G q G^T."""
    g, l, q_w = 9.81, 0.75, 0.25
    A = A_of(g, l)
    GQG = np.array([[0.0, 0.0], [0.0, q_w]])
    f = CableAngleCDKF(g=g, l=l, q_w=q_w, phi_l_hat_0=0.3, phi_l_dot_hat_0=-0.7,
                       P_phi_l_0=0.2, P_phi_l_dot_0=0.5)
    f.P01 = 0.1  # a correlated prior, so the cross terms are exercised
    m_init, P_init = mean_cov(f)

    def rhs(_t, z):
        m, P = z[:2], z[2:].reshape(2, 2)
        return np.concatenate([A @ m, (A @ P + P @ A.T + GQG).ravel()])

    sol = solve_ivp(rhs, (0.0, dt), np.concatenate([m_init, P_init.ravel()]),
                    method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    m_ref, P_ref = sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)

    f.predict(dt)
    m, P = mean_cov(f)
    np.testing.assert_allclose(m, m_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(P, P_ref, rtol=1e-9, atol=1e-9)


# -- 3. the whole filter against filterpy -------------------------------------

def simulated_measurements(rng, n, dt, g=9.81, l=0.75, amp=0.3, r_v=0.01):
    t = np.arange(n + 1) * dt
    w = math.sqrt(g / l)
    return amp * np.cos(w * t + 0.4) + math.sqrt(r_v) * rng.standard_normal(n + 1)


def make_filterpy(x0, P0, r_v):
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.x = np.array(x0, dtype=float).reshape(2, 1)
    kf.P = np.array(P0, dtype=float)
    kf.H = H.copy()
    kf.R = np.array([[r_v]])
    return kf


def test_filter_matches_filterpy_kalmanfilter_fixed_step():
    """start/advance (update every step) track filterpy's KalmanFilter with
    F, Q from van Loan over 2500 steps: means and covariances to 1e-12."""
    g, l, q_w, r_v, dt, n = 9.81, 0.75, 0.25, 0.01, 0.01, 2500
    rng = np.random.default_rng(1)
    y = simulated_measurements(rng, n, dt, g, l, r_v=r_v)
    f = CableAngleCDKF(g=g, l=l, q_w=q_w, r_v=r_v, update_period=dt,
                       phi_l_hat_0=0.1, phi_l_dot_hat_0=-0.2,
                       P_phi_l_0=0.5, P_phi_l_dot_0=2.0)
    kf = make_filterpy([0.1, -0.2], np.diag([0.5, 2.0]), r_v)
    kf.F, kf.Q = reference_discretization(g, l, q_w, dt)

    f.start(0.0, y[0])
    kf.update(y[0])
    worst_m = worst_P = 0.0
    for k in range(1, n + 1):
        f.advance((k - 1) * dt, dt, y[k])
        kf.predict()
        kf.update(y[k])
        m, P = mean_cov(f)
        worst_m = max(worst_m, np.abs(m - kf.x.ravel()).max())
        worst_P = max(worst_P, np.abs(P - kf.P).max())
    assert worst_m < 1e-12, worst_m
    assert worst_P < 1e-12, worst_P


def test_filter_matches_filterpy_kalmanfilter_varying_step():
    """predict/update with randomly varying dt (exercising the per-dt cache)
    agree with filterpy, fresh van Loan matrices each step, to 1e-12."""
    g, l, q_w, r_v, n = 1.62, 2.0, 1.0, 0.04, 2000
    rng = np.random.default_rng(2)
    dts = rng.choice([0.005, 0.01, 0.02, 0.037], size=n)
    y = 0.4 * rng.standard_normal(n + 1)
    f = CableAngleCDKF(g=g, l=l, q_w=q_w, r_v=r_v, P_phi_l_0=1.0, P_phi_l_dot_0=1.0)
    kf = make_filterpy([0.0, 0.0], np.eye(2), r_v)
    f.update(y[0])
    kf.update(y[0])
    worst_m = worst_P = 0.0
    for k in range(n):
        F, Q = reference_discretization(g, l, q_w, dts[k])
        f.predict(float(dts[k]))
        kf.predict(F=F, Q=Q)
        m, P = mean_cov(f)
        worst_m = max(worst_m, np.abs(m - kf.x.ravel()).max())
        worst_P = max(worst_P, np.abs(P - kf.P).max())
        f.update(y[k + 1])
        kf.update(y[k + 1])
        m, P = mean_cov(f)
        worst_m = max(worst_m, np.abs(m - kf.x.ravel()).max())
        worst_P = max(worst_P, np.abs(P - kf.P).max())
    assert worst_m < 1e-12, worst_m
    assert worst_P < 1e-12, worst_P


# -- 4. consistency on data from the filter's own model -----------------------

def simulate_runs(rng, n_runs, n_steps, g, l, q_w, r_v, dt, x_mean, P0):
    """Exact discrete-time samples: x_{k+1} = Phi x_k + w_k, y_k = x_k[0] + v_k."""
    Phi, Qd = reference_discretization(g, l, q_w, dt)
    Lq, L0 = np.linalg.cholesky(Qd), np.linalg.cholesky(P0)
    x = np.empty((n_steps + 1, n_runs, 2))
    x[0] = np.asarray(x_mean) + rng.standard_normal((n_runs, 2)) @ L0.T
    for k in range(n_steps):
        x[k + 1] = x[k] @ Phi.T + rng.standard_normal((n_runs, 2)) @ Lq.T
    y = x[:, :, 0] + math.sqrt(r_v) * rng.standard_normal((n_steps + 1, n_runs))
    return x, y


def nees(f, x_true):
    m, P = mean_cov(f)
    e = x_true - m
    return float(e @ np.linalg.solve(P, e))


def test_nees_and_nis_consistent_on_own_model():
    """200 runs sampled from the model.  NEES: the mean over runs at six times
    lies in the chi2(2N)/N interval (99% family-wise, Bonferroni).  NIS: pooled
    over all steps and runs it lies in the 99% chi2(NK)/(NK) interval, and the
    per-time means leave their 95% chi2(N)/N interval about 5% of the time
    (innovations of a consistent filter are white, hence independent)."""
    g, l, q_w, r_v, dt = 9.81, 0.75, 0.25, 0.01, 0.01
    n_runs, n_steps = 200, 300
    x_mean, P0 = np.array([0.2, -0.5]), np.diag([0.05, 0.3])
    rng = np.random.default_rng(12345)
    x, y = simulate_runs(rng, n_runs, n_steps, g, l, q_w, r_v, dt, x_mean, P0)

    check_at = (0, 1, 5, 50, 150, n_steps)
    nees_sum = {k: 0.0 for k in check_at}
    nis = np.empty((n_steps, n_runs))
    for j in range(n_runs):
        f = CableAngleCDKF(g=g, l=l, q_w=q_w, r_v=r_v, update_period=dt,
                           phi_l_hat_0=x_mean[0], phi_l_dot_hat_0=x_mean[1],
                           P_phi_l_0=P0[0, 0], P_phi_l_dot_0=P0[1, 1])
        f.start(0.0, y[0, j])
        nees_sum[0] += nees(f, x[0, j])
        for k in range(1, n_steps + 1):
            f.predict(dt)
            nis[k - 1, j] = (y[k, j] - f.m0) ** 2 / (f.P00 + r_v)
            f.update(y[k, j])
            if k in nees_sum:
                nees_sum[k] += nees(f, x[k, j])

    alpha = 0.01 / len(check_at)
    lo, hi = chi2.ppf([alpha / 2, 1 - alpha / 2], 2 * n_runs) / n_runs
    for k, s in nees_sum.items():
        assert lo <= s / n_runs <= hi, (k, s / n_runs, lo, hi)

    dof = nis.size
    lo, hi = chi2.ppf([0.005, 0.995], dof) / dof
    assert lo <= nis.mean() <= hi, (nis.mean(), lo, hi)

    lo, hi = chi2.ppf([0.025, 0.975], n_runs) / n_runs
    per_time = nis.mean(axis=1)
    outside = int(np.sum((per_time < lo) | (per_time > hi)))
    assert outside <= binom.ppf(0.995, n_steps, 0.05), outside


def test_nees_consistent_with_advance_schedule():
    """Driven by start/advance with dt = 0.01 and update_period = 0.03, the
    mean NEES after updates lies in the 99% chi2(2N)/N interval."""
    g, l, q_w, r_v, dt = 9.81, 0.5, 1.0, 0.02, 0.01
    n_runs, n_steps = 200, 300
    x_mean, P0 = np.array([-0.1, 0.3]), np.diag([0.1, 0.5])
    rng = np.random.default_rng(777)
    x, y = simulate_runs(rng, n_runs, n_steps, g, l, q_w, r_v, dt, x_mean, P0)
    check_at = (3, 30, 150, 299)  # calls k with k % 3 == 0 carry an update
    nees_sum = {k: 0.0 for k in check_at}
    for j in range(n_runs):
        f = CableAngleCDKF(g=g, l=l, q_w=q_w, r_v=r_v, update_period=0.03,
                           phi_l_hat_0=x_mean[0], phi_l_dot_hat_0=x_mean[1],
                           P_phi_l_0=P0[0, 0], P_phi_l_dot_0=P0[1, 1])
        f.start(0.0, y[0, j])
        for k in range(1, n_steps + 1):
            f.advance((k - 1) * dt, dt, y[k, j])
            if k in nees_sum:
                nees_sum[k] += nees(f, x[k, j])
    lo, hi = chi2.ppf([0.005, 0.995], 2 * n_runs) / n_runs
    for k, s in nees_sum.items():
        assert lo <= s / n_runs <= hi, (k, s / n_runs, lo, hi)


# -- 5. update schedule --------------------------------------------------------

class CountingCDKF(CableAngleCDKF):
    """Records the index of the advance call during which update ran."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.call = -1
        self.updated_at = []

    def update(self, phi_l_meas):
        self.updated_at.append(self.call)
        super().update(phi_l_meas)


def test_update_every_second_call_when_period_is_two_steps():
    """update_period = 0.02, dt = 0.01: advance equals predict, predict, update
    (bit for bit), and updates fall on every second call up to t = 100 s."""
    dt, n = 0.01, 10000
    rng = np.random.default_rng(3)
    y = 0.2 * rng.standard_normal(n + 1)
    f = CountingCDKF(update_period=0.02)
    ref = CableAngleCDKF(update_period=0.02)
    f.start(0.0, y[0])
    ref.update(y[0])
    for k in range(1, n + 1):
        f.call = k
        f.advance((k - 1) * dt, dt, y[k])
        ref.predict(dt)
        if k % 2 == 0:
            ref.update(y[k])
        if k <= 50 or k % 1000 == 0:
            assert mean_cov(f)[0].tolist() == mean_cov(ref)[0].tolist(), k
            assert mean_cov(f)[1].tolist() == mean_cov(ref)[1].tolist(), k
    assert f.updated_at == [-1] + list(range(2, n + 1, 2))


@pytest.mark.parametrize("clock", ["k_times_dt", "accumulated", "offset_start"])
def test_update_every_call_when_period_equals_step(clock):
    """update_period = dt = 0.01: each of 10000 advance calls updates, whether
    t = k*dt, t is accumulated by t += dt, or the start time is 0.3 s."""
    dt, n = 0.01, 10000
    rng = np.random.default_rng(4)
    y = 0.2 * rng.standard_normal(n + 1)
    f = CountingCDKF(update_period=dt)
    ref = CableAngleCDKF(update_period=dt)
    t0 = 0.3 if clock == "offset_start" else 0.0
    f.start(t0, y[0])
    ref.update(y[0])
    t = t0
    for k in range(1, n + 1):
        if clock == "k_times_dt":
            t = (k - 1) * dt
        elif clock == "offset_start":
            t = t0 + (k - 1) * dt
        f.call = k
        f.advance(t, dt, y[k])
        if clock == "accumulated":
            t += dt
        ref.predict(dt)
        ref.update(y[k])
    assert f.updated_at == [-1] + list(range(1, n + 1))
    assert mean_cov(f)[0].tolist() == mean_cov(ref)[0].tolist()
    assert mean_cov(f)[1].tolist() == mean_cov(ref)[1].tolist()


# -- 6. steady state -----------------------------------------------------------

@pytest.mark.parametrize("g,l,q_w,r_v,dt,period", [
    (9.81, 0.75, 0.25, 0.01, 0.01, 0.01),
    (9.81, 0.75, 0.25, 0.01, 0.01, 0.02),
    (1.62, 3.0, 2.0, 0.001, 0.05, 0.05),
    (9.81, 0.3, 0.05, 0.1, 0.02, 0.06),
])
def test_covariance_converges_to_dare_solution(g, l, q_w, r_v, dt, period):
    """After many advance calls the prior and posterior covariances equal the
    solve_discrete_are solution (a = Phi^T, b = H^T) over one update period."""
    f = CableAngleCDKF(g=g, l=l, q_w=q_w, r_v=r_v, update_period=period,
                       P_phi_l_0=3.0, P_phi_l_dot_0=0.1)
    steps_per_update = round(period / dt)
    n = 6000 * steps_per_update
    f.start(0.0, 0.0)
    for k in range(1, n + 1):
        f.advance((k - 1) * dt, dt, 0.0)
    _, P_post = mean_cov(f)
    for _ in range(steps_per_update):
        f.predict(dt)
    _, P_prior = mean_cov(f)

    Phi, Qd = reference_discretization(g, l, q_w, period)
    X = solve_discrete_are(Phi.T, H.T, Qd, np.array([[r_v]]))
    X_post = X - X @ H.T @ H @ X / (X[0, 0] + r_v)
    np.testing.assert_allclose(P_prior, X, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(P_post, X_post, rtol=1e-9, atol=1e-12)


# -- 7. parameters and the acceleration output ----------------------------------

@pytest.mark.parametrize("name,value", [
    ("g", 0.0), ("g", -9.81), ("g", math.nan), ("g", math.inf),
    ("l", 0.0), ("l", -0.5), ("l", math.nan),
    ("q_w", -0.1), ("q_w", math.nan), ("q_w", math.inf),
    ("r_v", 0.0), ("r_v", -0.01), ("r_v", math.nan),
    ("update_period", 0.0), ("update_period", -0.01), ("update_period", math.nan),
    ("phi_l_hat_0", math.nan), ("phi_l_hat_0", math.inf),
    ("phi_l_dot_hat_0", math.nan), ("phi_l_dot_hat_0", -math.inf),
    ("P_phi_l_0", -1.0), ("P_phi_l_0", math.nan),
    ("P_phi_l_dot_0", -1e-9), ("P_phi_l_dot_0", math.inf),
])
def test_invalid_parameter_raises_model_input_error_naming_it(name, value):
    """Each invalid parameter raises ModelInputError whose message starts with
    the parameter's name and gives its value."""
    with pytest.raises(ModelInputError, match=bad_value_pattern(name, value)) as info:
        CableAngleCDKF(**{name: value})
    assert isinstance(info.value, ValueError)


def test_boundary_parameters_are_accepted():
    """q_w = 0 and zero prior variances are valid (>= 0)."""
    f = CableAngleCDKF(q_w=0.0, P_phi_l_0=0.0, P_phi_l_dot_0=0.0)
    f.predict(0.01)
    assert (f.P00, f.P01, f.P11) == (0.0, 0.0, 0.0)


def test_phi_l_ddot_hat_is_linear_pendulum_acceleration():
    """phi_l_ddot_hat = -(g/l) m0, also after predict and update."""
    f = CableAngleCDKF(g=9.7, l=1.3, phi_l_hat_0=0.25)
    assert f.phi_l_ddot_hat == pytest.approx(-(9.7 / 1.3) * 0.25, rel=1e-15)
    f.predict(0.1)
    f.update(0.05)
    assert f.phi_l_ddot_hat == pytest.approx(-(9.7 / 1.3) * f.m0, rel=1e-15)
