"""The controllers' online total-mass estimate (fmus/controls.py) and the
thrust limit: the estimate against its closed form on exact data, its
freezing, the closed loop against the plant's true mass and the issue's
altitude targets (planar and spatial), and a climb the thrust limit cannot
follow, without windup (compared with the estimate off)."""
import math

import numpy as np
import pytest

from pure_models import CASE3_PLANT, S, run_spatial_arrays
from fmus.checks import ModelInputError
from fmus.controller.model import PayloadController
from fmus.controller3d.model import PayloadController3D
from fmus.controls import MassEstimate
from fmus.ekf.model import CableAngleEKF
from fmus.plant.model import PlanarPlant
from fmus.sensors import CableAngleSensor

G = 9.81


def test_estimate_is_a_first_order_lag_of_the_momentum_balance():
    """Data of a mass M accelerated by a known thrust: the estimate goes from
    its start to M as 1 - exp(-t/tau), exactly."""
    M_true, M0, tau, dt = 1.8, 1.5, 0.2, 0.01
    est = MassEstimate(M0, tau, G)
    vz = 0.0
    est.start(vz)
    for n in range(1, 101):
        thrust, swing = 20.0 + math.sin(n), 0.3 * math.cos(n)
        vz += dt * ((thrust - swing) / M_true - G)
        est.update(dt, vz, thrust, swing, frozen=False)
        expected = M_true + (M0 - M_true) * math.exp(-n * dt / tau)
        assert est.M_hat == pytest.approx(expected, rel=1e-12)


def test_estimate_freezes_while_saturated_and_in_free_fall():
    est = MassEstimate(1.5, 0.1, G)
    est.start(0.0)
    assert est.update(0.01, 0.0, 30.0, 0.0, frozen=True) == 1.5  # saturated command: no update
    assert est.update(0.01, -0.09, 1.0, 0.0, frozen=False) == 1.5  # falling at 0.9 g: no information
    assert est.update(0.01, -0.09, 20.0, 0.0, frozen=False) > 1.5  # steady at 20 N: heavier than 1.5 kg


@pytest.mark.parametrize("cls", [PayloadController, PayloadController3D])
@pytest.mark.parametrize("name,value", [("tau_M", -0.1), ("tau_M", math.nan), ("u1_max", 0.0), ("u1_max", -5.0)])
def test_bad_parameters_are_refused_by_name(cls, name, value):
    with pytest.raises(ModelInputError, match=rf"^{name} must .*got {value!r}$"):
        cls(**{name: value})


def planar_loop(stop_time, plant_kw, controller_kw, phi_l_0=0.0, estimator="ekf", seed=1):
    """Plant, sensor, EKF and controller in the master's order; returns
    (time, z_Q, z_d, M_hat, u1) arrays and the controller."""
    plant = PlanarPlant(**plant_kw)
    sensor = CableAngleSensor(0.1, seed)
    controller = PayloadController(**controller_kw)
    ekf = CableAngleEKF()
    state = (0.0, 0.0, phi_l_0, 0.0, 0.0, 0.0, 0.0, 0.0)
    truth = estimator == "truth"

    def meas(s):
        phi, phi_dot = (s[2], s[6]) if truth else (ekf.m0, ekf.m1)
        return (s[0], s[1], s[4], s[5], s[3], s[7], phi, phi_dot)

    ekf.start(0.0, sensor.measure(state[2]), 0.0, controller.M * G)
    u1, tau_y, _ = controller.start(0.0, meas(state))
    n = int(round(stop_time / 0.01))
    rows = np.empty((n + 1, 5))
    rows[0] = (0.0, state[1], controller.reference_now[3], controller.mass.M_hat, u1)
    for k in range(n):
        state, _ = plant.step(state, u1, tau_y, 0.01)
        ekf.advance(k * 0.01, 0.01, sensor.measure(state[2]), state[3], u1)
        u1, tau_y, _ = controller.control((k + 1) * 0.01, meas(state))
        rows[k + 1] = ((k + 1) * 0.01, state[1], controller.reference_now[3], controller.mass.M_hat, u1)
    return rows.T


@pytest.mark.parametrize("m_l", [0.25, 0.35, 0.8])
@pytest.mark.parametrize("case", ["case1", "case2"])
def test_unknown_payload_altitude_targets_planar(m_l, case):
    """A plant payload of 0.25 to 0.8 kg, the controller's 0.5 kg: with the
    estimate the steady altitude error by the end of case 1 is <= 1 mm, the
    peak |z_Q - z_d| <= 0.2 m in both cases, and the estimate is the plant's
    true total mass; without it the altitude error is ~(M - M_nominal) g / (M_nominal kp_z)."""
    controller = dict(tau_M=0.1) if case == "case1" else dict(tau_M=0.1, vx_cruise=3.0, t_hover=50.0)
    stop, phi_l_0 = (30.0, math.radians(30.0)) if case == "case1" else (100.0, 0.0)
    t, z, zd, M_hat, _ = planar_loop(stop, dict(m_l=m_l), controller, phi_l_0)
    error = z - zd
    assert np.abs(error).max() <= 0.2
    assert abs(error[-1]) <= 1e-3
    assert M_hat[-1] == pytest.approx(1.0 + m_l, rel=1e-3)
    off = planar_loop(10.0, dict(m_l=m_l), dict(controller, tau_M=0.0), phi_l_0)
    assert abs(off[1][-1]) == pytest.approx(abs(1.0 + m_l - 1.5) * G / (1.5 * 4.0), rel=0.05)


@pytest.mark.parametrize("m_l", [0.25, 0.8])
def test_unknown_payload_altitude_targets_spatial(m_l):
    t, x, _, _, _ = run_spatial_arrays(plant=dict(CASE3_PLANT, m_l=m_l), controller=dict(tau_M=0.1),
                                       noise_seed=1)
    z = x[:, S["z_Q"]]
    assert np.abs(z).max() <= 0.2
    assert abs(z[-1]) <= 1e-3


def test_estimate_off_is_the_nominal_mass_bit_for_bit():
    """tau_M = 0: the controller's outputs are those of the nominal law (the
    mass estimate never moves; the thrust limit does not bind in the cases)."""
    on = PayloadController(tau_M=0.0)
    assert not on.mass.active
    out = planar_loop(5.0, dict(m_l=0.8), dict(tau_M=0.0), math.radians(30.0))
    assert (out[3] == 1.5).all()
    assert out[4].max() < PayloadController().u1_max


def test_climb_beyond_the_thrust_limit_recovers_without_windup():
    """A 20 m climb with a 0.8 kg payload (the controller assumes 0.5 kg) and
    the thrust limited to 1.2 x the true hover thrust: the command saturates
    for seconds.  The estimate is frozen while saturated, stays between its
    start and the true mass (no windup beyond it), and the climb ends on the
    commanded altitude with no overshoot beyond the estimate-off run's (which
    ends 0.49 m low)."""
    M = 1.8
    climb = dict(z_ref=20.0, u1_max=1.2 * M * G)
    t, z, zd, M_hat, u1 = planar_loop(40.0, dict(m_l=0.8), dict(climb, tau_M=0.1), estimator="truth")
    saturated = u1 >= climb["u1_max"]
    assert saturated.sum() * 0.01 >= 2.0  # seconds at the limit
    # frozen: over each step that follows a saturated command, M_hat does not move
    assert (np.diff(M_hat)[saturated[:-1]] == 0.0).all()
    assert 1.5 - 1e-3 <= M_hat.min() and M_hat.max() <= M + 1e-3
    _, z_off, _, _, u1_off = planar_loop(40.0, dict(m_l=0.8), dict(climb, tau_M=0.0), estimator="truth")
    assert (u1_off >= climb["u1_max"]).sum() * 0.01 >= 2.0
    assert z.max() - 20.0 <= max(z_off.max() - z_off[-1], 0.0) + 0.01
    assert abs(z[-1] - 20.0) <= 1e-3 and M_hat[-1] == pytest.approx(M, rel=1e-4)
    assert z_off[-1] - 20.0 < -0.4
