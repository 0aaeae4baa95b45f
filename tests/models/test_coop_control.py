"""Tests of the cooperative controller (``fmus/coop_allocation``, ``fmus/coop_controller``).

References: the static case solved by hand (N quads holding a payload at rest
on cables spread by ``alpha``: tension ``m_l g / (N cos alpha)`` at
``alpha`` from vertical, each quad's thrust and tilt from its force balance),
the wrench the cable forces must sum to (numpy), and scipy's rotations.
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fmus.checks import ModelInputError
from fmus.coop_allocation.component import CoopAllocation2, coop_allocation_class
from fmus.coop_allocation.model import Allocation
from fmus.coop_controller.component import CoopController
from fmus.coop_controller.model import CoopVehicleController
from fmus.coop_rotortm import ROTORTM

G = 9.81
GAINS = dict(K_x=1.0, K_v=2.0, K_z=2.0, K_vz=3.0, K_R=(16.0, 16.0, 16.0), K_Omega=(8.0, 8.0, 8.0))


def _rows(R):
    return tuple(tuple(row) for row in R)


def _circle(n, radius=0.3, z=0.02):
    return [(radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n), z) for i in range(n)]


@pytest.mark.parametrize("n", [2, 3, 4, 6])
@pytest.mark.parametrize("rigid", [False, True], ids=["point-mass", "rigid-body"])
def test_the_static_case_is_the_hand_solved_one(n, rigid):
    """N quads evenly around a payload at rest at its commanded pose: every
    cable pulls m_l g / (N cos alpha) at alpha from vertical, outwards; each
    quad is to sit l along that direction from its attachment point; and
    the vehicle controller there, at the attitude it asks for, commands the
    thrust sqrt((m g + T cos alpha)^2 + (T sin alpha)^2) at the tilt
    atan(T sin alpha / (m g + T cos alpha)) and no torque."""
    m_l, alpha, l, m_Q = 0.7, math.radians(25.0), 0.9, 0.25
    r = _circle(n)
    model = Allocation(m_l, (0.01, 0.012, 0.02) if rigid else None, r if rigid else None, [l] * n, G, alpha, GAINS)
    R = _rows(np.eye(3))
    X = (0.4, -0.2, 1.5)
    vehicles, a = model.commands(X, (0.0,) * 3, R, (0.0,) * 3, X, (0.0,) * 3, (0.0,) * 3, 0.0)
    T = m_l * G / (n * math.cos(alpha))
    controller = CoopVehicleController(m_Q=m_Q, g=G)
    for i, (X_d, V_d, mu) in enumerate(vehicles):
        out = np.array([math.cos(2 * math.pi * i / n), math.sin(2 * math.pi * i / n), 0.0])
        q = math.sin(alpha) * out + math.cos(alpha) * np.array([0.0, 0.0, 1.0])
        assert np.linalg.norm(mu) == pytest.approx(T, rel=1e-12)
        assert np.max(np.abs(np.array(mu) - T * q)) < 1e-12
        P = np.array(X) + (np.array(r[i]) if rigid else 0.0)
        assert np.max(np.abs(np.array(X_d) - (P + l * q))) < 1e-12
        assert V_d == (0.0, 0.0, 0.0)
        # the vehicle at its commanded position, at rest, tilted as it will be asked to be
        tilt = math.atan2(T * math.sin(alpha), m_Q * G + T * math.cos(alpha))
        thrust = math.hypot(m_Q * G + T * math.cos(alpha), T * math.sin(alpha))
        b3 = np.array(mu) + m_Q * G * np.array([0.0, 0.0, 1.0])
        assert math.acos(b3[2] / np.linalg.norm(b3)) == pytest.approx(tilt, rel=1e-12)
        b2 = np.cross(b3, [1.0, 0.0, 0.0])
        b2 /= np.linalg.norm(b2)
        Rd = np.column_stack([np.cross(b2, b3 / np.linalg.norm(b3)), b2, b3 / np.linalg.norm(b3)])
        psi, theta, phi = Rotation.from_matrix(Rd).as_euler("ZYX")
        v = dict(zip(("x_Q", "y_Q", "z_Q"), X_d), vx_Q=0.0, vy_Q=0.0, vz_Q=0.0, phi=phi, theta=theta, psi=psi,
                 omega_x=0.0, omega_y=0.0, omega_z=0.0, **dict(zip(("x_d", "y_d", "z_d"), X_d)),
                 vx_d=0.0, vy_d=0.0, vz_d=0.0, ax_d=0.0, ay_d=0.0, az_d=0.0,
                 **dict(zip(("mu_x", "mu_y", "mu_z"), mu)))
        u1, tau_x, tau_y, tau_z = controller.control(v)
        assert u1 == pytest.approx(thrust, rel=1e-12)
        assert max(abs(tau_x), abs(tau_y), abs(tau_z)) < 1e-15


def test_the_cable_forces_give_the_commanded_wrench():
    """At random attitudes, errors and rates: the cable forces sum to F_d and
    their moments about the payload's centre to R M_d (the box of four:
    every moment is reachable)."""
    m_l, J_l, attach = ROTORTM[4]
    r = [a for a, _ in attach]
    model = Allocation(m_l, J_l, r, [b for _, b in attach], G, math.radians(15.0), GAINS)
    rng = np.random.default_rng(2)
    for _ in range(20):
        R = Rotation.from_euler("ZYX", rng.uniform(-0.4, 0.4, 3)).as_matrix()
        X, V, W = (tuple(rng.uniform(-1, 1, 3)) for _ in range(3))
        Xd, Vd, Ad = (tuple(rng.uniform(-1, 1, 3)) for _ in range(3))
        F, M = model.wrench(X, V, _rows(R), W, Xd, Vd, Ad, 0.3)
        mu = np.array(model.cable_forces(_rows(R), F, M))
        assert np.max(np.abs(mu.sum(axis=0) - F)) < 1e-12
        moment = sum(np.cross(R @ np.array(ri), mi) for ri, mi in zip(r, mu))
        assert np.max(np.abs(moment - R @ np.array(M))) < 1e-12
        # the payload force law itself
        expected = m_l * (np.array(Ad) + [0, 0, G] - np.array([1.0, 1.0, 2.0]) * (np.array(X) - Xd)
                          - np.array([2.0, 2.0, 3.0]) * (np.array(V) - Vd))
        assert np.max(np.abs(np.array(F) - expected)) < 1e-12


def test_the_bar_takes_no_gain_about_its_own_axis():
    """RotorTM's bar: its attachment points lie on its body y axis, so the
    allocation's defaults put no attitude gain on it (docs/coop.md)."""
    p = CoopAllocation2.defaults()
    assert p["K_R_y"] == 0.0 and p["K_Omega_y"] == 0.0 and p["K_R_x"] > 0.0 and p["K_R_z"] > 0.0
    p3 = coop_allocation_class(3).defaults()
    assert min(p3["K_R_x"], p3["K_R_y"], p3["K_R_z"]) > 0.0


def test_the_tilt_of_the_commanded_force_is_bounded():
    c = CoopVehicleController(theta_max=math.radians(30.0))
    v = {p.name: 0.0 for p in CoopController.ports("input")}
    v["x_d"] = 100.0  # far away: the position feedback alone would tilt the force almost horizontal
    F = c.force(v)
    assert math.degrees(math.atan2(math.hypot(F[0], F[1]), F[2])) == pytest.approx(30.0, rel=1e-12)
    assert F[0] > 0.0 and F[1] == 0.0


def test_the_internal_move_and_the_reference_inputs():
    """reference_mode 0: the shaped move from the start to the target from
    t_move; reference_mode 1: the trajectory component's inputs."""
    cls = CoopAllocation2
    payload = {name: 0.0 for name in ("x_l", "y_l", "z_l", "vx_l", "vy_l", "vz_l", "roll_l", "pitch_l", "yaw_l",
                                      "omega_x_l", "omega_y_l", "omega_z_l")}
    reference = dict(x_d=1.0, y_d=2.0, z_d=3.0, vx_d=0.0, vy_d=0.0, vz_d=0.0, ax_d=0.0, ay_d=0.0, az_d=0.0,
                     psi_d=0.0)
    internal = cls(**dict(cls.defaults(), x_ref=2.0, t_move=1.0))
    assert internal.start(0.0, dict(payload, **reference))["x_l_ref"] == 0.0
    late = internal.step(99.99, 0.01, dict(payload, **reference))
    assert late["x_l_ref"] == pytest.approx(2.0, abs=1e-12)
    external = cls(**dict(cls.defaults(), reference_mode=1))
    out = external.start(0.0, dict(payload, **reference))
    assert (out["x_l_ref"], out["y_l_ref"], out["z_l_ref"]) == (1.0, 2.0, 3.0)


@pytest.mark.parametrize("change, message", [(dict(reference_mode=2), "reference_mode"),
                                             (dict(alpha=2.0), "alpha"),
                                             (dict(payload_model=5), "payload_model")])
def test_bad_allocation_parameters_are_refused(change, message):
    with pytest.raises(ModelInputError, match=message):
        CoopAllocation2(**dict(CoopAllocation2.defaults(), **change))


def test_a_non_finite_input_is_refused_by_name():
    c = CoopVehicleController()
    v = {p.name: 0.0 for p in CoopController.ports("input")}
    v["mu_y"] = math.nan
    with pytest.raises(ModelInputError, match="mu_y"):
        c.control(v)
