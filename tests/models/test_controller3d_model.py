"""Tests of the spatial payload controller (fmus/controller3d/model.py).

The references do not come from the code under test: the planar controller
(restricted to the plane the 3D controller must be it), the spatial plant's
own equations of motion (exact cancellation of translation, swing and
attitude), a Lyapunov function derived by hand on a loop written out here,
the issue's case-3 bounds, and closed forms.  Fixed seeds throughout.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from fmus.checks import ModelInputError
from fmus.controller.model import PayloadController, Reference
from fmus.controller3d.model import (DEFAULTS, INPUT_NAMES, PayloadController3D, Reference3D,
                                     attitude_torques, thrust_vector)
from fmus.estimator.model import CableAngleCDKF
from fmus.plant.model import PlanarPlant
from fmus.plant3d import equations
from fmus.plant3d.model import STATE_NAMES, SpatialPlant, from_planar, to_planar
from fmus.sensors import CableAngleSensor
from pure_models import CASE3_PLANT, meas3, run_spatial, run_spatial_arrays as run_case3_inprocess
from helpers import assert_meets_case, bad_value_pattern, rigid_if_inertia, rms

DEG = math.pi / 180.0
S = {name: i for i, name in enumerate(STATE_NAMES)}

OUT_OF_PLANE = ("y_Q", "theta_l", "phi", "psi", "y_Q_dot", "theta_l_dot", "phi_dot", "psi_dot")
PLANT_KEYS = ("m_Q", "m_l", "l", "g", "I_xx", "I_yy", "I_zz", "I_l")
MODELS = [{}, {"m_Q": 1.2, "m_l": 0.3, "l": 0.9, "g": 9.78, "I_xx": 0.015, "I_yy": 0.025, "I_zz": 0.04,
               "I_l": 0.01}]


def planar_meas_to_3d(m):
    """Planar controller inputs (x, z, vx, vz, theta, omega_y, phi_l, phi_l_dot)
    as the 3D controller's, in the plane."""
    x, z, vx, vz, theta, omega_y, phi_l, phi_l_dot = m
    return (x, 0.0, z, vx, 0.0, vz, 0.0, theta, 0.0, 0.0, omega_y, 0.0, phi_l, phi_l_dot, 0.0, 0.0)


def case3_metrics(run):
    t, x, _, est, tension = run
    last = t >= 20.0 - 1e-9
    return dict(
        rms_phi_l_deg=rms(x[last, S["phi_l"]]) / DEG,
        rms_theta_l_deg=rms(x[last, S["theta_l"]]) / DEG,
        max_abs_x=float(np.max(np.abs(x[:, S["x_Q"]]))),
        max_abs_y=float(np.max(np.abs(x[:, S["y_Q"]]))),
        max_abs_z=float(np.max(np.abs(x[:, S["z_Q"]]))),
        max_abs_psi_deg=float(np.max(np.abs(x[:, S["psi"]]))) / DEG,
        end_distance=float(np.hypot(x[-1, S["x_Q"]], x[-1, S["y_Q"]])),
        slack_steps=int(np.sum(tension <= 0.0)),
        rms_rate_err_phi=rms(est[:, 1] - x[:, S["phi_l_dot"]]),
        rms_rate_err_theta=rms(est[:, 3] - x[:, S["theta_l_dot"]]),
    )


def assert_case3(m, estimator="cdkf", noise_seed=0):
    """The case's bounds (cosim/cases.py) on the same loop, and no slack cable."""
    parameters = {"plant": dict(CASE3_PLANT, noise_seed=noise_seed)}
    assert_meets_case("case3", run_spatial(30.0, parameters, estimator=estimator))
    assert m["slack_steps"] == 0, m


# -- 1. the plane: exactly the planar controller -------------------------------------------
@pytest.mark.parametrize("params", [
    {}, dict(MODELS[1]), {"theta_max": 10.0 * DEG, "k_swing": 0.8, "x_ref": 1.5, "z_ref": -0.5},
    {"vx_cruise": 3.0, "t_hover": 5.0, "omega_ref": 2.0, "omega_cmd": 13.0}])
def test_planar_states_fresh_instances_give_the_planar_commands(params):
    """At random planar states (y, theta_l, phi, psi and their rates zero),
    fresh instances at t = 0 and one sample later: u1, tau_y, theta_d are the
    planar controller's to 1e-9; tau_x, tau_z, phi_d are zero.  Includes
    clipped tilt commands (theta_max = 10 deg)."""
    planar_params = {k: v for k, v in params.items() if k not in ("I_xx", "I_zz")}
    rng = np.random.default_rng(11)
    clipped = 0
    for _ in range(300):
        m0 = (*rng.uniform(-2.0, 2.0, 2), *rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.6, 0.6),
              rng.uniform(-2.0, 2.0), rng.uniform(-1.2, 1.2), rng.uniform(-3.0, 3.0))
        m1 = tuple(v + d for v, d in zip(m0, rng.uniform(-0.05, 0.05, 8)))
        planar, spatial = PayloadController(**planar_params), PayloadController3D(**params)
        for a, b in ((planar.start(0.0, m0), spatial.start(0.0, planar_meas_to_3d(m0))),
                     (planar.control(0.01, m1), spatial.control(0.01, planar_meas_to_3d(m1)))):
            u1, tau_x, tau_y, tau_z, theta_d, phi_d = b
            assert u1 == pytest.approx(a[0], abs=1e-9)
            assert tau_y == pytest.approx(a[1], abs=1e-9)
            assert theta_d == pytest.approx(a[2], abs=1e-9)
            assert tau_x == 0.0 and tau_z == 0.0 and phi_d == 0.0
            clipped += abs(a[2]) == planar.theta_max
    if "theta_max" in params:
        assert clipped > 50  # the clipped branch was exercised


def test_planar_measurement_sequence_gives_the_planar_commands():
    """The same sequence of planar measurements (random, uneven sample times)
    fed to both controllers: the command filters advance alike and every
    command agrees to 1e-9."""
    rng = np.random.default_rng(5)
    planar, spatial = PayloadController(x_ref=0.7), PayloadController3D(x_ref=0.7)
    t = 0.0
    m = (0.1, -0.2, 0.3, 0.0, 0.05, 0.1, 0.4, -0.3)
    a, b = planar.start(t, m), spatial.start(t, planar_meas_to_3d(m))
    for _ in range(400):
        assert (b[0], b[2], b[4]) == pytest.approx(a, abs=1e-9)
        assert b[1] == b[3] == b[5] == 0.0
        t += rng.choice([0.01, 0.01, 0.005, 0.02])
        m = tuple(rng.uniform(-0.6, 0.6, 8))
        a, b = planar.control(t, m), spatial.control(t, planar_meas_to_3d(m))
    assert spatial.eta_c[1] == pytest.approx(planar.theta_c, abs=1e-12)
    assert spatial.eta_c_dot[1] == pytest.approx(planar.theta_c_dot, abs=1e-12)


@pytest.mark.parametrize("case", ["case1", "case2"])
@pytest.mark.parametrize("estimator", ["cdkf", "truth"])
def test_planar_closed_loop_equals_the_planar_system(case, estimator):
    """Spatial plant + 3D controller against planar plant + planar controller,
    both closed through a CDKF on the same noise sequence (or the true swing),
    10 s of case 1 and case 2: the commands agree to 1e-9 at every sample, the
    states to 1e-9, and the motion never leaves the plane."""
    plant0 = {"phi_l_0": 30.0 * DEG} if case == "case1" else {}
    ctrl = {} if case == "case1" else {"vx_cruise": 3.0, "t_hover": 50.0}
    dt = 0.01
    planar_plant, spatial_plant = PlanarPlant(), SpatialPlant()
    planar, spatial = PayloadController(**ctrl), PayloadController3D(**ctrl)
    sensors = CableAngleSensor(0.1, 0), CableAngleSensor(0.1, 0)
    filters = CableAngleCDKF(), CableAngleCDKF()
    x2 = tuple(float(plant0.get(n + "_0", 0.0))
               for n in ("x_Q", "z_Q", "phi_l", "theta", "vx_Q", "vz_Q", "phi_l_dot", "omega_y"))
    x3 = from_planar(x2)

    def m2(s):
        sw = (s[2], s[6]) if estimator == "truth" else (filters[0].m0, filters[0].m1)
        return (s[0], s[1], s[4], s[5], s[3], s[7]) + sw

    def m3(s):
        sw = None if estimator == "truth" else (filters[1].m0, filters[1].m1, 0.0, 0.0)
        return meas3(s, sw)

    filters[0].start(0.0, sensors[0].measure(x2[2]))
    filters[1].start(0.0, sensors[1].measure(x3[S["phi_l"]]))
    a, b = planar.start(0.0, m2(x2)), spatial.start(0.0, m3(x3))
    for k in range(1000):
        assert (b[0], b[2], b[4]) == pytest.approx(a, abs=1e-9)
        assert b[1] == b[3] == b[5] == 0.0
        x2, _ = planar_plant.step(x2, a[0], a[1], dt)
        x3, _ = spatial_plant.step(x3, b[:4], dt)
        assert to_planar(x3) == pytest.approx(x2, abs=1e-9)
        assert all(x3[S[n]] == 0.0 for n in OUT_OF_PLANE)
        filters[0].advance(k * dt, dt, sensors[0].measure(x2[2]))
        filters[1].advance(k * dt, dt, sensors[1].measure(x3[S["phi_l"]]))
        a, b = planar.control((k + 1) * dt, m2(x2)), spatial.control((k + 1) * dt, m3(x3))


def test_case1_with_both_estimators_is_the_planar_case1():
    """The case-3 system (two CDKF instances, 3D controller, spatial plant)
    run on case 1 with a noiseless theta_l sensor (theta_l stays 0, so its
    CDKF estimates exactly 0) gives the planar system's case 1
    (benchmarks/pure_models.py, same phi_l noise sequence) to 1e-9 over 30 s."""
    from pure_models import COLUMNS, run_inprocess

    col = {name: i for i, name in enumerate(COLUMNS)}
    planar = run_inprocess(30.0, {"plant": {"phi_l_0": 30.0 * DEG}})
    t, x, u, est, _ = run_case3_inprocess(plant={"phi_l_0": 30.0 * DEG}, noise_std=(0.1, 0.0))
    assert t == pytest.approx(planar[:, col["time"]], abs=1e-12)
    for name, spatial in (("x_Q", "x_Q"), ("z_Q", "z_Q"), ("phi_l", "phi_l"), ("theta", "theta"),
                          ("vx_Q", "x_Q_dot"), ("vz_Q", "z_Q_dot"), ("phi_l_dot", "phi_l_dot"),
                          ("omega_y", "theta_dot")):
        assert np.max(np.abs(x[:, S[spatial]] - planar[:, col[f"plant.{name}"]])) < 1e-9, name
    assert np.max(np.abs(u[:, 0] - planar[:, col["controller.u1"]])) < 1e-9
    assert np.max(np.abs(u[:, 2] - planar[:, col["controller.tau_y"]])) < 1e-9
    assert np.max(np.abs(est[:, 1] - planar[:, col["estimator.phi_l_dot_hat"]])) < 1e-9
    assert np.all(x[:, [S[n] for n in OUT_OF_PLANE]] == 0.0) and np.all(est[:, 2:] == 0.0)


def _filtered_command(start, target, vx_cruise, t_hover, w, t0, t_eval):
    """One axis of the commanded trajectory from its definition: the raw
    command (``start``, a step to ``target`` at ``t0``, plus a cruise at
    ``vx_cruise`` from ``t0`` to ``t0 + t_hover``) through ``w^3/(s+w)^3``,
    that is y''' + 3 w y'' + 3 w^2 y' + w^3 y = w^3 r(t), integrated by DOP853
    at 1e-12 piece by piece between the command's corners.  Rows (y, y', y'')."""
    def rhs(t, y, stepped):
        tau = t - t0
        r = start + (target - start) * stepped + vx_cruise * (max(tau, 0.0) - max(tau - t_hover, 0.0))
        return [y[1], y[2], w ** 3 * (r - y[0]) - 3 * w * w * y[1] - 3 * w * y[2]]

    corners = sorted({0.0, t0, t0 + t_hover, float(t_eval[-1])})
    y, out = [start, 0.0, 0.0], np.full((len(t_eval), 3), np.nan)
    for a, b in zip(corners, corners[1:]):
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True,
                        args=(a >= t0,))  # the step is on from t0 on: its side of the corner
        assert sol.success, sol.message
        inside = (t_eval >= a) & (t_eval <= b)
        out[inside] = sol.sol(t_eval[inside]).T
        y = sol.y[:, -1]
    return out


@pytest.mark.parametrize("start, target, vx_cruise, t_hover, w, t0", [
    ((1.0, 0.5, -2.0), (4.0, -1.5, 3.0), 2.5, 7.0, 1.3, 0.5),
    ((0.0, 0.0, 0.0), (0.0, 2.0, -1.0), 0.0, 0.0, 3.0, 0.0),
    ((0.3, -0.2, 0.1), (0.3, -0.2, 0.1), 3.0, 20.0, 0.5, 2.0)])
def test_reference_is_the_filtered_command_on_each_axis(start, target, vx_cruise, t_hover, w, t0):
    """x_d, y_d, z_d and their two derivatives equal the raw command passed
    through the third-order filter, integrated here (the planar Reference
    too, on x and z): a step on every axis, the cruise on x only."""
    t = np.linspace(0.0, t0 + t_hover + 15.0 / w, 241)
    expected = [_filtered_command(a, b, vx_cruise if i == 0 else 0.0, t_hover, w, t0, t)
                for i, (a, b) in enumerate(zip(start, target))]
    spatial = np.array([Reference3D(start, target, vx_cruise, t_hover, w, t0=t0)(ti) for ti in t])
    planar = np.array([Reference(start[0], start[2], target[0], target[2], vx_cruise, t_hover, w, t0=t0)(ti)
                       for ti in t])
    for axis, name in enumerate("xyz"):
        atol = 1e-9 * (1.0 + np.abs(expected[axis]).max())
        np.testing.assert_allclose(spatial[:, 3 * axis:3 * axis + 3], expected[axis], rtol=0, atol=atol,
                                   err_msg=f"{name}_d")
    np.testing.assert_allclose(planar, np.hstack([expected[0], expected[2]]), rtol=0,
                               atol=1e-9 * (1.0 + np.abs(expected[0]).max()), err_msg="planar")


# -- 2. exact cancellation on the spatial plant's equations ----------------------------
def _random_state(rng):
    """Positions, swing and attitude, rates; altitude errors small enough that
    the thrust need not pull (as in the planar controller's test)."""
    q = [*rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0), rng.uniform(-1.2, 1.2),
         *rng.uniform(-0.6, 0.6, 3)]
    qd = [*rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.5, 0.5), *rng.uniform(-2.5, 2.5, 2),
          *rng.uniform(-2.0, 2.0, 3)]
    return q, qd


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("psi_ref", [0.0, 0.7])
def test_thrust_and_attitude_give_commanded_accelerations_exactly(model, psi_ref):
    """With the attitude set to the desired one (phi_d, theta_d, psi_ref), the
    controller's thrust in the spatial plant's equations gives the quad
    exactly the accelerations of the docstring's PD laws (computed here), at
    random states with both swing angles, also with a payload inertia I_l and
    a non-zero yaw: the cable-force cancellation is exact in 3D."""
    plant = SpatialPlant(**rigid_if_inertia(model))
    ctrl = PayloadController3D(theta_max=1.5, psi_ref=psi_ref, **model)
    ctrl.start(0.0, (0.0,) * 8 + (psi_ref,) + (0.0,) * 7)
    kp_x, kd_x, kp_y, kd_y, kp_z, kd_z, ks = (DEFAULTS[k] for k in
                                              ("kp_x", "kd_x", "kp_y", "kd_y", "kp_z", "kd_z", "k_swing"))
    rng = np.random.default_rng(20240612)
    for i in range(300):
        q, qd = _random_state(rng)
        t = 0.01 * (i + 1)
        *_, theta_d, phi_d = ctrl.control(t, meas3(q + qd))
        assert math.acos(math.cos(theta_d) * math.cos(phi_d)) < 1.5 - 1e-6  # tilt not bounded
        q[5], q[6], q[7] = phi_d, theta_d, psi_ref
        u1, *_, theta_d2, phi_d2 = ctrl.control(t, meas3(q + qd))
        assert (theta_d2, phi_d2) == (theta_d, phi_d)
        x, y, z, th_l, ph_l = q[:5]
        vx, vy, vz, th_l_dot, ph_l_dot = qd[:5]
        u_x = -kp_x * (x + ks * math.cos(th_l) * math.sin(ph_l)) - kd_x * (
            vx + ks * (math.cos(th_l) * math.cos(ph_l) * ph_l_dot - math.sin(th_l) * math.sin(ph_l) * th_l_dot))
        u_y = -kp_y * (y - ks * math.sin(th_l)) - kd_y * (vy - ks * math.cos(th_l) * th_l_dot)
        u_z = -kp_z * z - kd_z * vz
        acc = plant.accelerations(q, qd, u1, *rng.uniform(-0.1, 0.1, 3))
        assert acc[:3] == pytest.approx((u_x, u_y, u_z), abs=1e-9)


def test_point_mass_thrust_is_m_Q_b_minus_T_q():
    """For a point-mass payload the thrust vector is F = m_Q (a + g e_z) - T q,
    T = m_l ((a + g e_z).(-q) + l |q_dot|^2), q the unit vector from quad to
    payload (written out here from the plant's payload position); and T is the
    cable tension the plant computes when the quad accelerates at a."""
    p = DEFAULTS
    plant = SpatialPlant()
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.uniform(-4.0, 4.0, 3)
        th, ph = rng.uniform(-1.2, 1.2, 2)
        thd, phd = rng.uniform(-3.0, 3.0, 2)
        qv = np.array([-math.cos(th) * math.sin(ph), math.sin(th), -math.cos(th) * math.cos(ph)])
        qdot = np.array([math.sin(th) * math.sin(ph) * thd - math.cos(th) * math.cos(ph) * phd,
                         math.cos(th) * thd,
                         math.sin(th) * math.cos(ph) * thd + math.cos(th) * math.sin(ph) * phd])
        b = a + np.array([0.0, 0.0, p["g"]])
        T = p["m_l"] * (b @ -qv + p["l"] * qdot @ qdot)
        F = thrust_vector(a, (th, ph), (thd, phd), p["m_Q"], p["m_l"], p["l"], p["g"], 0.0)
        assert F == pytest.approx(p["m_Q"] * b - T * qv, abs=1e-12)
        # the plant, thrust along F: quad acceleration a, tension T
        n = float(np.linalg.norm(F))
        q = [0.0, 0.0, 0.0, th, ph, math.asin(-F[1] / n), math.atan2(F[0], F[2]), 0.0]
        qd = [0.0, 0.0, 0.0, thd, phd, 0.0, 0.0, 0.0]
        assert plant.accelerations(q, qd, n, 0.0, 0.0, 0.0)[:3] == pytest.approx(tuple(a), abs=1e-9)
        assert plant.cable_tension(q + qd, (n, 0.0, 0.0, 0.0)) == pytest.approx(T, abs=1e-9)


@pytest.mark.parametrize("model", MODELS + [{"I_xx": 0.03, "I_yy": 0.01, "I_zz": 0.05}])
def test_attitude_torques_give_the_euler_accelerations_exactly(model):
    """attitude_torques inverts the plant's attitude block: at random states
    (any translation and swing) and random Euler-angle accelerations, the
    plant's phi_ddot, theta_ddot, psi_ddot are the requested ones to 1e-9."""
    plant = SpatialPlant(**rigid_if_inertia(model))
    inertia = [plant.I_xx, plant.I_yy, plant.I_zz]
    rng = np.random.default_rng(17)
    for _ in range(300):
        q, qd = _random_state(rng)
        q[6] = rng.uniform(-1.3, 1.3)  # pitch up to 75 deg
        eta_ddot = rng.uniform(-20.0, 20.0, 3)
        tau = attitude_torques(q[5:], qd[5:], eta_ddot, *inertia)
        acc = plant.accelerations(q, qd, rng.uniform(0.0, 30.0), *tau)
        assert acc[5:] == pytest.approx(tuple(eta_ddot), abs=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_controller_torques_give_the_backstepping_accelerations(model):
    """In the controller, the torques make the plant's Euler-angle
    accelerations those of the per-angle backstepping law, written out here
    from the command filters' states (roll and pitch: lambda_theta,
    lambda_omega; yaw: lambda_psi, lambda_psi_dot)."""
    plant = SpatialPlant(**rigid_if_inertia(model))
    ctrl = PayloadController3D(**model)
    rng = np.random.default_rng(99)
    q, qd = _random_state(rng)
    ctrl.start(0.0, meas3(q + qd))
    w = DEFAULTS["omega_cmd"]
    gains = [(DEFAULTS["lambda_theta"], DEFAULTS["lambda_omega"])] * 2 + [
        (DEFAULTS["lambda_psi"], DEFAULTS["lambda_psi_dot"])]
    for i in range(200):
        q, qd = _random_state(rng)
        _, tau_x, tau_y, tau_z, theta_d, phi_d = ctrl.control(0.01 * (i + 1), meas3(q + qd))
        target = (phi_d, theta_d, DEFAULTS["psi_ref"])
        expected = []
        for k, (lam, lam_r) in enumerate(gains):
            c, c_dot = ctrl.eta_c[k], ctrl.eta_c_dot[k]
            c_ddot = w * w * (target[k] - c) - 2 * w * c_dot
            rate_d = -lam * (q[5 + k] - c) + c_dot
            expected.append(-lam_r * (qd[5 + k] - rate_d) - lam * (qd[5 + k] - c_dot) + c_ddot)
        acc = plant.accelerations(q, qd, 15.0, tau_x, tau_y, tau_z)
        assert acc[5:] == pytest.approx(expected, abs=1e-9)


def test_command_filters_match_matrix_exponential():
    """Each of the three command filters (roll, pitch, yaw) follows
    c'' = w^2 (c_d - c) - 2 w c' with its target held between samples."""
    w = 13.0
    ctrl = PayloadController3D(omega_cmd=w, psi_ref=0.4)
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * w, w * w], [0.0, 0.0, 0.0]])
    rng = np.random.default_rng(4)
    m = list(rng.uniform(-0.3, 0.3, 16))
    ctrl.start(0.0, m)
    assert ctrl.eta_c == [m[6], m[7], m[8]] and ctrl.eta_c_dot == [0.0, 0.0, 0.0]
    t = 0.0
    for dt in (0.01, 0.005, 0.02, 0.1, 0.001, 0.3):
        expected = [(expm(A * dt) @ np.array([c, cd, d]))[:2]
                    for c, cd, d in zip(ctrl.eta_c, ctrl.eta_c_dot, ctrl.eta_d)]
        t += dt
        ctrl.control(t, list(rng.uniform(-0.3, 0.3, 16)))
        for k in range(3):
            assert ctrl.eta_c[k] == pytest.approx(expected[k][0], abs=1e-12)
            assert ctrl.eta_c_dot[k] == pytest.approx(expected[k][1], abs=1e-11)
        assert ctrl.eta_d[2] == 0.4


def test_mirror_symmetry():
    """Mirroring y (y, theta_l, phi, psi and their rates change sign) mirrors
    the commands: u1, tau_y, theta_d unchanged, tau_x, tau_z, phi_d flipped,
    as the plant's equations are mirror-symmetric with those torques."""
    flip = {"y_Q", "vy_Q", "phi", "psi", "phi_dot", "psi_dot", "theta_l", "theta_l_dot"}
    sign = np.array([-1.0 if n in flip else 1.0 for n in INPUT_NAMES])
    rng = np.random.default_rng(8)
    a, b = PayloadController3D(), PayloadController3D()
    m = rng.uniform(-0.5, 0.5, 16)
    ra, rb = a.start(0.0, tuple(m)), b.start(0.0, tuple(m * sign))
    for i in range(100):
        mirrored = np.array(rb) * np.array([1, -1, 1, -1, 1, -1])
        assert mirrored == pytest.approx(np.array(ra), abs=1e-12)
        m = rng.uniform(-0.5, 0.5, 16)
        ra, rb = a.control(0.01 * (i + 1), tuple(m)), b.control(0.01 * (i + 1), tuple(m * sign))


# -- 3. the swing term in 3D: energy, passivity, and its sign ------------------------------
def _idealized_loop(sign_y, y0, stop=40.0, kp=1.0, kd=2.0, ks=0.5, theta_l_limit=None, planar_x_term=False):
    """Quad with a perfect acceleration loop (x_ddot = u_x, y_ddot = u_y, z
    held), the swing from the plant's swing equations at that acceleration,
    and the law of the README written out, with xi_y = y + sign_y ks sin(theta_l)
    (sign_y = -1 is the design; ``planar_x_term``: xi_x = x + ks sin(phi_l)).  Returns t, states, V and the time at which
    |theta_l| reached ``theta_l_limit`` (None if it did not; the run stops there)."""
    p = tuple(DEFAULTS[k] for k in PLANT_KEYS)
    g, l = DEFAULTS["g"], DEFAULTS["l"]

    def law(y):
        x, yq, vx, vy, th, ph, thd, phd = y
        if planar_x_term:
            xi_x, xi_x_dot = x + ks * math.sin(ph), vx + ks * math.cos(ph) * phd
        else:
            xi_x = x + ks * math.cos(th) * math.sin(ph)
            xi_x_dot = vx + ks * (math.cos(th) * math.cos(ph) * phd - math.sin(th) * math.sin(ph) * thd)
        xi_y = yq + sign_y * ks * math.sin(th)
        xi_y_dot = vy + sign_y * ks * math.cos(th) * thd
        return -kp * xi_x - kd * xi_x_dot, -kp * xi_y - kd * xi_y_dot, xi_x, xi_y

    def rhs(_t, y):
        x, yq, vx, vy, th, ph, thd, phd = y
        u_x, u_y, _, _ = law(y)
        M, f = equations.dynamics((x, yq, 0.0, th, ph, 0.0, 0.0, 0.0), (vx, vy, 0.0, thd, phd, 0.0, 0.0, 0.0),
                                  (0.0,) * 4, p)
        M = np.array(M)
        swing_acc = np.linalg.solve(M[3:5, 3:5], np.array(f[3:5]) - M[3:5, :3] @ np.array([u_x, u_y, 0.0]))
        return [vx, vy, u_x, u_y, thd, phd, *swing_acc]

    def hit_limit(_t, y):
        return abs(y[4]) - theta_l_limit

    hit_limit.terminal = True
    events = None if theta_l_limit is None else hit_limit
    t = np.linspace(0.0, stop, int(stop * 50) + 1)
    sol = solve_ivp(rhs, (0.0, stop), y0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t, events=events)
    assert sol.success
    t = sol.t
    reached = float(sol.t_events[0][0]) if events is not None and len(sol.t_events[0]) else None
    x, yq, vx, vy, th, ph, thd, phd = sol.y
    xi = np.array([law(col)[2:] for col in sol.y.T])
    energy = 0.5 * l * (thd ** 2 + np.cos(th) ** 2 * phd ** 2) + g * (1.0 - np.cos(th) * np.cos(ph))
    V = 0.5 * (vx ** 2 + vy ** 2) + ks * energy + 0.5 * kp * np.sum(xi ** 2, axis=1)
    return t, sol.y, V, reached


@pytest.mark.parametrize("y0", [
    (0.0, 0.0, 0.0, 0.0, 20 * DEG, 30 * DEG, 0.0, 0.0), (0.4, -0.3, 0.2, 0.1, -0.5, 0.3, 1.0, -0.8),
    (0.0, 0.0, 0.0, 0.0, 60 * DEG, -50 * DEG, 0.0, 0.0)])
def test_lyapunov_function_decreases_with_the_designed_signs(y0):
    """With xi_x = e_x + k cos(theta_l) sin(phi_l), xi_y = e_y - k sin(theta_l),
    V = |e_dot|^2/2 + k E_swing + kp |xi|^2/2 never increases and goes to 0,
    also for large swings in both angles."""
    t, _, V, _ = _idealized_loop(-1.0, y0)
    assert V[0] > 0.1
    assert np.max(np.diff(V)) <= 1e-9 * V[0]
    assert V[-1] <= 1e-6 * V[0]


def test_planar_x_term_is_not_a_lyapunov_design_in_3d():
    """With the planar x term xi_x = e_x + k sin(phi_l) kept in 3D, the same V
    rises at times after a release with both angles (the argument breaks),
    although this loop still settles; with cos(theta_l) sin(phi_l) it never rises."""
    y0 = (0.0, 0.0, 0.0, 0.0, 60 * DEG, -50 * DEG, 0.0, 0.0)
    _, _, V, _ = _idealized_loop(-1.0, y0, stop=20.0, planar_x_term=True)
    assert np.max(np.diff(V)) > 1e-5 * V[0]
    _, _, V, _ = _idealized_loop(-1.0, y0, stop=20.0)
    assert np.max(np.diff(V)) <= 1e-9 * V[0]


def test_opposite_lateral_sign_does_not_damp_the_lateral_swing():
    """The sign check the y axis needs: with xi_y = e_y + k sin(theta_l) (the
    x-axis pattern copied without the sign of y_l = y_Q + l sin(theta_l)) the
    lateral swing grows, from 20 deg to 60 deg within 10 s, while with the
    designed sign it never exceeds its initial 20 deg and is below 0.5 deg RMS
    over 20-30 s."""
    y0 = (0.0, 0.0, 0.0, 0.0, 20 * DEG, 0.0, 0.0, 0.0)
    limit = 60 * DEG
    t, y_good, _, reached = _idealized_loop(-1.0, y0, stop=30.0, theta_l_limit=limit)
    assert reached is None
    assert np.max(np.abs(y_good[4])) <= 20 * DEG + 1e-9
    assert rms(y_good[4][t >= 20.0]) / DEG < 0.5
    _, y_bad, _, reached = _idealized_loop(+1.0, y0, stop=30.0, theta_l_limit=limit)
    assert reached is not None and reached < 10.0, reached


# -- 4. case 3 in closed loop ---------------------------------------------------------------
@pytest.mark.parametrize("estimator", ["cdkf", "truth"])
def test_case3_meets_the_bounds(estimator):
    """Case 3: hover at the origin, payload released at theta_l = 20 deg,
    phi_l = 30 deg, 30 s: each swing angle <= 2 deg RMS over the last 10 s,
    |x_Q|, |y_Q| <= 1 m throughout, the cable never slack; yaw held.  With
    the true swing the residual swing and position error vanish."""
    run = run_case3_inprocess(estimator=estimator)
    assert all(np.all(np.isfinite(a)) for a in run)
    m = case3_metrics(run)
    print(estimator, m)
    assert_case3(m, estimator)
    assert m["max_abs_z"] <= 0.2 and m["max_abs_psi_deg"] <= 0.1, m
    if estimator == "truth":
        assert m["rms_phi_l_deg"] < 1e-3 and m["rms_theta_l_deg"] < 1e-3, m
        assert m["end_distance"] < 1e-6, m
    else:
        assert m["end_distance"] < 0.15, m
        assert m["rms_rate_err_phi"] <= 0.25 and m["rms_rate_err_theta"] <= 0.25, m


def test_case3_monte_carlo_over_noise_seeds():
    """Every one of 10 sensor-noise seeds meets the case-3 bounds."""
    worst = {}
    for seed in range(1, 11):
        m = case3_metrics(run_case3_inprocess(noise_seed=seed))
        assert_case3(m, noise_seed=seed)
        worst = {k: max(worst.get(k, -math.inf), v) for k, v in m.items()}
    print("case-3 Monte Carlo worst:", worst)


def test_roll_and_yaw_loops_return_the_attitude_to_hover():
    """Released with roll, pitch and yaw off (10, -8, 17 deg) and rates, the
    quad comes back to level at psi_ref = 0 and to the origin (true swing)."""
    plant0 = {"phi_0": 10 * DEG, "theta_0": -8 * DEG, "psi_0": 17 * DEG, "phi_dot_0": 0.5, "psi_dot_0": -0.3,
              "theta_l_0": -10 * DEG}
    t, x, u, _, tension = run_case3_inprocess(stop_time=15.0, estimator="truth", plant=plant0)
    assert np.all(tension > 0.0)
    end = x[-1]
    assert max(abs(end[S[n]]) for n in ("phi", "theta", "psi")) < 1e-4
    assert max(abs(end[S[n]]) for n in ("x_Q", "y_Q", "z_Q")) < 0.02
    assert np.max(np.abs(x[:, S["psi"]])) <= 17 * DEG + 1e-9  # yaw does not overshoot its start


# -- 5. tilt bound and hover equilibrium -------------------------------------------------------
@pytest.mark.parametrize("theta_max", [DEFAULTS["theta_max"], 10.0 * DEG])
def test_tilt_command_is_bounded(theta_max):
    """The desired tilt, acos(cos(phi_d) cos(theta_d)), never exceeds theta_max;
    a 100 m error along x, y or a diagonal saturates it in the direction of the
    error; a thrust demand pointing down commands level attitude and u1 = 0."""
    ctrl = PayloadController3D(theta_max=theta_max)
    ctrl.start(0.0, (0.0,) * 16)
    zero = [0.0] * 16

    def cmd(t, **values):
        m = list(zero)
        for name, v in values.items():
            m[INPUT_NAMES.index(name)] = v
        return ctrl.control(t, m)

    u1, *_, theta_d, phi_d = cmd(0.01, x_Q=100.0)
    assert theta_d == pytest.approx(-theta_max, abs=1e-15) and phi_d == 0.0 and u1 > 0.0
    *_, theta_d, phi_d = cmd(0.02, y_Q=100.0)  # payload side +y -> tilt towards -y: b3_y < 0, phi_d > 0
    assert phi_d == pytest.approx(theta_max, abs=1e-15) and abs(theta_d) < 1e-15
    *_, theta_d, phi_d = cmd(0.03, x_Q=100.0, y_Q=-100.0)
    b3 = np.array([math.sin(theta_d) * math.cos(phi_d), -math.sin(phi_d), math.cos(theta_d) * math.cos(phi_d)])
    assert math.acos(b3[2]) == pytest.approx(theta_max, abs=1e-12)
    assert b3[:2] / np.linalg.norm(b3[:2]) == pytest.approx(np.array([-1.0, 1.0]) / math.sqrt(2), abs=1e-12)
    u1, *_, theta_d, phi_d = cmd(0.04, z_Q=100.0)
    assert theta_d == 0.0 and phi_d == 0.0 and u1 == 0.0
    rng = np.random.default_rng(7)
    for i in range(2000):
        m = list(rng.uniform(-1e3, 1e3, 6)) + list(rng.uniform(-1.0, 1.0, 6)) + [
            rng.uniform(-math.pi, math.pi), rng.uniform(-10, 10), rng.uniform(-1.4, 1.4), rng.uniform(-10, 10)]
        u1, tau_x, tau_y, tau_z, theta_d, phi_d = ctrl.control(0.05 + 0.01 * i, m)
        assert math.acos(min(1.0, math.cos(theta_d) * math.cos(phi_d))) <= theta_max + 1e-12
        assert u1 >= 0.0 and all(math.isfinite(v) for v in (u1, tau_x, tau_y, tau_z))


@pytest.mark.parametrize("params,at", [
    ({}, (0.0, 0.0, 0.0, 0.0)),
    ({"x_ref": 2.0, "y_ref": -1.5, "z_ref": -1.0, "psi_ref": 0.6, "m_Q": 1.3, "m_l": 0.2, "g": 9.8,
      "I_l": 0.004, "I_xx": 0.02, "I_zz": 0.05}, (2.0, -1.5, -1.0, 0.6))])
def test_hover_equilibrium(params, at):
    """At rest at the reference (and at yaw psi_ref) with no swing:
    u1 = (m_Q + m_l) g, zero torques and zero desired roll and pitch, at start
    and at later samples."""
    p = dict(DEFAULTS, **params)
    ctrl = PayloadController3D(**params)
    meas = (at[0], at[1], at[2], 0.0, 0.0, 0.0, 0.0, 0.0, at[3]) + (0.0,) * 7
    outputs = [ctrl.start(0.0, meas)] + [ctrl.control(t, meas) for t in (0.01, 0.02, 1.0, 50.0)]
    for u1, tau_x, tau_y, tau_z, theta_d, phi_d in outputs:
        assert abs(u1 - (p["m_Q"] + p["m_l"]) * p["g"]) <= 1e-12
        assert max(abs(tau_x), abs(tau_y), abs(tau_z), abs(theta_d), abs(phi_d)) <= 1e-12


# -- 6. parameters and inputs ---------------------------------------------------------------------
@pytest.mark.parametrize("name,value", [
    ("kp_x", -1.0), ("kd_x", -0.5), ("kp_y", 0.0), ("kd_y", -2.0), ("kp_z", 0.0), ("kd_z", -4.0),
    ("k_swing", -0.1), ("lambda_theta", -10.0), ("lambda_omega", 0.0), ("lambda_psi", 0.0),
    ("lambda_psi_dot", -1.0), ("omega_cmd", -20.0), ("omega_ref", 0.0),
    ("m_Q", 0.0), ("m_l", -0.5), ("l", -0.75), ("g", 0.0), ("I_xx", 0.0), ("I_yy", -0.02), ("I_zz", -1.0),
    ("I_l", -1.0), ("t_hover", -1.0),
    ("theta_max", math.pi / 2), ("theta_max", 2.0), ("theta_max", 0.0), ("theta_max", -0.1),
    ("theta_max", math.nan), ("kp_y", math.nan), ("k_swing", math.nan), ("x_ref", math.nan),
    ("y_ref", math.inf), ("psi_ref", math.nan), ("vx_cruise", math.inf), ("z_ref", -math.inf),
    ("t_hover", math.nan), ("omega_cmd", math.inf), ("I_zz", math.nan),
])
def test_invalid_parameter_raises_naming_it(name, value):
    """Negative or zero gains and inertias, theta_max outside (0, pi/2), NaN and
    infinity are rejected with a ModelInputError whose message starts with the
    parameter's name and gives its value."""
    with pytest.raises(ModelInputError, match=bad_value_pattern(name, value)):
        PayloadController3D(**{name: value})


def test_unknown_parameters_inputs_and_misuse_rejected():
    """Unknown names, a payload with no inertia, non-finite inputs (named),
    the wrong number of inputs, control before start and time going back."""
    with pytest.raises(ModelInputError, match=r"^unknown controller parameter\(s\): kp_q\b"):
        PayloadController3D(kp_q=1.0)
    with pytest.raises(ModelInputError, match="^m_l and I_l are both 0"):
        PayloadController3D(m_l=0.0, I_l=0.0)
    PayloadController3D(m_l=0.0, I_l=0.01)  # inertia without mass is a valid model
    ctrl = PayloadController3D()
    with pytest.raises(ModelInputError, match="before start"):
        ctrl.control(0.0, (0.0,) * 16)
    for i, name in enumerate(INPUT_NAMES):
        m = [0.0] * 16
        m[i] = math.nan
        with pytest.raises(ModelInputError, match=bad_value_pattern(name, math.nan)):
            PayloadController3D().start(0.0, m)
    with pytest.raises(ModelInputError, match=r"^the measurements are .*, got 8 values$"):
        ctrl.start(0.0, (0.0,) * 8)
    ctrl.start(1.0, (0.0,) * 16)
    with pytest.raises(ModelInputError, match="backwards"):
        ctrl.control(0.5, (0.0,) * 16)
