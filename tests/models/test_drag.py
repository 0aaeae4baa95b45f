"""Air drag in both plants (``fmus/air.py`` through the plants' external-force hook).

References built here, independently of the model code: the planar
Euler-Lagrange equations derived with sympy with the drag's generalized forces
from the virtual work of the two Cartesian drag forces; Kane's method with the
drag applied at the two points for the spatial plant (the 3D plant tests'
model, with drag); the closed-form trailing swing angle and pitch of a steady
cruise.
"""
import math
import re

import numpy as np
import pytest
import sympy as sp

from fmus.air import Drag
from fmus.checks import ModelInputError
from fmus.plant.model import PlanarPlant
from fmus.plant3d.model import SpatialPlant, from_planar, to_planar
from kane_reference import KaneModel

PLANAR_PARAMS = ("m_Q", "m_l", "l", "g", "I_yy", "I_l")


class PlanarDragLagrangian:
    """The planar model with drag, from the definitions: positions, the
    Lagrangian, and the generalized forces of thrust, pitch torque and the drag
    ``F_i = -k_i |v_i - w| (v_i - w)`` on each body, ``Q_j = sum_i F_i . d r_i / d q_j``
    (virtual work), ``k_i = rho_air C_d A_i / 2``."""

    def __init__(self):
        t = sp.Symbol("t")
        params = sp.symbols("m_Q m_l l g I_yy I_l", positive=True)
        m_Q, m_l, l, g, I_yy, I_l = params
        u1, tau, k_Q, k_l, w_x, w_z = sp.symbols("u1 tau_y k_Q k_l w_x w_z", real=True)
        q_fun = [sp.Function(n)(t) for n in ("x", "z", "phi", "theta")]
        x, z, phi, th = q_fun
        r_Q = sp.Matrix([x, z])
        r_l = sp.Matrix([x - l * sp.sin(phi), z - l * sp.cos(phi)])
        v_Q, v_l = r_Q.diff(t), r_l.diff(t)
        T = (v_Q.dot(v_Q) * m_Q + v_l.dot(v_l) * m_l + I_l * phi.diff(t) ** 2 + I_yy * th.diff(t) ** 2) / 2
        L = T - (m_Q * g * r_Q[1] + m_l * g * r_l[1])
        w = sp.Matrix([w_x, w_z])

        def drag_force(k, v):
            rel = v - w
            return -k * sp.sqrt(rel.dot(rel)) * rel

        F_Q = sp.Matrix([u1 * sp.sin(th), u1 * sp.cos(th)]) + drag_force(k_Q, v_Q)
        F_l = drag_force(k_l, v_l)
        Q = [F_Q.dot(r_Q.diff(qi)) + F_l.dot(r_l.diff(qi)) + (tau if qi is th else 0) for qi in q_fun]
        eqs = [sp.diff(L, qi.diff(t)).diff(t) - sp.diff(L, qi) - Qi for qi, Qi in zip(q_fun, Q)]
        q = sp.symbols("x z phi theta", real=True)
        qd = sp.symbols("xd zd phid thetad", real=True)
        qdd = sp.symbols("xdd zdd phidd thetadd", real=True)
        subs = [(qi.diff(t, 2), s) for qi, s in zip(q_fun, qdd)] + [(qi.diff(t), s) for qi, s in zip(q_fun, qd)]
        subs += list(zip(q_fun, q))
        eqs = sp.Matrix([sp.expand(sp.sympify(e).subs(subs)) for e in eqs])
        mass = eqs.jacobian(qdd)
        forcing = -eqs.subs({s: 0 for s in qdd})
        args = (*q, *qd, u1, tau, k_Q, k_l, w_x, w_z, *params)
        self._mass = sp.lambdify(args, mass, "numpy")
        self._forcing = sp.lambdify(args, forcing, "numpy")

    def accelerations(self, state, u1, tau_y, k_Q, k_l, wind, p):
        args = (*state, u1, tau_y, k_Q, k_l, *wind, *(p[n] for n in PLANAR_PARAMS))
        return np.linalg.solve(np.array(self._mass(*args), float), np.array(self._forcing(*args), float).ravel())


@pytest.fixture(scope="module")
def planar_lagrangian():
    return PlanarDragLagrangian()


def _random_planar(rng):
    p = dict(m_Q=rng.uniform(0.3, 3.0), m_l=rng.uniform(0.05, 2.0), l=rng.uniform(0.2, 2.0),
             g=rng.uniform(1.0, 20.0), I_yy=rng.uniform(0.005, 0.1), I_l=0.0)
    state = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-1.2, 1.2), rng.uniform(-0.5, 0.5),
             rng.uniform(-8, 8), rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-1, 1))
    air = dict(cd_area_Q=rng.uniform(0.0, 0.1), cd_area_l=rng.uniform(0.0, 0.05), rho_air=rng.uniform(0.9, 1.3))
    wind = (rng.uniform(-10, 10), rng.uniform(-3, 3))
    u1 = rng.uniform(0.5, 2.0) * (p["m_Q"] + p["m_l"]) * p["g"]
    return p, state, air, wind, u1, rng.uniform(-0.5, 0.5)


def test_planar_drag_enters_as_the_lagrangian_generalized_forces(planar_lagrangian):
    """At 60 random states, parameters, drag areas and winds, the plant's
    accelerations with the drag forces passed in equal the sympy Euler-Lagrange
    solution with the drag's virtual work."""
    rng = np.random.default_rng(14)
    for _ in range(60):
        p, state, air, wind, u1, tau_y = _random_planar(rng)
        plant = PlanarPlant(**p)
        forces = Drag(**air).forces(wind)
        got = np.array(plant.derivatives(state, u1, tau_y, forces=forces))
        k_Q, k_l = (0.5 * air["rho_air"] * air[n] for n in ("cd_area_Q", "cd_area_l"))
        ref = planar_lagrangian.accelerations(state, u1, tau_y, k_Q, k_l, wind, p)
        np.testing.assert_allclose(got[:4], state[4:], rtol=0, atol=0)
        np.testing.assert_allclose(got[4:], ref, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref).max()))


def test_no_drag_area_is_no_force_at_all():
    """Both drag areas 0 (the default): no forces callable, the paper's model."""
    assert Drag().forces((5.0, 1.0)) is None
    assert Drag(rho_air=2.0).forces((5.0, 0.0, 1.0)) is None
    assert Drag(cd_area_l=0.01).forces((0.0, 0.0)) is not None


@pytest.mark.parametrize("name, value", [("cd_area_Q", -0.01), ("cd_area_l", -1.0), ("rho_air", -1.225),
                                         ("rho_air", math.nan)])
def test_negative_drag_areas_and_density_are_refused(name, value):
    with pytest.raises(ModelInputError, match=rf"^{name} must be (>= 0|finite), got {re.escape(repr(value))}$"):
        Drag(**{name: value})


@pytest.mark.parametrize("wind, name", [((math.nan, 0.0), "wind_x"), ((0.0, math.inf), "wind_z"),
                                        ((0.0, -math.inf, 0.0), "wind_y")])
def test_non_finite_wind_is_refused(wind, name):
    with pytest.raises(ModelInputError, match=rf"^{name} must be finite, got "):
        Drag(cd_area_Q=0.01).forces(wind)


def test_drag_law():
    """-1/2 rho C_d A |v - w| (v - w) on each body: opposite the air-relative
    velocity, quadratic in its size, each body its own area."""
    planar = Drag(cd_area_Q=2.0, cd_area_l=4.0, rho_air=0.5).forces((0.0, 0.0))
    assert planar(None, (3.0, 4.0), None, (0.0, 0.0)) == ((-7.5, -10.0), (0.0, 0.0))
    headwind = Drag(cd_area_Q=4.0, cd_area_l=1.0, rho_air=1.0).forces((-5.0, 0.0, 0.0))
    assert headwind(None, (0.0, 0.0, 0.0), None, (-5.0, 0.0, 0.0)) == ((-50.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert headwind(None, (0.0, 0.0, 0.0), None, (-5.0, 0.0, 2.0)) == ((-50.0, 0.0, 0.0), (0.0, 0.0, -2.0))


def test_slack_cable_each_body_feels_its_own_drag():
    """Slack, the payload flies ballistically with its drag, the quad under
    thrust, gravity and its drag: the accelerations of Newton's law, in both
    plants (state layouts of their free flight)."""
    air, wind = dict(cd_area_Q=0.03, cd_area_l=0.01, rho_air=1.2), (-5.0, 0.5, 1.0)
    k_Q, k_l = 0.5 * 1.2 * 0.03, 0.5 * 1.2 * 0.01
    v_Q, v_l, theta, u1 = np.array([3.0, -0.2, 1.0]), np.array([2.0, 0.7, -3.0]), 0.2, 12.0

    def newton(k, v, w, m):
        rel = v - np.asarray(w)
        return -k * np.linalg.norm(rel) * rel / m

    planar = PlanarPlant(**PAPER).system(u1, 0.0, Drag(**air).forces((wind[0], wind[2])))
    z = (0.0, 1.0, theta, 0.1, 0.5, v_Q[0], v_Q[2], 0.0, v_l[0], v_l[2])
    d = planar.slack_f(z)
    a_Q = newton(k_Q, v_Q[[0, 2]], (wind[0], wind[2]), PAPER["m_Q"]) + u1 / PAPER["m_Q"] * np.array(
        [math.sin(theta), math.cos(theta)]) - (0.0, PAPER["g"])
    a_l = newton(k_l, v_l[[0, 2]], (wind[0], wind[2]), PAPER["m_l"]) - (0.0, PAPER["g"])
    np.testing.assert_allclose(d[5:7], a_Q, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(d[8:10], a_l, rtol=1e-14, atol=1e-14)

    spatial = SpatialPlant(**PAPER)
    free = spatial.system((u1, 0.0, 0.0, 0.0), None)
    forced = spatial.system((u1, 0.0, 0.0, 0.0), Drag(**air).forces(wind))
    z3 = (0.0, 0.0, 1.0, 0.0, theta, 0.0, 0.1, 0.0, 0.5, *v_Q, 0.0, 0.0, 0.0, *v_l)
    d0, d1 = np.array(free.slack_f(z3)), np.array(forced.slack_f(z3))
    np.testing.assert_allclose(d1[9:12] - d0[9:12], newton(k_Q, v_Q, wind, PAPER["m_Q"]), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(d1[15:18], newton(k_l, v_l, wind, PAPER["m_l"]) - (0.0, 0.0, PAPER["g"]),
                               rtol=1e-14, atol=1e-14)


# -- steady cruise: the trailing swing angle ------------------------------------------
def steady_cruise(p, air, V, wind_x):
    """The closed form of a cruise at constant velocity V along x in a wind
    wind_x: the payload hangs where tension, weight and its drag balance,
    ``tan(phi_l) = D_l / (m_l g)``, and the thrust balances weight and both
    drags, ``tan(theta) = (D_Q + D_l) / ((m_Q + m_l) g)``, with the drags
    ``D_i = 1/2 rho C_d A_i |V - w| (V - w)``."""
    rel = V - wind_x
    D_Q = 0.5 * air["rho_air"] * air["cd_area_Q"] * abs(rel) * rel
    D_l = 0.5 * air["rho_air"] * air["cd_area_l"] * abs(rel) * rel
    M = p["m_Q"] + p["m_l"]
    phi_l = math.atan2(D_l, p["m_l"] * p["g"])
    theta = math.atan2(D_Q + D_l, M * p["g"])
    return phi_l, theta, math.hypot(D_Q + D_l, M * p["g"])


#: case 5's drag areas
AIR = dict(cd_area_Q=0.03, cd_area_l=0.01, rho_air=1.225)
PAPER = dict(m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_yy=0.02, I_l=0.0)


@pytest.mark.parametrize("V, wind_x", [(3.0, 0.0), (3.0, -5.0), (0.0, -5.0), (-2.0, 4.0)])
def test_steady_cruise_is_an_equilibrium_at_the_closed_form_angles(V, wind_x):
    """At the closed-form swing angle, pitch and thrust the cruise does not
    accelerate, in both plants; 1 deg off, it does."""
    phi_l, theta, u1 = steady_cruise(PAPER, AIR, V, wind_x)
    assert phi_l != 0.0
    planar = PlanarPlant(**PAPER)
    forces = Drag(**AIR).forces((wind_x, 0.0))
    state = (0.0, 0.0, phi_l, theta, V, 0.0, 0.0, 0.0)
    assert np.abs(planar.derivatives(state, u1, 0.0, forces=forces)[4:]).max() < 1e-13
    off = (0.0, 0.0, phi_l + math.radians(1.0), theta, V, 0.0, 0.0, 0.0)
    assert abs(planar.derivatives(off, u1, 0.0, forces=forces)[6]) > 1e-3
    spatial = SpatialPlant(**PAPER)
    forces3 = Drag(**AIR).forces((wind_x, 0.0, 0.0))
    d = spatial.derivatives(from_planar(state), (u1, 0.0, 0.0, 0.0), forces=forces3)
    assert np.abs(d[8:]).max() < 1e-12


def test_closed_loop_cruise_trails_at_the_closed_form_angle():
    """The planar controller (which knows nothing of drag) flies the drag
    plant at 3 m/s into a 5 m/s headwind, true swing fed back, no noise: the
    swing settles at the closed-form angle (the controller's swing term leaves
    a steady angle alone once the velocity is steady)."""
    from fmus.controller.model import PayloadController

    plant = PlanarPlant(**PAPER)
    controller = PayloadController(vx_cruise=3.0, t_hover=1000.0)
    forces = Drag(**AIR).forces((-5.0, 0.0))
    state = (0.0,) * 8
    command = controller.start(0.0, _measured(state))[:2]
    dt, phis, thetas, vxs = 0.01, [], [], []
    for k in range(12000):
        state, _ = plant.step(state, *command, dt, forces=forces)
        command = controller.control((k + 1) * dt, _measured(state))[:2]
        if k >= 11000:
            phis.append(state[2])
            thetas.append(state[3])
            vxs.append(state[4])
    phi_l, theta, _ = steady_cruise(PAPER, AIR, 3.0, -5.0)
    assert np.mean(vxs) == pytest.approx(3.0, abs=1e-6)
    assert np.ptp(phis) < 1e-8
    assert np.mean(phis) == pytest.approx(phi_l, abs=1e-8)
    assert np.mean(thetas) == pytest.approx(theta, abs=1e-8)


def _measured(state):
    x, z, phi, theta, vx, vz, phi_dot, omega = state
    return (x, z, vx, vz, theta, omega, phi, phi_dot)


def test_spatial_drag_matches_kanes_method():
    """At 40 random states, inputs, drag areas and 3D winds, the spatial
    plant's accelerations with the drag forces passed in equal Kane's method
    with the drag applied at the two points, with their velocities as Kane's
    kinematics give them."""
    kane = KaneModel(drag=True)
    rng = np.random.default_rng(41)
    for _ in range(40):
        p = dict(m_Q=rng.uniform(0.3, 3.0), m_l=rng.uniform(0.05, 2.0), l=rng.uniform(0.2, 2.0),
                 g=rng.uniform(1.0, 20.0), I_xx=rng.uniform(0.005, 0.1), I_yy=rng.uniform(0.005, 0.1),
                 I_zz=rng.uniform(0.005, 0.1))
        q = (*rng.uniform(-2, 2, 3), *rng.uniform(-1.2, 1.2, 2), *rng.uniform(-0.6, 0.6, 3))
        qd = (*rng.uniform(-8, 8, 3), *rng.uniform(-3, 3, 5))
        hover = (p["m_Q"] + p["m_l"]) * p["g"]
        inputs = (rng.uniform(0.5, 2.0) * hover, *rng.uniform(-0.3, 0.3, 3))
        air = dict(cd_area_Q=rng.uniform(0.0, 0.1), cd_area_l=rng.uniform(0.0, 0.05), rho_air=rng.uniform(0.9, 1.3))
        wind = tuple(rng.uniform(-10, 10, 3))
        plant = SpatialPlant(**p, I_l=0.0)
        got = np.array(plant.derivatives(q + qd, inputs, forces=Drag(**air).forces(wind)))[8:]
        k_Q, k_l = (0.5 * air["rho_air"] * air[n] for n in ("cd_area_Q", "cd_area_l"))
        ref = kane.accelerations(q + qd, inputs + (k_Q, k_l) + wind, dict(p, I_l=0.0))
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * (1 + np.abs(ref).max()))


def test_drag_to_planar_restriction_of_the_spatial_plant():
    """In the plane (no lateral wind) the spatial plant with drag moves as the planar one."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        p, state, air, wind, u1, tau_y = _random_planar(rng)
        planar = PlanarPlant(**p)
        spatial = SpatialPlant(**p, I_xx=0.01, I_zz=0.03)
        a = planar.derivatives(state, u1, tau_y, forces=Drag(**air).forces(wind))
        b = spatial.derivatives(from_planar(state), (u1, 0.0, tau_y, 0.0),
                                forces=Drag(**air).forces((wind[0], 0.0, wind[1])))
        np.testing.assert_allclose(to_planar(b), a, rtol=1e-10, atol=1e-10)
