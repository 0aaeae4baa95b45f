"""Tests of the spatial quad-payload plant (``fmus/plant3d``).

The references are independent of the code under test: Kane's method in
``sympy.physics.mechanics`` (reference frames oriented by sympy itself, rigid
bodies, loads as forces and torques: no hand-written Euler-rate map, no
Lagrangian), the planar plant, conservation laws, symmetry, numpy's linear
algebra and finite differences.  One test regenerates ``equations.py`` with the
derivation script and compares what it computes (and, with the sympy that
generated it, its text), so the checked-in file cannot drift.
"""
import importlib.util
import inspect
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from fmus.checks import ModelInputError
from fmus.plant.model import SUBSTEPS as PLANAR_SUBSTEPS
from fmus.plant.model import PlanarPlant
from fmus.plant3d import equations
from fmus.plant3d.model import (ANGLE_LIMIT_DEG, DEFAULTS, STATE_NAMES, SpatialPlant, from_planar,
                                to_planar)
from helpers import bad_value_pattern, rigid_if_inertia
from kane_reference import PARAM_NAMES, KaneModel  # noqa: F401  (PARAM_NAMES: the parameters' order)

ROOT = Path(__file__).resolve().parents[2]
DT = 0.01
OUT_OF_PLANE = (1, 3, 5, 7, 9, 11, 13, 15)  # y, theta_l, phi, psi and their rates


# -- helpers ------------------------------------------------------------------
def random_params(rng, point_mass=None):
    p = dict(m_Q=rng.uniform(0.3, 3.0), m_l=rng.uniform(0.05, 2.0), l=rng.uniform(0.2, 2.0),
             g=rng.uniform(1.0, 20.0), I_xx=rng.uniform(0.005, 0.1), I_yy=rng.uniform(0.005, 0.1),
             I_zz=rng.uniform(0.005, 0.1), I_l=rng.uniform(0.0, 0.5))
    if point_mass is True or (point_mass is None and rng.uniform() < 1 / 3):
        p["I_l"] = 0.0
    return p


def random_state(rng, angle=1.2, rate=3.0, pos=2.0):
    """Positions, swing and attitude angles well inside the limits, random rates."""
    q = [rng.uniform(-pos, pos) for _ in range(3)] + [rng.uniform(-angle, angle) for _ in range(5)]
    qd = [rng.uniform(-2, 2) for _ in range(3)] + [rng.uniform(-rate, rate) for _ in range(5)]
    return tuple(q + qd)


def random_inputs(rng, plant):
    return (rng.uniform(0.0, 3.0) * plant.hover_thrust(), *rng.uniform(-0.05, 0.05, 3))


def mirror(state):
    """Reflection y -> -y: y, theta_l, phi, psi and their rates change sign."""
    return tuple(-v if i in OUT_OF_PLANE else v for i, v in enumerate(state))


def mirror_inputs(u):
    # Torque is a pseudovector: under y -> -y its body x and z components flip.
    return (u[0], -u[1], u[2], -u[3])


def simulate(plant, state, inputs, n, dt=DT, substeps=None):
    kw = {} if substeps is None else {"substeps": substeps}
    states, tensions = [tuple(state)], []
    for _ in range(n):
        state, t_min = plant.step(state, inputs, dt, **kw)
        states.append(state)
        tensions.append(t_min)
    return np.array(states), np.array(tensions)


@pytest.fixture(scope="module")
def kane():
    return KaneModel()


def random_cases(seed, n):
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        p = random_params(rng)
        plant = SpatialPlant(**rigid_if_inertia(p))
        cases.append((p, plant, random_state(rng), random_inputs(rng, plant)))
    return cases


# -- 1. against the independent derivation -------------------------------------------
def test_equations_match_kanes_method(kane):
    """M, f_ext - C qd - G, the accelerations, body rates, payload position,
    energy and cable tension equal Kane's method at 100 random states, inputs
    and parameter sets (point mass and I_l > 0)."""
    n_inertia = 0
    for p, plant, state, u in random_cases(seed=1, n=100):
        q, qd = state[:8], state[8:]
        mass_ref, forcing_ref = kane.mass_and_forcing(state, u, p)
        M, rhs = equations.dynamics(q, qd, u, plant.p)
        scale = 1.0 + np.abs(forcing_ref).max()
        np.testing.assert_allclose(np.array(M), mass_ref, rtol=0, atol=1e-12 * (1 + np.abs(mass_ref).max()))
        np.testing.assert_allclose(np.array(rhs), forcing_ref, rtol=0, atol=1e-12 * scale)
        ref = kane.accelerations(state, u, p)
        got = np.array(plant.accelerations(q, qd, *u))
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref).max()))
        np.testing.assert_allclose(np.array(plant.derivatives(state, u)), np.concatenate([qd, ref]),
                                   rtol=1e-10, atol=1e-10 * (1 + np.abs(ref).max()))
        np.testing.assert_allclose(plant.body_rates(state), kane.body_rates(state), rtol=0, atol=1e-13)
        np.testing.assert_allclose(plant.payload_position(state), kane.payload_position(state, p),
                                   rtol=0, atol=1e-13)
        e_ref = kane.energy(state, p)
        assert plant.energy(state) == pytest.approx(e_ref, rel=1e-12, abs=1e-12)
        t_ref = kane.tension(state, u, p)
        assert plant.cable_tension(state, u) == pytest.approx(t_ref, rel=1e-9, abs=1e-9 * scale)
        n_inertia += p["I_l"] > 0
    assert n_inertia >= 50


def test_generated_solver_matches_numpy():
    for p, plant, state, u in random_cases(seed=2, n=50):
        M, rhs = equations.dynamics(state[:8], state[8:], u, plant.p)
        np.testing.assert_allclose(equations.solve(M, rhs), np.linalg.solve(np.array(M), np.array(rhs)),
                                   rtol=1e-11, atol=1e-11 * (1 + np.abs(rhs).max()))


# -- 2. structure of the equations --------------------------------------------------
def test_mass_matrix_symmetric_positive_definite():
    rng = np.random.default_rng(3)
    for p, plant, state, _ in random_cases(seed=3, n=200):
        # also close to the angle limits
        q = list(state[:8])
        if rng.uniform() < 0.3:
            limit = math.radians(ANGLE_LIMIT_DEG) * 0.999
            q[3], q[6] = rng.choice([-1, 1]) * limit, rng.choice([-1, 1]) * limit
        M = np.array(plant.mass_matrix(q))
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        # the block structure the solver relies on
        (a, b), (c, d) = equations.BLOCKS
        assert a == 0 and b == c and d == 8
        assert not M[:b, c:].any() and not M[c:, :b].any()


def _mass(plant, q):
    return np.array(plant.mass_matrix(q))


def test_mdot_minus_2c_is_skew_symmetric():
    """With C from equations.coriolis_matrix and Mdot = dM/dq . qd by central
    differences, Mdot - 2C is skew-symmetric; and C qd is exactly the
    velocity-dependent part of the model's right-hand side."""
    for p, plant, state, _ in random_cases(seed=4, n=50):
        q, qd = np.array(state[:8]), np.array(state[8:])
        eps = 1e-6
        Mdot = (_mass(plant, q + eps * qd) - _mass(plant, q - eps * qd)) / (2 * eps)
        C = np.array(equations.coriolis_matrix(q, qd, plant.p))
        S = Mdot - 2 * C
        scale = 1.0 + np.abs(Mdot).max() + np.abs(C).max()
        np.testing.assert_allclose(S + S.T, 0.0, atol=1e-7 * scale)
        zero = (0.0, 0.0, 0.0, 0.0)
        _, rhs = equations.dynamics(q, qd, zero, plant.p)
        _, rhs0 = equations.dynamics(q, (0.0,) * 8, zero, plant.p)
        np.testing.assert_allclose(C @ qd, np.array(rhs0) - np.array(rhs), rtol=0, atol=1e-12 * scale * 10)
        np.testing.assert_allclose(np.array(rhs0), -np.array(equations.gravity(q, plant.p)), rtol=0, atol=1e-12)
        # the skew property in the form used by passivity arguments
        assert abs(qd @ S @ qd) < 1e-6 * scale * (1 + qd @ qd)


# -- 3. conservation, power, symmetry -----------------------------------------------------
def test_energy_conserved_without_input():
    """No thrust, no torque: the energy stays constant over 10 s of 0.01 s
    steps (free fall of quad and payload, the payload whirling about the
    common centre of mass at up to 3 rad/s, and a torque-free tumbling quad).

    In free fall the cable direction sweeps a great circle at constant rate;
    the swing rates are chosen so that it stays away from the y axis, where
    the swing coordinates are singular (|theta_l| < ANGLE_LIMIT_DEG)."""
    rng = np.random.default_rng(5)
    worst = 0.0
    for k in range(5):
        p = random_params(rng) if k else dict(DEFAULTS)
        plant = SpatialPlant(**rigid_if_inertia(p))
        state = list(random_state(rng, angle=0.5, rate=0.05))
        state[12] = rng.uniform(-3.0, 3.0)  # phi_l_dot: whirl mostly in the x-z plane
        state[11] = rng.uniform(-0.1, 0.1)  # theta_l_dot
        states, _ = simulate(plant, tuple(state), (0.0, 0.0, 0.0, 0.0), 1000)
        energies = np.array([plant.energy(s) for s in states])
        scale = np.abs(energies).max() + 1.0
        drift = np.abs(energies - energies[0]).max() / scale
        worst = max(worst, drift)
    assert worst < 1e-9, worst


def test_power_balance():
    """dE/dt = f_ext . qd along the flow: the directional derivative of the
    energy along the model's vector field equals the power of thrust and torques."""
    for p, plant, state, u in random_cases(seed=6, n=50):
        s = np.array(state)
        f = np.array(plant.derivatives(state, u))
        eps = 1e-6
        dE = (plant.energy(s + eps * f) - plant.energy(s - eps * f)) / (2 * eps)
        power = plant.power(state, u)
        assert dE == pytest.approx(power, rel=1e-6, abs=1e-6 * (1 + np.abs(f).max() ** 2))


def test_mirroring_y_mirrors_the_motion():
    """Reflecting y (y, theta_l, phi, psi and rates; tau_x, tau_z) reflects the
    whole trajectory, and states in the plane y = 0 stay in it."""
    rng = np.random.default_rng(7)
    for p, plant, _, u in random_cases(seed=7, n=5):
        state = list(random_state(rng, angle=0.6, rate=1.0))
        state[5:8] = rng.uniform(-0.2, 0.2, 3)  # attitude and its rates small: the thrust stays up
        state[13:16] = rng.uniform(-0.1, 0.1, 3)
        state = tuple(state)
        u = (plant.hover_thrust() * 1.05, *rng.uniform(-2e-3, 2e-3, 3))
        a, ta = simulate(plant, state, u, 200)
        b, tb = simulate(plant, mirror(state), mirror_inputs(u), 200)
        mirrored = np.array([mirror(s) for s in a])
        np.testing.assert_allclose(b, mirrored, rtol=0, atol=1e-10 * (1 + np.abs(a).max()))
        np.testing.assert_allclose(tb, ta, rtol=1e-10, atol=1e-10)


# -- 4. the planar restriction ---------------------------------------------------------
PLANAR_CASES = [
    # (planar initial state, u1, tau_y)
    ((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 14.715, 0.0),           # hover
    ((0.0, 0.0, 30 * math.pi / 180, 0.0, 0.0, 0.0, 0.0, 0.0), 14.715, 0.0),  # case 1's release
    ((0.0, 0.0, 0.5, 0.1, 0.0, 0.0, 0.0, 0.0), 15.0, 1e-4),            # reference.csv, slower pitch-up
    ((1.0, 2.0, 1.2, -0.05, 0.3, -0.2, 1.0, 0.01), 16.0, -1e-4),       # large swing, moving
    ((0.0, 0.0, 2.5, 0.0, 0.0, 0.0, 0.0, 0.0), 14.715, 0.0),           # swing over the top
    ((0.0, 10.0, -0.3, 0.2, 3.0, 0.0, -2.0, 0.0), 10.0, 0.0),          # sinking, constant pitch
]


@pytest.mark.parametrize("params", [dict(DEFAULTS), dict(DEFAULTS, m_l=1.3, l=0.4, I_yy=0.05, I_l=0.02)])
def test_planar_restriction_matches_planar_plant(params):
    """In the plane (y, theta_l, phi, psi and rates zero; tau_x = tau_z = 0)
    the spatial plant stepped at 0.01 s for 10 s equals the planar plant to
    1e-9 (states and step-minimum tension), and never leaves the plane."""
    planar = PlanarPlant(**rigid_if_inertia({k: params[k] for k in ("m_Q", "m_l", "l", "g", "I_yy", "I_l")}))
    spatial = SpatialPlant(**rigid_if_inertia(params))
    worst = 0.0
    for s0, u1, tau_y in PLANAR_CASES:
        a, b = from_planar(s0), tuple(s0)
        for _ in range(1000):
            a, ta = spatial.step(a, (u1, 0.0, tau_y, 0.0), DT, substeps=PLANAR_SUBSTEPS)
            b, tb = planar.step(b, u1, tau_y, DT, PLANAR_SUBSTEPS)
            assert all(a[i] == 0.0 for i in OUT_OF_PLANE)
            worst = max(worst, max(abs(x - y) for x, y in zip(to_planar(a), b)), abs(ta - tb))
        assert spatial.energy(a) == pytest.approx(planar.energy(b), rel=1e-9, abs=1e-9)
        assert spatial.cable_tension(a, (u1, 0, tau_y, 0)) == pytest.approx(planar.cable_tension(b, u1, tau_y),
                                                                          rel=1e-12, abs=1e-12)
        x_l, y_l, z_l = spatial.payload_position(a)
        assert (x_l, z_l) == pytest.approx(planar.payload_position(b), abs=1e-12) and y_l == 0.0
        assert spatial.body_rates(a) == pytest.approx((0.0, b[7], 0.0), abs=0)
    assert worst < 1e-9, worst


def test_planar_restriction_accelerations():
    """At random planar states the accelerations are the planar ones and the
    out-of-plane accelerations vanish exactly."""
    rng = np.random.default_rng(8)
    for _ in range(100):
        p = random_params(rng)
        planar = PlanarPlant(**rigid_if_inertia({k: p[k] for k in ("m_Q", "m_l", "l", "g", "I_yy", "I_l")}))
        spatial = SpatialPlant(**rigid_if_inertia(p))
        s = (*rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi), rng.uniform(-1.4, 1.4),
             *rng.uniform(-3, 3, 4))
        u1, tau_y = rng.uniform(0, 3) * planar.hover_thrust(), rng.uniform(-1, 1)
        d3 = spatial.derivatives(from_planar(s), (u1, 0.0, tau_y, 0.0))
        d2 = planar.derivatives(s, u1, tau_y)
        assert all(d3[i] == 0.0 for i in OUT_OF_PLANE)
        np.testing.assert_allclose(to_planar(d3), d2, rtol=1e-12, atol=1e-12 * (1 + np.abs(d2).max()))


# -- 5. the generated file -----------------------------------------------------------
def _load(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _flat(value):
    """Every number in nested tuples (dynamics returns (M, rhs)), as one array."""
    if isinstance(value, (tuple, list)):
        return np.concatenate([_flat(v) for v in value]) if value else np.empty(0)
    return np.array([value], dtype=float)


def _public(module):
    return {name for name, value in vars(module).items() if not name.startswith("_") and name != "math"}


def test_generated_equations_are_up_to_date(tmp_path):
    """``python fmus/plant3d/derive.py --out FILE`` writes a module with the
    names of the checked-in ``equations.py`` that computes the same numbers
    (every function at 40 random arguments, to 1e-12 relative), whatever
    sympy's version (``pyproject.toml`` asks for >= 1.12; another version may
    print the expressions differently); with the version that generated the
    checked-in file, the very same text.  Regenerate with
    ``python -m fmus.plant3d.derive``."""
    path = ROOT / "fmus" / "plant3d" / "equations.py"
    out = tmp_path / "equations.py"
    subprocess.run([sys.executable, str(ROOT / "fmus" / "plant3d" / "derive.py"), "--out", str(out)],
                   check=True, capture_output=True, text=True, cwd=tmp_path)
    checked_in, fresh = _load(path, "checked_in_equations"), _load(out, "fresh_equations")
    stale = "fmus/plant3d/equations.py is stale: run python -m fmus.plant3d.derive"
    assert _public(fresh) == _public(checked_in), stale
    rng = np.random.default_rng(367)
    for name in sorted(_public(checked_in)):
        ours, theirs = getattr(checked_in, name), getattr(fresh, name)
        if not callable(ours):
            assert ours == theirs, (name, stale)
            continue
        assert inspect.signature(ours) == inspect.signature(theirs), (name, stale)
        for _ in range(40):
            p = random_params(rng)
            state = random_state(rng)
            values = dict(q=state[:8], qd=state[8:], qdd=tuple(rng.uniform(-5.0, 5.0, 8)),
                          u=random_inputs(rng, SpatialPlant(**rigid_if_inertia(p))), p=tuple(p[n] for n in PARAM_NAMES))
            values["M"], values["b"] = checked_in.dynamics(values["q"], values["qd"], values["u"], values["p"])
            args = [values[a] for a in inspect.signature(ours).parameters]
            expected, got = _flat(ours(*args)), _flat(theirs(*args))
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * (1.0 + np.abs(expected).max()),
                                       err_msg=f"{name}: {stale}")
    recorded = re.search(r"\(sympy ([^)]+)\)", path.read_text()).group(1)
    if recorded == sp.__version__:
        assert out.read_text() == path.read_text(), stale


def test_generated_equations_need_only_math():
    source = (ROOT / "fmus" / "plant3d" / "equations.py").read_text()
    imports = re.findall(r"^\s*(?:import|from)\s+(\S+)", source, flags=re.M)
    assert imports == ["math"]


# -- 6. errors -----------------------------------------------------------------
@pytest.mark.parametrize("angle", ["theta", "theta_l"])
def test_angle_singularity_raises(angle):
    plant = SpatialPlant()
    i = STATE_NAMES.index(angle)
    limit = math.radians(ANGLE_LIMIT_DEG)
    for value in (limit + 1e-9, -limit - 1e-9, math.pi / 2, -math.pi / 2, 3.0, math.nan):
        state = [0.0] * 16
        state[i] = value
        # the angle itself, not the other one ("theta" is inside "theta_l")
        named = bad_value_pattern(angle, value) if math.isnan(value) else \
            rf"^{angle} = {re.escape(repr(value))} rad .*\|{angle}\| must stay below 85 deg"
        with pytest.raises(ModelInputError, match=named):
            plant.accelerations(state[:8], state[8:], 14.715, 0, 0, 0)
        with pytest.raises(ModelInputError, match=named):
            plant.step(state, (14.715, 0, 0, 0), DT)
    state = [0.0] * 16
    state[i] = limit * 0.999
    plant.step(state, (0.0, 0, 0, 0), DT)  # inside: fine


def test_pitching_through_90_degrees_raises_before_nans():
    """A constant pitch torque turns the quad towards 90 deg: the plant
    raises ModelInputError, naming theta, and every state before it is finite."""
    plant = SpatialPlant()
    state = from_planar((0, 0, 0, 0, 0, 0, 0, 0))
    states = []
    with pytest.raises(ModelInputError, match=r"^theta = .* must stay below 85 deg.*singular"):
        for _ in range(10000):
            state, _ = plant.step(state, (plant.hover_thrust(), 0.0, 0.01, 0.0), DT)
            states.append(state)
    assert len(states) > 100 and np.isfinite(states).all()
    assert abs(states[-1][6]) < math.radians(ANGLE_LIMIT_DEG) + 0.01


@pytest.mark.parametrize("name,value", [
    ("m_Q", 0.0), ("m_Q", -1.0), ("m_l", -0.1), ("l", 0.0), ("g", 0.0), ("I_xx", 0.0), ("I_yy", -0.01),
    ("I_zz", 0.0), ("I_l", -1.0), ("l", math.nan), ("I_xx", math.inf)])
def test_invalid_parameters_name_the_parameter(name, value):
    with pytest.raises(ModelInputError, match=bad_value_pattern(name, value)):
        SpatialPlant(**rigid_if_inertia(dict(DEFAULTS, **{name: value})))


def test_payload_without_inertia_rejected():
    with pytest.raises(ModelInputError, match="^m_l and I_l are both 0"):
        SpatialPlant(**rigid_if_inertia(dict(DEFAULTS, m_l=0.0, I_l=0.0)))
    SpatialPlant(**rigid_if_inertia(dict(DEFAULTS, m_l=0.0, I_l=0.1)))  # a swinging disc, no mass: allowed


def test_parameters_in_the_order_of_the_generated_equations():
    from fmus.plant3d.model import PARAMETERS

    plant = SpatialPlant()
    assert tuple(p.name for p in PARAMETERS) == PARAM_NAMES == equations.PARAM_NAMES
    assert plant.p == tuple(DEFAULTS[name] for name in PARAM_NAMES) == (1.0, 0.5, 0.75, 9.81, 0.01, 0.02, 0.03, 0.0)
