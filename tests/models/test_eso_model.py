"""The extended state observer: its discretization, its gain, and that it
recovers the swing and a constant disturbance from the angle alone."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from fmus.checks import ModelInputError
from fmus.eso.model import CableAngleESO, gain, transition
from helpers import bad_value_pattern


@pytest.mark.parametrize("g, l, dt", [(9.81, 0.75, 0.01), (9.81, 2.0, 0.05), (3.7, 0.3, 0.002)])
def test_transition_is_the_matrix_exponential(g, l, dt):
    A = np.array([[0.0, 1.0, 0.0], [-g / l, 0.0, 1.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(np.array(transition(g, l, dt)), expm(A * dt), rtol=0, atol=1e-14)


@pytest.mark.parametrize("omega_o, dt", [(4.0, 0.01), (10.0, 0.01), (2.0, 0.05)])
def test_gain_places_a_triple_pole_at_exp_minus_omega_dt(omega_o, dt):
    """The characteristic polynomial of (I - L C) Phi is (z - p)^3.  (Its
    eigenvalues of a triple root are ill-conditioned, so the coefficients are
    compared, not the eigenvalues.)"""
    Phi = np.array(transition(9.81, 0.75, dt))
    p = math.exp(-omega_o * dt)
    L = np.array(gain(transition(9.81, 0.75, dt), p))
    E = (np.eye(3) - np.outer(L, [1.0, 0.0, 0.0])) @ Phi
    np.testing.assert_allclose(np.poly(E), np.poly([p, p, p]), rtol=0, atol=1e-12)


def test_observer_recovers_swing_and_constant_disturbance():
    """Noise-free pendulum driven by a constant extra acceleration d: after
    the transient, the estimates equal the truth (computed by solve_ivp)."""
    g, l, d = 9.81, 0.75, 0.3
    truth = solve_ivp(lambda t, x: [x[1], -(g / l) * x[0] + d], (0.0, 20.0), [0.4, 0.0],
                      dense_output=True, rtol=1e-12, atol=1e-12)
    eso = CableAngleESO(g=g, l=l, omega_o=4.0)
    dt = 0.01
    eso.start(0.0, truth.sol(0.0)[0])
    for k in range(2000):
        eso.advance(k * dt, dt, truth.sol((k + 1) * dt)[0])
    phi, phi_dot = truth.sol(20.0)
    assert eso.x[0] == pytest.approx(phi, abs=1e-8)
    assert eso.x[1] == pytest.approx(phi_dot, abs=1e-6)
    assert eso.x[2] == pytest.approx(d, abs=1e-5)
    assert eso.phi_l_ddot_hat == pytest.approx(-(g / l) * phi + d, abs=1e-5)


@pytest.mark.parametrize("name, value", [("g", 0.0), ("l", -1.0), ("omega_o", 0.0), ("omega_o", math.nan),
                                         ("phi_l_hat_0", math.inf)])
def test_invalid_parameters_are_named(name, value):
    with pytest.raises(ModelInputError, match=bad_value_pattern(name, value)):
        CableAngleESO(**{name: value})
