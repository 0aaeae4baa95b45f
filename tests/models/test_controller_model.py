"""Tests of the payload controller (fmus/controller/model.py).

Every check compares against a reference that does not come from the code
under test: the paper's targets, a Lyapunov function derived by hand, the
plant's own equations of motion, scipy (solve_ivp, expm, quad, lsim) and
closed forms.  Fixed seeds throughout.
"""
import functools
import math

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import quad, solve_ivp
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

from pure_models import COLUMNS, run_inprocess  # noqa: E402
from fmus.checks import ModelInputError  # noqa: E402
from fmus.controller.model import DEFAULTS, PayloadController, Reference  # noqa: E402
from fmus.plant.model import PlanarPlant  # noqa: E402
from fmus.trajectories import shaped_ramp, shaped_step  # noqa: E402
from helpers import assert_meets_case, bad_value_pattern, rigid_if_inertia, rms  # noqa: E402

COL = {name: i for i, name in enumerate(COLUMNS)}
DEG = math.pi / 180.0
CASE1 = (30.0, {"plant": {"phi_l_0": math.radians(30.0)}})
CASE2 = (100.0, {"trajectory": {"vx_cruise": 3.0, "t_hover": 50.0}})
REST = (0.0,) * 8  # meas at rest at the origin, zero swing


def window(out, t0, t1=math.inf):
    t = out[:, COL["time"]]
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def with_params(case, plant=None, controller=None):
    stop, params = case
    params = {k: dict(v) for k, v in params.items()}
    if plant:
        params.setdefault("plant", {}).update(plant)
    if controller:
        params.setdefault("controller", {}).update(controller)
    return stop, params


@functools.lru_cache(maxsize=None)
def _run_cached(key, estimator, step_size=0.01):
    stop, params = key
    params = {grp: dict(items) for grp, items in params}
    return run_inprocess(stop, params, step_size=step_size, estimator=estimator)


def run(case, estimator="cdkf", step_size=0.01):
    stop, params = case
    key = (stop, tuple(sorted((g, tuple(sorted(p.items()))) for g, p in params.items())))
    return _run_cached(key, estimator, step_size)


# -- the cases' bounds (cosim/cases.py), on the pure models' loop ---------------------
def assert_case(name, out):
    assert np.all(np.isfinite(out))
    return assert_meets_case(name, (COLUMNS, out))


# -- 1. closed loop on the pure models -------------------------------------------
@pytest.mark.parametrize("estimator", ["cdkf", "truth"])
def test_case1_meets_targets(estimator):
    """Case 1 (released at 30 deg): swing damped, quad holds position, with the
    CDKF estimate and with the true swing fed back."""
    assert_case("case1", run(CASE1, estimator))


@pytest.mark.parametrize("estimator", ["cdkf", "truth"])
def test_case2_meets_targets(estimator):
    """Case 2 (3 m/s cruise, hover at t = 50 s): cruise speed, low swing during
    cruise and after stopping, stops at 150 m."""
    out = run(CASE2, estimator)
    assert out[-1, COL["time"]] == pytest.approx(100.0)
    assert_case("case2", out)


def test_case1_monte_carlo_over_noise_seeds():
    """Every one of 10 sensor-noise seeds meets all the case-1 bounds (the
    default seed is not a lucky one)."""
    worst = {}
    for seed in range(1, 11):
        for metric, value, _ in assert_case("case1", run(with_params(CASE1, plant={"noise_seed": seed}))):
            worst[metric.label] = max(worst.get(metric.label, -math.inf), value)
    print("case-1 Monte Carlo worst:", worst)


def test_case2_monte_carlo_over_noise_seeds():
    """Five noise seeds of case 2 all meet the case-2 bounds."""
    for seed in range(1, 6):
        assert_case("case2", run(with_params(CASE2, plant={"noise_seed": seed})))


# -- 2. why the swing term exists --------------------------------------------------
def _perfect_pitch_run(k_swing, stop=30.0, phi0=math.radians(30.0)):
    """Real plant, real controller, pitch slaved to theta_d (the design's
    perfect inner loop), integrated with solve_ivp."""
    plant = PlanarPlant()
    ctrl = PayloadController(k_swing=k_swing, theta_max=1.5)
    ctrl.start(0.0, REST)  # reference at rest at the origin for all t

    def rhs(_t, y):
        x, z, vx, vz, phi, phi_dot = y
        meas = [x, z, vx, vz, 0.0, 0.0, phi, phi_dot]
        _, _, theta_d = ctrl.control(0.0, meas)
        meas[4] = theta_d
        u1, _, _ = ctrl.control(0.0, meas)
        ax, az, aphi, _ = plant.accelerations(phi, theta_d, phi_dot, u1, 0.0)
        return [vx, vz, ax, az, phi_dot, aphi]

    t = np.linspace(0.0, stop, 3001)
    sol = solve_ivp(rhs, (0.0, stop), [0, 0, 0, 0, phi0, 0], method="DOP853",
                    rtol=1e-10, atol=1e-12, t_eval=t)
    assert sol.success
    return t, sol.y


def test_literal_pd_leaves_swing_undamped_with_perfect_pitch():
    """With the pitch loop the design assumes (theta = theta_d), the paper's PD
    (k_swing = 0) cancels the cable force exactly, so the quad never moves and
    the pendulum keeps its energy: the swing is not damped at all.  The default
    k_swing brings it below 2 deg RMS over 20-30 s."""
    g, l = DEFAULTS["g"], DEFAULTS["l"]
    t, y = _perfect_pitch_run(0.0)
    x, z, _, _, phi, phi_dot = y
    energy = l * phi_dot ** 2 / 2 + g * (1 - np.cos(phi))
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-6
    assert np.max(np.abs(x)) < 1e-6 and np.max(np.abs(z)) < 1e-6
    late = t >= 20.0
    assert rms(phi[late]) / DEG > 5.0

    t, y = _perfect_pitch_run(DEFAULTS["k_swing"])
    assert rms(y[4][t >= 20.0]) / DEG < 2.0


def test_swing_term_damps_regardless_of_pitch_loop_speed():
    """In the full sampled loop with the true swing, the literal PD's swing decay
    comes only from incidental inner-loop lag: with a faster command filter
    (omega_cmd = 40) the swing stays above 5 deg RMS over 20-30 s, whereas the
    default k_swing keeps it below 2 deg for every omega_cmd from 10 to 50."""
    out = run(with_params(CASE1, controller={"k_swing": 0.0, "omega_cmd": 40.0}), "truth")
    assert rms(out[window(out, 20.0), COL["plant.phi_l"]]) / DEG > 5.0
    for w in (10.0, 20.0, 30.0, 40.0, 50.0):
        out = run(with_params(CASE1, controller={"omega_cmd": w}), "truth")
        assert rms(out[window(out, 20.0), COL["plant.phi_l"]]) / DEG < 2.0, w


# -- 3. Lyapunov property and exact cancellation -----------------------------------
@pytest.mark.parametrize("gains", [
    (DEFAULTS["kp_x"], DEFAULTS["kd_x"], DEFAULTS["k_swing"]), (2.0, 1.0, 1.0), (0.5, 3.0, 0.2)])
@pytest.mark.parametrize("y0", [
    (0.0, 0.0, math.radians(30.0), 0.0), (0.5, -0.3, -0.35, 0.4), (0.0, 0.0, math.radians(80.0), 0.0)])
def test_lyapunov_function_decreases_to_zero(gains, y0):
    """Idealized loop (x_ddot = u_x, point-mass pendulum, reference at rest):
    V = vx^2/2 + k_swing (l phi_dot^2/2 + g (1 - cos phi)) + kp_x xi^2/2 never
    increases and goes to 0, for large swings and other positive gains too."""
    kp, kd, ks = gains
    g, l = DEFAULTS["g"], DEFAULTS["l"]

    def rhs(_t, y):
        x, vx, phi, phi_dot = y
        xi = x + ks * math.sin(phi)
        xi_dot = vx + ks * math.cos(phi) * phi_dot
        u_x = -kp * xi - kd * xi_dot
        return [vx, u_x, phi_dot, (u_x * math.cos(phi) - g * math.sin(phi)) / l]

    t = np.linspace(0.0, 60.0, 6001)
    sol = solve_ivp(rhs, (0.0, 60.0), y0, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=t)
    assert sol.success
    x, vx, phi, phi_dot = sol.y
    xi = x + ks * np.sin(phi)
    V = vx ** 2 / 2 + ks * (l * phi_dot ** 2 / 2 + g * (1 - np.cos(phi))) + kp * xi ** 2 / 2
    assert V[0] > 0.1
    assert np.max(np.diff(V)) <= 1e-9 * V[0]
    assert V[-1] <= 1e-8 * V[0]
    assert np.all(V[500::500][1:] < V[500::500][:-1])  # strictly lower every 5 s


@pytest.mark.parametrize("model", [
    {}, {"m_Q": 1.2, "m_l": 0.3, "l": 0.9, "g": 9.78, "I_l": 0.01}])
def test_thrust_and_tilt_give_commanded_accelerations_exactly(model):
    """With theta = theta_d, the controller's thrust in the plant's equations of
    motion gives x_ddot = u_x and z_ddot = u_z (u computed here from the
    docstring formula, reference at rest at the origin) at random states: the
    cable-force cancellation is exact, also with a payload inertia I_l."""
    ctrl = PayloadController(theta_max=1.5, **model)
    plant = PlanarPlant(**rigid_if_inertia(model))
    ctrl.start(0.0, REST)
    kp_x, kd_x, kp_z, kd_z, ks = (DEFAULTS[k] for k in ("kp_x", "kd_x", "kp_z", "kd_z", "k_swing"))
    rng = np.random.default_rng(20240611)
    for i in range(300):
        x, vx = rng.uniform(-2.0, 2.0, 2)
        z, vz = rng.uniform(-0.5, 0.5, 2)
        phi, phi_dot = rng.uniform(-0.8, 0.8), rng.uniform(-2.0, 2.0)
        omega_y = rng.uniform(-1.0, 1.0)
        t = 0.01 * (i + 1)
        meas = [x, z, vx, vz, 0.0, omega_y, phi, phi_dot]
        _, _, theta_d = ctrl.control(t, meas)
        assert abs(theta_d) < 1.5 - 1e-6  # not clipped
        meas[4] = theta_d
        u1, _, theta_d2 = ctrl.control(t, meas)
        assert theta_d2 == theta_d
        u_x = -kp_x * (x + ks * math.sin(phi)) - kd_x * (vx + ks * math.cos(phi) * phi_dot)
        u_z = -kp_z * z - kd_z * vz
        ax, az, _, _ = plant.accelerations(phi, theta_d, phi_dot, u1, 0.0)
        assert ax == pytest.approx(u_x, abs=1e-9)
        assert az == pytest.approx(u_z, abs=1e-9)


# -- 4. reference shaping ------------------------------------------------------------
@pytest.mark.parametrize("w", [0.5, 1.0, 3.0])
def test_shaped_derivatives_match_finite_differences(w):
    """The returned first and second derivatives of the shaped step and ramp
    are the central finite differences of the returned value and first
    derivative."""
    h = 1e-5
    for fn in (shaped_step, shaped_ramp):
        for t in np.linspace(0.05, 12.0, 40) / w:
            v, d1, d2 = fn(t, w)
            vp, d1p, _ = fn(t + h, w)
            vm, d1m, _ = fn(t - h, w)
            assert d1 == pytest.approx((vp - vm) / (2 * h), abs=1e-8 * max(1.0, 1 / w))
            assert d2 == pytest.approx((d1p - d1m) / (2 * h), abs=1e-8 * max(1.0, w))


def test_the_reference_is_the_shaped_step_plus_the_cruise_to_the_bit():
    """ShapedReference (one exponential per shaped signal) against the step
    and the two ramps composed from shaped_step and shaped_ramp as the
    module describes them: equal to the last bit on both sides of t0 and of
    the hover time, planar and spatial, with and without a cruise."""
    from fmus.trajectories import ShapedReference

    r = np.random.default_rng(3)
    for axes, vx in ((2, 3.0), (3, 1.5), (2, 0.0)):
        start, target = r.uniform(-2.0, 2.0, axes), r.uniform(-2.0, 2.0, axes)
        w, t0, t_hover = 0.8, 0.3, 4.0
        reference = ShapedReference(start, target, vx, t_hover, w, t0=t0)
        for t in np.concatenate([np.linspace(0.0, 12.0, 301), [t0, t0 + t_hover]]):
            tau = float(t) - t0
            s = shaped_step(tau, w)
            expected = [c for p0, p1 in zip(start, target) for c in (p0 + (p1 - p0) * s[0], (p1 - p0) * s[1],
                                                                      (p1 - p0) * s[2])]
            if vx:
                r1, r2 = shaped_ramp(tau, w), shaped_ramp(tau - t_hover, w)
                for i in range(3):
                    expected[i] += vx * (r1[i] - r2[i])
            assert reference(float(t)) == tuple(expected)


@pytest.mark.parametrize("w", [0.5, 1.0, 3.0])
def test_shaped_step_and_ramp_match_the_filter(w):
    """Value of step and ramp equals scipy's simulation of w^3/(s+w)^3; zero
    before t = 0; step monotone non-decreasing and never above 1; the ramp is
    the integral of the step."""
    t = np.linspace(0.0, 30.0 / w, 3001)
    sys_ = signal.lti([w ** 3], [1.0, 3 * w, 3 * w ** 2, w ** 3])
    _, y_step, _ = signal.lsim(sys_, np.ones_like(t), t)
    _, y_ramp, _ = signal.lsim(sys_, t, t)
    step = np.array([shaped_step(ti, w)[0] for ti in t])
    ramp = np.array([shaped_ramp(ti, w)[0] for ti in t])
    assert np.max(np.abs(step - y_step)) < 1e-9
    assert np.max(np.abs(ramp - y_ramp)) < 1e-9 * max(1.0, 1.0 / w)
    assert shaped_step(-1.0, w) == (0.0, 0.0, 0.0) and shaped_ramp(-1.0, w) == (0.0, 0.0, 0.0)

    dense = np.linspace(-1.0, 60.0 / w, 20001)
    s = np.array([shaped_step(ti, w)[0] for ti in dense] + [shaped_step(1e6, w)[0]])
    assert np.all(np.diff(s) >= 0.0)
    assert np.all(s <= 1.0) and s[-1] == pytest.approx(1.0, abs=1e-15)

    for ti in (0.3, 1.0, 2.5, 7.0, 20.0):
        ti = ti / w
        integral, _ = quad(lambda u: shaped_step(u, w)[0], 0.0, ti, epsabs=1e-13, epsrel=1e-13)
        assert shaped_ramp(ti, w)[0] == pytest.approx(integral, abs=1e-10)


@pytest.mark.parametrize("w,v,t_hover", [(1.0, 3.0, 50.0), (0.5, 2.0, 30.0)])
def test_cruise_reference_no_overshoot_and_peak_acceleration(w, v, t_hover):
    """Cruise-then-hover command: x_d never passes v t_hover (150 m for case
    2), never moves backwards, settles there, its derivatives are consistent,
    and its peak |x_d_ddot| is 2 e^-2 omega_ref vx_cruise."""
    ref = Reference(0.0, 0.0, 0.0, 0.0, v, t_hover, w)
    x_end = v * t_hover
    t = np.linspace(0.0, t_hover + 60.0 / w, 40001)
    vals = np.array([ref(ti) for ti in t])
    assert np.all(vals[:, 0] <= x_end)
    assert ref(1e4)[0] <= x_end and ref(1e4)[0] == pytest.approx(x_end, abs=1e-9)
    assert np.all(vals[:, 1] >= -1e-15)
    assert np.all(vals[:, 3:] == 0.0)
    assert ref(t_hover - 1e-3)[1] == pytest.approx(v, rel=1e-4)  # at cruise speed
    h = 1e-5
    for ti in (0.7, 5.0, t_hover + 1.3):
        assert ref(ti)[1] == pytest.approx((ref(ti + h)[0] - ref(ti - h)[0]) / (2 * h), abs=1e-7)
        assert ref(ti)[2] == pytest.approx((ref(ti + h)[1] - ref(ti - h)[1]) / (2 * h), abs=1e-7)

    expected = 2.0 * math.exp(-2.0) * w * v
    i = int(np.argmax(np.abs(vals[:, 2])))
    lo, hi = t[max(i - 1, 0)], t[min(i + 1, len(t) - 1)]
    res = minimize_scalar(lambda s: -abs(ref(s)[2]), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    assert -res.fun == pytest.approx(expected, rel=1e-6)
    assert np.max(np.abs(vals[:, 2])) <= expected * (1 + 1e-12)


def test_step_reference_goes_from_start_to_target():
    """A position step goes from the initial position to (x_ref, z_ref) without
    overshoot, in both axes."""
    ref = Reference(1.0, -2.0, 4.0, 3.0, 0.0, 0.0, 1.5, t0=2.0)
    assert ref(2.0) == (1.0, 0.0, 0.0, -2.0, 0.0, 0.0)
    t = np.linspace(2.0, 40.0, 4001)
    vals = np.array([ref(ti) for ti in t])
    assert np.all(np.diff(vals[:, 0]) >= 0) and np.all(vals[:, 0] <= 4.0)
    assert np.all(np.diff(vals[:, 3]) >= 0) and np.all(vals[:, 3] <= 3.0)
    assert vals[-1, 0] == pytest.approx(4.0, abs=1e-9) and vals[-1, 3] == pytest.approx(3.0, abs=1e-9)


# -- 5. tilt bound -------------------------------------------------------------------
@pytest.mark.parametrize("theta_max", [DEFAULTS["theta_max"], math.radians(10.0)])
def test_tilt_command_is_bounded(theta_max):
    """Huge position, velocity and swing errors never command more than
    theta_max of tilt; a 100 m error saturates it with the right sign."""
    ctrl = PayloadController(theta_max=theta_max)
    ctrl.start(0.0, REST)
    u1, _, theta_d = ctrl.control(0.01, (100.0, 0, 0, 0, 0, 0, 0, 0))
    assert theta_d == -theta_max and u1 > 0.0
    _, _, theta_d = ctrl.control(0.02, (-100.0, 0, 0, 0, 0, 0, 0, 0))
    assert theta_d == theta_max
    rng = np.random.default_rng(7)
    for i in range(2000):
        x, z, vx, vz = rng.uniform(-1e3, 1e3, 4)
        theta, omega_y = rng.uniform(-1.0, 1.0, 2)
        phi, phi_dot = rng.uniform(-math.pi, math.pi), rng.uniform(-10, 10)
        u1, tau_y, theta_d = ctrl.control(0.03 + 0.01 * i, (x, z, vx, vz, theta, omega_y, phi, phi_dot))
        assert abs(theta_d) <= theta_max
        assert u1 >= 0.0 and math.isfinite(u1) and math.isfinite(tau_y)


# -- 6. pitch command filter ---------------------------------------------------------
def test_pitch_command_filter_matches_matrix_exponential():
    """Between samples theta_c follows theta_c'' = w^2 (theta_d - theta_c) -
    2 w theta_c' with the last theta_d held: after each step (several step
    sizes) it equals the expm solution of that 2x2 system with constant input."""
    w = 13.0
    ctrl = PayloadController(omega_cmd=w)
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * w, w * w], [0.0, 0.0, 0.0]])  # (theta_c, theta_c_dot, theta_d)
    rng = np.random.default_rng(3)
    meas = [0.0, 0.0, 0.4, -0.1, 0.05, 0.0, 0.3, -0.5]
    *_, theta_d = ctrl.start(0.0, meas)
    assert ctrl.theta_c == 0.05 and ctrl.theta_c_dot == 0.0
    assert theta_d != 0.0
    state = np.array([0.05, 0.0])
    t = 0.0
    for dt in (0.01, 0.01, 0.005, 0.02, 0.1, 0.001, 0.01, 0.3):
        state = (expm(A * dt) @ np.array([state[0], state[1], theta_d]))[:2]
        t += dt
        meas = list(rng.uniform(-0.5, 0.5, 8))
        *_, theta_d = ctrl.control(t, meas)
        assert ctrl.theta_c == pytest.approx(state[0], abs=1e-12)
        assert ctrl.theta_c_dot == pytest.approx(state[1], abs=1e-11)
        state = np.array([ctrl.theta_c, ctrl.theta_c_dot])


# -- 7. hover equilibrium ------------------------------------------------------------
@pytest.mark.parametrize("params,at", [
    ({}, (0.0, 0.0)),
    ({"x_ref": 2.0, "z_ref": -1.0, "m_Q": 1.3, "m_l": 0.2, "g": 9.8, "I_l": 0.004}, (2.0, -1.0))])
def test_hover_equilibrium(params, at):
    """At rest at the reference with no swing: u1 = (m_Q + m_l) g, tau_y = 0,
    theta_d = 0, at start and at later samples."""
    p = dict(DEFAULTS, **params)
    ctrl = PayloadController(**params)
    meas = (at[0], at[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    outputs = [ctrl.start(0.0, meas)] + [ctrl.control(t, meas) for t in (0.01, 0.02, 1.0, 50.0)]
    for u1, tau_y, theta_d in outputs:
        assert abs(u1 - (p["m_Q"] + p["m_l"]) * p["g"]) <= 1e-12
        assert abs(tau_y) <= 1e-12
        assert abs(theta_d) <= 1e-12


# -- 8. parameter validation ---------------------------------------------------------
@pytest.mark.parametrize("name,value", [
    ("kp_x", -1.0), ("kd_x", -0.5), ("kp_z", 0.0), ("kd_z", -4.0), ("k_swing", -0.1),
    ("lambda_theta", -10.0), ("lambda_omega", 0.0), ("omega_cmd", -20.0), ("omega_ref", 0.0),
    ("m_Q", 0.0), ("m_l", -0.5), ("l", -0.75), ("g", 0.0), ("I_yy", -0.02), ("I_l", -1.0),
    ("t_hover", -1.0),
    ("theta_max", math.pi / 2), ("theta_max", 2.0), ("theta_max", 0.0), ("theta_max", -0.1),
    ("theta_max", math.nan), ("kp_x", math.nan), ("k_swing", math.nan), ("x_ref", math.nan),
    ("vx_cruise", math.inf), ("z_ref", -math.inf), ("t_hover", math.nan), ("omega_cmd", math.inf),
])
def test_invalid_parameter_raises_naming_it(name, value):
    """Negative or zero gains, theta_max outside (0, pi/2), NaN and infinity are
    rejected with a ModelInputError whose message starts with the parameter's
    name and gives its value."""
    with pytest.raises(ModelInputError, match=bad_value_pattern(name, value)):
        PayloadController(**{name: value})


def test_unknown_and_inertialess_parameters_rejected():
    """Unknown names and a payload with no inertia at all are rejected."""
    with pytest.raises(ModelInputError, match=r"^unknown controller parameter\(s\): kp_y\b"):
        PayloadController(kp_y=1.0)
    with pytest.raises(ModelInputError, match="^m_l and I_l are both 0"):
        PayloadController(m_l=0.0, I_l=0.0)
    PayloadController(m_l=0.0, I_l=0.01)  # inertia without mass is a valid model
    PayloadController(k_swing=0.0, t_hover=0.0, vx_cruise=-2.0)  # boundary values accepted
