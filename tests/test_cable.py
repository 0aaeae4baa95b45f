"""Tests of the cable (``fmus/cable.py``) in both plants: the external-force
hook, the taut/slack hybrid and its jerk, against references written here in
Cartesian coordinates (Newton's law for quad and payload with the cable's
tension as the constraint force), independently of the plants' swing
coordinates."""
import math

import numpy as np
import pytest

from fmus.plant.model import PlanarPlant
from fmus.plant3d.model import SpatialPlant, from_planar


# -- the Cartesian reference ------------------------------------------------------
def newton_taut(X_Q, V_Q, X_l, V_l, F_Q, F_l, m_Q, m_l, g):
    """Accelerations of quad and payload and the tension of an inextensible
    cable, from ``m_Q a_Q = F_Q - T n - m_Q g e_z``, ``m_l a_l = F_l + T n - m_l g e_z``
    (``F_Q`` includes the thrust, ``n`` from payload to quad) and the
    constraint ``d^2/dt^2 |X_Q - X_l|^2 / 2 = 0``."""
    dim = len(X_Q)
    r = np.subtract(X_Q, X_l)
    w = np.subtract(V_Q, V_l)
    n = r / np.linalg.norm(r)
    e_z = np.zeros(dim)
    e_z[-1] = 1.0
    # unknowns: a_Q (dim), a_l (dim), T
    A = np.zeros((2 * dim + 1, 2 * dim + 1))
    b = np.zeros(2 * dim + 1)
    A[:dim, :dim] = m_Q * np.eye(dim)
    A[:dim, -1] = n
    b[:dim] = np.asarray(F_Q) - m_Q * g * e_z
    A[dim:2 * dim, dim:2 * dim] = m_l * np.eye(dim)
    A[dim:2 * dim, -1] = -n
    b[dim:2 * dim] = np.asarray(F_l) - m_l * g * e_z
    A[-1, :dim] = r
    A[-1, dim:2 * dim] = -r
    b[-1] = -w @ w
    x = np.linalg.solve(A, b)
    return x[:dim], x[dim:2 * dim], x[-1]


def planar_cartesian(state, l):
    x, z, phi, th, vx, vz, pd, om = state
    s, c = math.sin(phi), math.cos(phi)
    return (x, z), (vx, vz), (x - l * s, z - l * c), (vx - l * c * pd, vz + l * s * pd)


def drag(k_Q, k_l, wind):
    """Quadratic drag on both bodies from their air-relative velocities."""
    def forces(X_Q, V_Q, X_l, V_l):
        def one(k, V):
            rel = np.subtract(V, wind)
            return tuple(-k * np.linalg.norm(rel) * rel)
        return one(k_Q, V_Q), one(k_l, V_l)
    return forces


# -- the external-force hook ----------------------------------------------------------
def test_planar_external_forces_enter_as_generalized_forces():
    """Taut, with drag on quad and payload: the plant's accelerations and
    tension equal Newton's with the same Cartesian forces."""
    rng = np.random.default_rng(1)
    plant = PlanarPlant()
    for _ in range(50):
        state = (*rng.uniform(-1, 1, 2), rng.uniform(-1.2, 1.2), rng.uniform(-0.5, 0.5),
                 *rng.uniform(-3, 3, 2), rng.uniform(-3, 3), 0.0)
        u1 = rng.uniform(5, 25)
        forces = drag(rng.uniform(0, 0.5), rng.uniform(0, 0.5), rng.uniform(-5, 5, 2))
        X_Q, V_Q, X_l, V_l = planar_cartesian(state, plant.l)
        F_Q, F_l = forces(X_Q, V_Q, X_l, V_l)
        thrust = u1 * np.array([math.sin(state[3]), math.cos(state[3])])
        a_Q, a_l, T = newton_taut(X_Q, V_Q, X_l, V_l, thrust + F_Q, F_l, plant.m_Q, plant.m_l, plant.g)
        d = plant.derivatives(state, u1, 0.0, forces=forces)
        np.testing.assert_allclose(d[4:6], a_Q, rtol=0, atol=1e-11)
        # the payload's acceleration from the swing coordinates
        phi, pd, pdd = state[2], state[6], d[6]
        s, c = math.sin(phi), math.cos(phi)
        a_l_plant = (d[4] - plant.l * (c * pdd - s * pd * pd), d[5] + plant.l * (s * pdd + c * pd * pd))
        np.testing.assert_allclose(a_l_plant, a_l, rtol=0, atol=1e-11)
        assert plant.cable_tension(state, u1, 0.0, forces=forces) == pytest.approx(T, abs=1e-11)


def test_spatial_external_forces_enter_as_generalized_forces():
    rng = np.random.default_rng(2)
    plant = SpatialPlant()
    for _ in range(30):
        q = (*rng.uniform(-1, 1, 3), *rng.uniform(-1, 1, 2), *rng.uniform(-0.5, 0.5, 3))
        qd = tuple(rng.uniform(-2, 2, 8))
        state = q + qd
        u = (rng.uniform(5, 25), *rng.uniform(-0.05, 0.05, 3))
        forces = drag(rng.uniform(0, 0.5), rng.uniform(0, 0.5), rng.uniform(-5, 5, 3))
        sys = plant.system(u, forces)
        X_l, V_l, _, _ = sys.payload(state)
        X_Q, V_Q = q[:3], qd[:3]
        F_Q, F_l = forces(X_Q, V_Q, X_l, V_l)
        ph, th, ps = q[5:8]
        thrust = u[0] * np.array([math.cos(ph) * math.sin(th) * math.cos(ps) + math.sin(ph) * math.sin(ps),
                                  math.cos(ph) * math.sin(th) * math.sin(ps) - math.sin(ph) * math.cos(ps),
                                  math.cos(ph) * math.cos(th)])
        a_Q, a_l, T = newton_taut(X_Q, V_Q, X_l, V_l, thrust + F_Q, F_l, plant.m_Q, plant.m_l, plant.g)
        d = plant.derivatives(state, u, forces=forces)
        np.testing.assert_allclose(d[8:11], a_Q, rtol=0, atol=1e-10)
        assert plant.cable_tension(state, u, forces=forces) == pytest.approx(T, abs=1e-10)
        # the attitude does not feel the forces (they act at the centre of mass)
        np.testing.assert_allclose(d[13:], plant.derivatives(state, u)[13:], rtol=0, atol=1e-12)


def test_without_forces_the_step_is_bit_for_bit_the_unforced_one():
    """``forces=None`` and forces that return zeros agree to round-off, and
    ``None`` takes the unforced arithmetic (no 0.0 terms added)."""
    zero = lambda *args: ((0.0, 0.0), (0.0, 0.0))  # noqa: E731
    plant = PlanarPlant()
    state = (0.1, 0.2, 0.5, 0.1, 1.0, -0.5, 0.3, 0.02)
    a, _ = plant.step(state, 15.0, 0.001, 0.01)
    b, _ = plant.step(state, 15.0, 0.001, 0.01, forces=zero)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)
    assert plant.system(15.0, 0.0).taut_f.__func__ is type(plant.system(15.0, 0.0)).taut_f
    spatial = SpatialPlant()
    zero3 = lambda *args: ((0.0,) * 3, (0.0,) * 3)  # noqa: E731
    a3, _ = spatial.step(from_planar(state), (15.0, 0.0, 0.001, 0.0), 0.01)
    b3, _ = spatial.step(from_planar(state), (15.0, 0.0, 0.001, 0.0), 0.01, forces=zero3)
    np.testing.assert_allclose(a3, b3, rtol=0, atol=1e-14)
