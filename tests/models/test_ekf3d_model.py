"""Tests of the spatial swing EKF (fmus/ekf3d/model.py): its swing equations
against the spatial plant's own accelerations and the planar filter's in the
plane, the RK4 step against scipy's DOP853, the complex-step Jacobian against
central finite differences, and the whole filter against filterpy's
ExtendedKalmanFilter on the same data."""
import math

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import ExtendedKalmanFilter
from scipy.integrate import solve_ivp

from fmus.checks import ModelInputError
from fmus.ekf.model import PARAMETERS as PLANAR_PARAMETERS
from fmus.ekf.model import swing_gain
from fmus.ekf3d.model import PARAMETERS, CableAngleEKF3D, rk4_step, step_and_jacobian, swing_accelerations, thrust_axis
from fmus.plant3d.model import SpatialPlant


def test_swing_equations_are_the_spatial_plants():
    """At random states, inputs and masses: the filter's two swing
    accelerations are the spatial plant's (point-mass payload; the payload
    mass drops out)."""
    rng = np.random.default_rng(8)
    for _ in range(100):
        m_Q, m_l, l = rng.uniform(0.5, 2.0), rng.uniform(0.1, 1.5), rng.uniform(0.3, 2.0)
        plant = SpatialPlant(m_Q=m_Q, m_l=m_l, l=l, cable_model=0)
        q = [0.0, 0.0, 0.0, rng.uniform(-1.2, 1.2), rng.uniform(-1.5, 1.5),
             rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-3, 3)]
        qd = list(rng.uniform(-3, 3, 8))
        u = (rng.uniform(2, 40), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1))
        qdd = plant.accelerations(q, qd, *u)  # q: (x, y, z, theta_l, phi_l, phi, theta, psi)
        got = swing_accelerations((q[4], q[3], qd[4], qd[3]), u[0] / (m_Q * l), thrust_axis(*q[5:8]))
        np.testing.assert_allclose(got, (qdd[4], qdd[3]), rtol=1e-11, atol=1e-11)


def test_in_the_plane_it_is_the_planar_filters_equation():
    rng = np.random.default_rng(2)
    for _ in range(50):
        phi_l, theta, phi_l_dot, u1 = rng.uniform(-1.5, 1.5), rng.uniform(-0.6, 0.6), rng.uniform(-3, 3), 20.0
        pdd, tdd = swing_accelerations((phi_l, 0.0, phi_l_dot, 0.0), u1 / 0.75, thrust_axis(0.0, theta, 0.0))
        assert pdd == pytest.approx(-swing_gain(1.0, 0.5, 0.75, 0.0) * u1 * math.sin(phi_l - theta), rel=1e-12)
        assert tdd == 0.0


STEP = ((0.4, -0.3, 1.2, -0.8), 20.0 / 0.75, ((0.05, 0.1, 0.3), (0.06, 0.11, 0.3), (0.07, 0.12, 0.3)), 0.01)


def test_rk4_step_matches_dop853():
    x, ku, stages, dt = STEP
    attitudes = [stages[0], stages[2]]

    def rhs(t, y):
        a = [attitudes[0][i] + (attitudes[1][i] - attitudes[0][i]) * t / dt for i in range(3)]
        return [y[2], y[3], *swing_accelerations(tuple(y), ku, thrust_axis(*a))]
    ref = solve_ivp(rhs, (0.0, dt), x, method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
    b3 = tuple(thrust_axis(*a) for a in stages)
    assert np.abs(np.array(rk4_step(x, ku, b3, dt)) - ref).max() < 1e-8


def test_complex_step_jacobian_equals_central_differences():
    x, ku, stages, dt = STEP
    b3 = tuple(thrust_axis(*a) for a in stages)
    _, F = step_and_jacobian(x, ku, b3, dt)
    h = 1e-6
    for j in range(4):
        plus, minus = list(x), list(x)
        plus[j] += h
        minus[j] -= h
        column = (np.array(rk4_step(tuple(plus), ku, b3, dt)) - np.array(rk4_step(tuple(minus), ku, b3, dt))) / (2 * h)
        np.testing.assert_allclose(np.array(F)[:, j], column, rtol=0, atol=1e-8)


def test_filter_matches_filterpy_extended_kalman_filter():
    """Same data: mean and covariance equal filterpy's EKF (joint 2-D update,
    Joseph form) to 1e-12 after every step."""
    rng = np.random.default_rng(4)
    q_w, r_v, dt, m_Q, l = 0.05, 0.01, 0.01, 1.2, 0.9
    f = CableAngleEKF3D(m_Q=m_Q, l=l, q_w=q_w, r_v=r_v, phi_l_hat_0=0.1, theta_l_dot_hat_0=-0.2,
                        P_phi_l_0=0.5, P_theta_l_0=0.3, P_phi_l_dot_0=2.0, P_theta_l_dot_0=1.5)
    ref = ExtendedKalmanFilter(dim_x=4, dim_z=2)
    ref.x = np.array([[0.1], [0.0], [0.0], [-0.2]])  # (phi_l, theta_l, phi_l_dot, theta_l_dot)
    ref.P = np.diag([0.5, 0.3, 2.0, 1.5])
    ref.R = r_v * np.eye(2)
    Q2 = Q_continuous_white_noise(2, dt, q_w)
    ref.Q = np.zeros((4, 4))
    for i in range(2):  # (angle i, rate i) at indices (i, i + 2)
        ref.Q[np.ix_([i, i + 2], [i, i + 2])] = Q2
    H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    attitude, u1 = (0.0, 0.02, 0.1), 14.0
    y = np.array([0.3, -0.2]) + 0.1 * rng.standard_normal(2)
    f.start(0.0, *y, u1, *attitude)
    ref.update(y.reshape(2, 1), HJacobian=lambda x: H, Hx=lambda x: H @ x)
    for n in range(300):
        t = n * dt
        new = (0.1 * math.sin(t), 0.2 * math.sin(2.0 * t), 0.1 + 0.05 * t)
        u1 = 14.7 + 3.0 * math.sin(t)
        y = np.array([0.4 * math.sin(3.0 * t), 0.3 * math.cos(2.5 * t)]) + 0.1 * rng.standard_normal(2)
        f.advance(t, dt, *y, u1, *new)
        mid = tuple(0.5 * (a + b) for a, b in zip(attitude, new))
        b3 = (thrust_axis(*attitude), thrust_axis(*mid), thrust_axis(*new))
        x_new, F = step_and_jacobian(tuple(ref.x.ravel()), u1 / (m_Q * l), b3, dt)
        ref.F = np.array(F)
        ref.predict()
        ref.x = np.array(x_new).reshape(4, 1)
        ref.update(y.reshape(2, 1), HJacobian=lambda x: H, Hx=lambda x: H @ x)
        attitude = new
        np.testing.assert_allclose(f.x, ref.x.ravel(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.P, ref.P, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name,value", [("l", 0.0), ("m_Q", -1.0), ("r_v", 0.0), ("q_w", -1e-4),
                                        ("P_phi_l_0", -1.0), ("P_theta_l_dot_0", -1e-9),
                                        ("theta_l_hat_0", math.inf), ("l", math.nan)])
def test_invalid_parameter_is_rejected_by_name(name, value):
    with pytest.raises(ModelInputError, match=rf"^{name} must .*got {value!r}$"):
        CableAngleEKF3D(**{name: value})


def test_prior_has_the_planar_filters_names_per_axis():
    """The planar EKF's prior (and r_v, q_w) under the same names, the lateral
    axis's under theta_l's; the old names are refused by name."""
    planar = {p.name: p for p in PLANAR_PARAMETERS}
    spatial = {p.name: p for p in PARAMETERS}
    for name in ("r_v", "q_w", "phi_l_hat_0", "phi_l_dot_hat_0", "P_phi_l_0", "P_phi_l_dot_0"):
        assert (spatial[name].default, spatial[name].unit, spatial[name].bound) == \
            (planar[name].default, planar[name].unit, planar[name].bound)
        lateral = spatial.get(name.replace("phi_l", "theta_l"))
        assert (lateral.default, lateral.unit, lateral.bound) == (planar[name].default, planar[name].unit,
                                                                  planar[name].bound)
    f = CableAngleEKF3D(phi_l_hat_0=0.1, phi_l_dot_hat_0=0.2, theta_l_hat_0=0.3, theta_l_dot_hat_0=0.4,
                        P_phi_l_0=1.5, P_phi_l_dot_0=2.5, P_theta_l_0=3.5, P_theta_l_dot_0=4.5)
    assert f.estimates == (0.1, 0.2, 0.3, 0.4) and f.variances == (1.5, 2.5, 3.5, 4.5)
    assert f.P == [[1.5, 0, 0, 0], [0, 3.5, 0, 0], [0, 0, 2.5, 0], [0, 0, 0, 4.5]]
    for old in ("P_angle_0", "P_rate_0"):
        with pytest.raises(ModelInputError, match=rf"^unknown filter parameter\(s\): {old};"):
            CableAngleEKF3D(**{old: 0.5})


@pytest.mark.parametrize("name", ["phi_l_meas", "theta_l_meas", "u1", "phi", "theta", "psi"])
def test_non_finite_input_is_rejected_by_name(name):
    f = CableAngleEKF3D()
    inputs = dict(phi_l_meas=0.1, theta_l_meas=0.0, u1=14.7, phi=0.0, theta=0.0, psi=0.0)
    f.start(0.0, **inputs)
    with pytest.raises(ModelInputError, match=rf"^{name} must be finite, got nan$"):
        f.advance(0.0, 0.01, **{**inputs, name: math.nan})
