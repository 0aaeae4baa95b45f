"""Tests of the thrust-driven swing EKF (fmus/ekf/model.py) against independent
references: a sympy Euler-Lagrange derivation of the swing equation, the
plant's own dynamics, scipy's DOP853 and its variational equations, central
finite differences, filterpy's ExtendedKalmanFilter and
Q_continuous_white_noise, and Monte Carlo consistency (NEES/NIS) on data from
the continuous model integrated by scipy."""
import math

import numpy as np
import pytest
import sympy as sp
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import ExtendedKalmanFilter
from scipy.integrate import solve_ivp
from scipy.stats import chi2

from fmus.checks import ModelInputError
from fmus.ekf.model import CableAngleEKF, process_noise, rk4_step, swing_gain
from fmus.plant.model import PlanarPlant


# -- 1. the swing equation ---------------------------------------------------------

def symbolic_swing_acceleration():
    """phi_ddot from the Lagrangian of quad (point mass), payload and its inertia."""
    t = sp.Symbol("t")
    m_Q, m_l, l, g, I_l, u1 = sp.symbols("m_Q m_l l g I_l u1", positive=True)
    theta = sp.Symbol("theta", real=True)
    x, z, phi = (sp.Function(n)(t) for n in ("x", "z", "phi"))
    r_Q = sp.Matrix([x, z])
    r_l = sp.Matrix([x - l * sp.sin(phi), z - l * sp.cos(phi)])
    v_Q, v_l = r_Q.diff(t), r_l.diff(t)
    L = (m_Q * v_Q.dot(v_Q) / 2 + m_l * v_l.dot(v_l) / 2 + I_l * phi.diff(t) ** 2 / 2
         - m_Q * g * z - m_l * g * r_l[1])
    force = sp.Matrix([u1 * sp.sin(theta), u1 * sp.cos(theta)])
    q = (x, z, phi)
    eqs = [sp.diff(L.diff(qi.diff(t)), t) - L.diff(qi) - force.dot(r_Q.diff(qi)) for qi in q]
    acc = sp.symbols("xdd zdd phidd")
    eqs = [e.subs({qi.diff(t, 2): a for qi, a in zip(q, acc)}) for e in eqs]
    solution = sp.solve(eqs, acc, dict=True)[0]
    return solution[acc[2]], (m_Q, m_l, l, I_l, u1, theta, phi)


def test_swing_gain_is_the_euler_lagrange_swing_equation():
    """phi_ddot = -k u1 sin(phi - theta) exactly (symbolically), with
    k = m_l l / (M J - (m_l l)^2), and k = 1/(m_Q l) for a point mass."""
    phidd, (m_Q, m_l, l, I_l, u1, theta, phi) = symbolic_swing_acceleration()
    k = swing_gain(m_Q, m_l, l, I_l)
    assert sp.simplify(sp.expand_trig(phidd + k * u1 * sp.sin(phi - theta))) == 0
    assert sp.simplify(swing_gain(m_Q, m_l, l, 0) - 1 / (m_Q * l)) == 0
    # Independent of g and of the quad's and swing's velocities.
    assert not phidd.free_symbols & {sp.Symbol("g", positive=True)}


def test_swing_equation_matches_the_plant():
    """At random states, inputs and parameters, the EKF's swing acceleration is
    the plant's phi_ddot."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        m_Q, m_l, l = rng.uniform(0.3, 3.0), rng.uniform(0.05, 2.0), rng.uniform(0.2, 3.0)
        I_l = rng.choice([0.0, rng.uniform(0.0, 0.3)])
        plant = PlanarPlant(m_Q=m_Q, m_l=m_l, l=l, I_l=I_l, cable_model=0)  # the rigid rod: any I_l
        phi, theta, phi_dot = rng.uniform(-1.5, 1.5), rng.uniform(-0.6, 0.6), rng.uniform(-4, 4)
        u1 = rng.uniform(0.0, 40.0)
        expected = plant.accelerations(phi, theta, phi_dot, u1, 0.3)[2]
        got = -swing_gain(m_Q, m_l, l, I_l) * u1 * math.sin(phi - theta)
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_prediction_follows_the_plant_in_open_loop():
    """Predictions alone (no update) track the plant's swing stepped with a
    held thrust and pitch torque for 2 s: the pitch, linear within a step in
    the filter, is quadratic in the plant, so the error is small, not zero."""
    plant = PlanarPlant()
    state = (0.0, 0.0, 0.4, 0.05, 0.0, 0.0, -0.3, 0.2)
    f = CableAngleEKF(phi_l_hat_0=state[2], phi_l_dot_hat_0=state[6])
    f.theta = state[3]
    worst = 0.0
    for k in range(200):
        u1, tau_y = 15.0 + 2.0 * math.sin(0.05 * k), 0.01 * math.cos(0.1 * k)
        state, _ = plant.step(state, u1, tau_y, 0.01)
        f.predict(0.01, u1, state[3])
        worst = max(worst, abs(f.m0 - state[2]), 0.1 * abs(f.m1 - state[6]))
    assert worst < 2e-5, worst


# -- 2. the discrete model and its linearization --------------------------------

CASES = [  # k, x0, x1, u1, theta_a, theta_b, dt
    (1.0 / 0.75, 0.4, -0.7, 14.7, 0.02, 0.05, 0.01),
    (2.5, -1.2, 3.0, 30.0, -0.3, -0.28, 0.01),
    (0.8, 0.0, 0.0, 10.0, 0.2, 0.2, 0.05),
    (1.0 / 0.75, 2.5, -1.0, 5.0, 0.0, -0.01, 0.002),
]
#: a pitch rate of -40 rad/s, far beyond any pitch loop: the Jacobian is still the step's
EXTREME = (1.0 / 0.75, 0.1, 0.2, 14.7, 0.3, -0.1, 0.01)


def reference_step(k, x0, x1, u1, ta, tb, dt):
    """DOP853 of the swing ODE with its variational equations: (x, F)."""
    def rhs(t, y):
        theta = ta + (tb - ta) * t / dt
        phi, phi_dot, a, b, c, d = y
        j = -k * u1 * math.cos(phi - theta)
        # d/dt F = A F, A = [[0, 1], [j, 0]]
        return [phi_dot, -k * u1 * math.sin(phi - theta), c, d, j * a, j * b]
    sol = solve_ivp(rhs, (0.0, dt), [x0, x1, 1.0, 0.0, 0.0, 1.0], method="DOP853", rtol=1e-13, atol=1e-15)
    return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)


@pytest.mark.parametrize("case", CASES)
def test_rk4_step_matches_dop853_and_its_variational_equations(case):
    k, x0, x1, u1, ta, tb, dt = case
    got = rk4_step(*case)
    x_ref, F_ref = reference_step(*case)
    # RK4's local error, O((omega dt)^5) in the step's natural scales: angle
    # A (with the pitch's change over the step), rate omega A, and the
    # Jacobian's entries scaled alike.
    omega = math.sqrt(k * u1)
    A = 1.0 + abs(x0) + abs(x1) / omega + abs(tb - ta) / (omega * dt)
    bound = 0.2 * (omega * dt) ** 5 * A + 1e-12
    assert np.all(np.abs(np.array(got[:2]) - x_ref) <= bound * np.array([1.0, omega]))
    scale = np.array([[1.0, 1.0 / omega], [omega, 1.0]])
    assert np.all(np.abs(np.reshape(got[2:], (2, 2)) - F_ref) <= bound * scale)


@pytest.mark.parametrize("case", CASES + [EXTREME])
def test_jacobian_is_the_derivative_of_the_step(case):
    """F equals central finite differences of the step itself (the map the
    filter propagates), to the differences' own error."""
    k, x0, x1, u1, ta, tb, dt = case
    F = np.reshape(rk4_step(*case)[2:], (2, 2))
    h = 1e-6
    for j in range(2):
        plus, minus = [x0, x1], [x0, x1]
        plus[j] += h
        minus[j] -= h
        column = (np.array(rk4_step(k, *plus, u1, ta, tb, dt)[:2])
                  - np.array(rk4_step(k, *minus, u1, ta, tb, dt)[:2])) / (2 * h)
        np.testing.assert_allclose(F[:, j], column, rtol=0, atol=1e-8)


def test_rk4_step_converges_at_fourth_order():
    k, x0, x1, u1, ta, _, _ = CASES[1]
    errors = []
    for dt in (0.02, 0.01):
        tb = ta + 2.0 * dt  # a pitch rate of 2 rad/s whatever the step
        x_ref, _ = reference_step(k, x0, x1, u1, ta, tb, dt)
        errors.append(np.abs(np.array(rk4_step(k, x0, x1, u1, ta, tb, dt)[:2]) - x_ref).max())
    assert 2 ** 4.5 <= errors[0] / errors[1] <= 2 ** 5.5  # local error O(dt^5)


@pytest.mark.parametrize("q_w,dt", [(1e-4, 0.01), (0.25, 0.01), (3.0, 0.37)])
def test_process_noise_is_filterpys_continuous_white_noise(q_w, dt):
    q00, q01, q11 = process_noise(q_w, dt)
    np.testing.assert_allclose([[q00, q01], [q01, q11]], Q_continuous_white_noise(2, dt, q_w),
                               rtol=1e-14, atol=0)


# -- 3. the filter against filterpy ---------------------------------------------

def test_filter_matches_filterpy_extended_kalman_filter():
    """The swing gain known (q_kappa = 0): on the same data mean and covariance
    equal filterpy's EKF to 1e-12 after every step (filterpy predicts with F and Q we hand it and with the
    nonlinear mean propagation overridden; it updates with H = [1, 0], HJacobian
    and Hx, in Joseph form)."""
    rng = np.random.default_rng(11)
    q_w, r_v, dt = 0.05, 0.01, 0.01
    m_Q, m_l, l, I_l = 1.2, 0.4, 0.9, 0.01
    k = swing_gain(m_Q, m_l, l, I_l)
    f = CableAngleEKF(m_Q=m_Q, m_l=m_l, l=l, I_l=I_l, q_w=q_w, q_kappa=0.0, r_v=r_v,
                      phi_l_hat_0=0.1, phi_l_dot_hat_0=-0.2, P_phi_l_0=0.5, P_phi_l_dot_0=2.0)
    ref = ExtendedKalmanFilter(dim_x=2, dim_z=1)
    ref.x = np.array([[0.1], [-0.2]])
    ref.P = np.diag([0.5, 2.0])
    ref.R = np.array([[r_v]])
    ref.Q = Q_continuous_white_noise(2, dt, q_w)
    H = np.array([[1.0, 0.0]])

    theta_prev, u1 = 0.03, 14.0
    y = 0.3 + 0.1 * rng.standard_normal()
    f.start(0.0, y, theta_prev, u1)
    ref.update(np.array([[y]]), HJacobian=lambda x: H, Hx=lambda x: H @ x)
    for n in range(500):
        t = n * dt
        theta, u1 = 0.2 * math.sin(2.0 * t) + 0.01 * rng.standard_normal(), 14.7 + 3.0 * math.sin(t)
        y = 0.4 * math.sin(3.0 * t) + 0.1 * rng.standard_normal()
        f.advance(t, dt, y, theta, u1)
        m0, m1, a, b, c, d = rk4_step(k, ref.x[0, 0], ref.x[1, 0], u1, theta_prev, theta, dt)
        ref.F = np.array([[a, b], [c, d]])
        ref.predict()  # x <- F x, P <- F P F' + Q
        ref.x = np.array([[m0], [m1]])  # the nonlinear mean, as filterpy's docs say to override
        ref.update(np.array([[y]]), HJacobian=lambda x: H, Hx=lambda x: H @ x)
        theta_prev = theta
        np.testing.assert_allclose([f.m0, f.m1], ref.x.ravel(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose([[f.P00, f.P01], [f.P01, f.P11]], ref.P, rtol=1e-12, atol=1e-15)
    assert f.phi_l_ddot_hat == pytest.approx(-k * u1 * math.sin(ref.x[0, 0] - theta), rel=1e-12)


# -- 4. consistency on data from the continuous model ----------------------------

def test_nees_and_nis_consistent_over_seeds():
    """200 runs: the true swing integrated by scipy (DOP853, all runs at once)
    under time-varying thrust and pitch, plus white acceleration noise of the
    filter's density (filterpy's Q); noisy measurements.  NEES at five times:
    the mean over runs lies in the chi2(2N)/N interval (99%, Bonferroni);
    NIS pooled over steps and runs lies in its 99% interval."""
    q_w, r_v, dt, k = 0.5, 0.01, 0.01, 1.0 / 0.75
    n_runs, n_steps = 200, 300
    x_mean, P0 = np.array([0.3, -0.5]), np.diag([0.02, 0.1])
    rng = np.random.default_rng(2024)
    Lq = np.linalg.cholesky(Q_continuous_white_noise(2, dt, q_w))
    x = x_mean + rng.standard_normal((n_runs, 2)) @ np.linalg.cholesky(P0).T
    thetas = [0.15 * math.sin(1.3 * n * dt) for n in range(n_steps + 1)]
    u1s = [14.7 + 4.0 * math.sin(0.7 * n * dt) for n in range(n_steps + 1)]
    filters = [CableAngleEKF(q_w=q_w, r_v=r_v, phi_l_hat_0=x_mean[0], phi_l_dot_hat_0=x_mean[1],
                             P_phi_l_0=P0[0, 0], P_phi_l_dot_0=P0[1, 1]) for _ in range(n_runs)]
    y = x[:, 0] + math.sqrt(r_v) * rng.standard_normal(n_runs)
    for j, f in enumerate(filters):
        f.start(0.0, y[j], thetas[0], u1s[0])
    check_at = (0, 5, 50, 150, n_steps)
    nees_mean, nis = {}, np.empty((n_steps, n_runs))

    def nees(n):
        e = [(x[j] - (f.m0, f.m1)) for j, f in enumerate(filters)]
        return np.mean([ej @ np.linalg.solve([[f.P00, f.P01], [f.P01, f.P11]], ej) for ej, f in zip(e, filters)])

    nees_mean[0] = nees(0)
    for n in range(n_steps):
        ta, tb, u1 = thetas[n], thetas[n + 1], u1s[n + 1]

        def rhs(t, flat):
            phi, phi_dot = flat[:n_runs], flat[n_runs:]
            theta = ta + (tb - ta) * t / dt
            return np.concatenate([phi_dot, -k * u1 * np.sin(phi - theta)])
        sol = solve_ivp(rhs, (0.0, dt), x.T.ravel(), method="DOP853", rtol=1e-10, atol=1e-12)
        x = sol.y[:, -1].reshape(2, n_runs).T + rng.standard_normal((n_runs, 2)) @ Lq.T
        y = x[:, 0] + math.sqrt(r_v) * rng.standard_normal(n_runs)
        for j, f in enumerate(filters):
            f.advance(n * dt, dt, y[j], tb, u1)
            nis[n, j] = f.innovation ** 2 / f.S
        if n + 1 in check_at:
            nees_mean[n + 1] = nees(n + 1)
    alpha = 0.01 / len(check_at)
    lo, hi = chi2.ppf([alpha / 2, 1 - alpha / 2], 2 * n_runs) / n_runs
    for n, value in nees_mean.items():
        assert lo <= value <= hi, (n, value, lo, hi)
    lo, hi = chi2.ppf([0.005, 0.995], nis.size) / nis.size
    assert lo <= nis.mean() <= hi, (nis.mean(), lo, hi)


def test_nees_detects_an_overconfident_filter():
    """The same check fails for a filter whose process noise is 100x too
    small: the consistency test above can fail."""
    f_true_q, r_v, dt, k = 0.5, 0.01, 0.01, 1.0 / 0.75
    rng = np.random.default_rng(5)
    Lq = np.linalg.cholesky(Q_continuous_white_noise(2, dt, f_true_q))
    total, n_runs = 0.0, 50
    for _ in range(n_runs):
        x = np.array([0.3, -0.5])
        f = CableAngleEKF(q_w=f_true_q / 100, r_v=r_v, phi_l_hat_0=0.3, phi_l_dot_hat_0=-0.5,
                          P_phi_l_0=1e-6, P_phi_l_dot_0=1e-6)
        f.start(0.0, x[0], 0.0, 14.7)
        for n in range(300):
            m0, m1 = rk4_step(k, x[0], x[1], 14.7, 0.0, 0.0, dt)[:2]
            x = np.array([m0, m1]) + Lq @ rng.standard_normal(2)
            f.advance(n * dt, dt, x[0] + math.sqrt(r_v) * rng.standard_normal(), 0.0, 14.7)
        e = x - (f.m0, f.m1)
        total += e @ np.linalg.solve([[f.P00, f.P01], [f.P01, f.P11]], e)
    assert total / n_runs > chi2.ppf(0.999, 2 * n_runs) / n_runs


# -- 5. bad input -------------------------------------------------------------------

@pytest.mark.parametrize("name,value", [
    ("l", 0.0), ("l", -1.0), ("m_Q", 0.0), ("m_Q", -2.0), ("r_v", 0.0), ("r_v", -0.01),
    ("q_w", -1e-6), ("m_l", -0.1), ("I_l", -0.1), ("l", math.nan), ("q_w", math.inf),
    ("P_phi_l_0", -1.0), ("phi_l_hat_0", math.nan),
])
def test_invalid_parameter_is_rejected_by_name(name, value):
    with pytest.raises(ModelInputError, match=rf"^{name} must .*got {value!r}$"):
        CableAngleEKF(**{name: value})


def test_massless_payload_is_rejected():
    with pytest.raises(ModelInputError, match=r"^m_l and I_l are both 0"):
        CableAngleEKF(m_l=0.0, I_l=0.0)


@pytest.mark.parametrize("name", ["phi_l_meas", "theta", "u1"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_rejected_by_name(name, value):
    f = CableAngleEKF()
    f.start(0.0, 0.1, 0.0, 14.7)
    inputs = {**dict(phi_l_meas=0.1, theta=0.0, u1=14.7), name: value}
    with pytest.raises(ModelInputError, match=rf"^{name} must be finite, got {value!r}$"):
        f.advance(0.0, 0.01, **inputs)
    g = CableAngleEKF()
    with pytest.raises(ModelInputError, match=rf"^{name} must be finite, got {value!r}$"):
        g.start(0.0, **inputs)


# -- 6. the swing gain estimated (q_kappa > 0) ------------------------------------

@pytest.mark.parametrize("case", CASES + [EXTREME])
def test_sensitivity_to_k_is_the_derivative_of_the_step(case):
    k, x0, x1, u1, ta, tb, dt = case
    got = rk4_step(*case, with_k=True)
    assert got[:6] == rk4_step(*case)  # the same step
    h = 1e-6 * k
    column = (np.array(rk4_step(k + h, x0, x1, u1, ta, tb, dt)[:2])
              - np.array(rk4_step(k - h, x0, x1, u1, ta, tb, dt)[:2])) / (2 * h)
    np.testing.assert_allclose(got[6:], column, rtol=1e-7, atol=1e-10)


def test_kappa_filter_matches_filterpy_extended_kalman_filter():
    """kappa = k / k_model a third state (random walk): mean and covariance
    equal filterpy's EKF with F = [[a, b, e], [c, d, f], [0, 0, 1]] to 1e-12."""
    rng = np.random.default_rng(12)
    q_w, q_kappa, r_v, dt = 0.05, 0.01, 0.01, 0.01
    f = CableAngleEKF(q_w=q_w, q_kappa=q_kappa, r_v=r_v, phi_l_hat_0=0.1, P_phi_l_0=0.5, P_phi_l_dot_0=2.0)
    k_model = f.k_model
    ref = ExtendedKalmanFilter(dim_x=3, dim_z=1)
    ref.x = np.array([[0.1], [0.0], [1.0]])
    ref.P = np.diag([0.5, 2.0, 0.25])
    ref.R = np.array([[r_v]])
    ref.Q = np.zeros((3, 3))
    ref.Q[:2, :2] = Q_continuous_white_noise(2, dt, q_w)
    ref.Q[2, 2] = q_kappa * dt
    H = np.array([[1.0, 0.0, 0.0]])
    theta_prev, u1 = 0.0, 14.0
    y = 0.3 + 0.1 * rng.standard_normal()
    f.start(0.0, y, theta_prev, u1)
    ref.update(np.array([[y]]), HJacobian=lambda x: H, Hx=lambda x: H @ x)
    for n in range(400):
        t = n * dt
        theta, u1 = 0.2 * math.sin(2.0 * t), 14.7 + 3.0 * math.sin(t)
        y = 0.4 * math.cos(4.0 * t) + 0.1 * rng.standard_normal()
        f.advance(t, dt, y, theta, u1)
        kappa = ref.x[2, 0]
        m0, m1, a, b, c, d, e, g = rk4_step(kappa * k_model, ref.x[0, 0], ref.x[1, 0], u1, theta_prev, theta, dt,
                                            with_k=True)
        ref.F = np.array([[a, b, e * k_model], [c, d, g * k_model], [0.0, 0.0, 1.0]])
        ref.predict()
        ref.x = np.array([[m0], [m1], [kappa]])
        ref.update(np.array([[y]]), HJacobian=lambda x: H, Hx=lambda x: H @ x)
        theta_prev = theta
        np.testing.assert_allclose([f.m0, f.m1, f.kappa], ref.x.ravel(), rtol=1e-12, atol=1e-12)
        P = [[f.P00, f.P01, f.P02], [f.P01, f.P11, f.P12], [f.P02, f.P12, f.P22]]
        np.testing.assert_allclose(P, ref.P, rtol=1e-12, atol=1e-14)
    assert f.k == f.kappa * k_model


def test_kappa_converges_to_the_plants_swing_gain():
    """Driven like the plant (the swing equation with k = 0.8 k_model and
    measured with noise), the estimated kappa goes to 0.8."""
    rng = np.random.default_rng(3)
    f = CableAngleEKF(q_kappa=1e-4)
    k_true = 0.8 * f.k_model
    x = [0.5, 0.0]
    f.start(0.0, x[0], 0.0, 14.7)
    for n in range(3000):
        theta, u1 = 0.1 * math.sin(0.5 * n * 0.01), 14.7
        x = list(rk4_step(k_true, x[0], x[1], u1, 0.1 * math.sin(0.5 * (n - 1) * 0.01) if n else 0.0, theta, 0.01)[:2])
        f.advance(n * 0.01, 0.01, x[0] + 0.1 * rng.standard_normal(), theta, u1)
    assert f.kappa == pytest.approx(0.8, abs=0.02)
