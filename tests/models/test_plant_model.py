"""Tests of the planar quad-payload plant (``fmus/plant/model.py``).

Every check compares the model with a reference built here, independently of
the code under test: an Euler-Lagrange derivation done with sympy from the
definitions of the positions, energies and generalized forces; scipy's DOP853
at tight tolerances for the integrator; conservation laws; symmetry; and
closed forms from the paper.
"""
import math
import struct

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from fmus import sensors
from fmus.checks import ModelInputError
from fmus.plant.model import DEFAULTS, STATE_NAMES, SUBSTEPS, PlanarPlant, PlanarSystem
from fmus.sensors import CableAngleSensor
from helpers import bad_value_pattern, rigid_if_inertia

PARAM_NAMES = ("m_Q", "m_l", "l", "g", "I_yy", "I_l")
DEFAULT_PARAMS = dict(m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_yy=0.02, I_l=0.0)
DT = 0.01
N_STEPS = 200  # 2 s


# -- helpers ------------------------------------------------------------------
def random_params(rng, point_mass=None):
    """A physically sensible random parameter set; ``I_l`` is 0 about a
    third of the time unless ``point_mass`` forces it."""
    p = dict(m_Q=rng.uniform(0.3, 3.0), m_l=rng.uniform(0.05, 2.0), l=rng.uniform(0.2, 2.0),
             g=rng.uniform(1.0, 20.0), I_yy=rng.uniform(0.005, 0.1), I_l=rng.uniform(0.0, 0.5))
    if point_mass is True or (point_mass is None and rng.uniform() < 1 / 3):
        p["I_l"] = 0.0
    elif point_mass is False:
        p["I_l"] = rng.uniform(0.01, 0.5)
    return rigid_if_inertia(p)


def random_state(rng, swing=1.2, rate=3.0):
    """A random state with swing angle and rates of the given size."""
    return (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-swing, swing), rng.uniform(-0.5, 0.5),
            rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-rate, rate), rng.uniform(-1, 1))


def simulate(plant, state, u1, tau_y, n=N_STEPS, dt=DT):
    """States at every communication point (n + 1 rows) and the step-reported
    minimum tensions (n entries)."""
    states, tensions = [tuple(state)], []
    for _ in range(n):
        state, t_min = plant.step(state, u1, tau_y, dt)
        states.append(state)
        tensions.append(t_min)
    return np.array(states), np.array(tensions)


def reference_trajectory(plant, state, u1, tau_y, n=N_STEPS, dt=DT):
    """DOP853 at rtol = atol = 1e-12, sampled at the communication points."""
    t_eval = dt * np.arange(n + 1)
    sol = solve_ivp(lambda t, y: plant.derivatives(y, u1, tau_y), (0.0, t_eval[-1]), np.array(state, float),
                    method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    assert sol.success, sol.message
    return sol.y.T


def energy_scale(plant, state):
    """A size for the energies in a motion from ``state``: weight times
    (cable length + altitude) plus a bound on the kinetic energy, plus 1 J."""
    vx, vz, pd, om = state[4:]
    kinetic = 0.5 * (plant.M * (abs(vx) + abs(vz) + plant.l * abs(pd)) ** 2
                     + plant.I_l * pd * pd + plant.I_yy * om * om)
    return plant.M * plant.g * (plant.l + abs(state[1])) + kinetic + 1.0


# -- independent symbolic derivation --------------------------------------------
class SymbolicModel:
    """Euler-Lagrange equations derived with sympy from the definitions only.

    Positions are written down, velocities and accelerations obtained by
    differentiation in time, generalized forces from the virtual work of the
    thrust at the quad's position and of the pitch torque on theta.  The
    equations are left as ``M(q) qdd = f(q, qd, u)``, lambdified, and solved
    numerically.
    """

    def __init__(self):
        t = sp.Symbol("t")
        self.params = sp.symbols("m_Q m_l l g I_yy I_l", positive=True)
        m_Q, m_l, l, g, I_yy, I_l = self.params
        u1, tau = sp.symbols("u1 tau_y", real=True)
        q_fun = [sp.Function(n)(t) for n in ("x", "z", "phi", "theta")]
        x, z, phi, th = q_fun
        qd_fun = [sp.diff(qi, t) for qi in q_fun]

        r_Q = sp.Matrix([x, z])
        r_l = sp.Matrix([x - l * sp.sin(phi), z - l * sp.cos(phi)])
        v_Q, v_l = r_Q.diff(t), r_l.diff(t)
        T = (sp.Rational(1, 2) * m_Q * v_Q.dot(v_Q) + sp.Rational(1, 2) * m_l * v_l.dot(v_l)
             + sp.Rational(1, 2) * I_l * sp.diff(phi, t) ** 2 + sp.Rational(1, 2) * I_yy * sp.diff(th, t) ** 2)
        V = m_Q * g * r_Q[1] + m_l * g * r_l[1]
        L = T - V

        F = sp.Matrix([u1 * sp.sin(th), u1 * sp.cos(th)])
        Q = [F.dot(r_Q.diff(qi)) + (tau if qi is th else 0) for qi in q_fun]
        eqs = [sp.diff(sp.diff(L, qdi), t) - sp.diff(L, qi) - Qi for qi, qdi, Qi in zip(q_fun, qd_fun, Q)]

        # Replace q(t), q'(t), q''(t) by plain symbols (highest derivative first).
        q = sp.symbols("x z phi theta", real=True)
        qd = sp.symbols("xd zd phid thetad", real=True)
        qdd = sp.symbols("xdd zdd phidd thetadd", real=True)
        subs = [(sp.diff(qi, t, 2), s) for qi, s in zip(q_fun, qdd)]
        subs += [(sp.diff(qi, t), s) for qi, s in zip(q_fun, qd)]
        subs += list(zip(q_fun, q))

        def plain(expr):
            return sp.sympify(expr).subs(subs)

        eqs = sp.Matrix([sp.expand(plain(e)) for e in eqs])
        mass = eqs.jacobian(qdd)
        forcing = -eqs.subs({s: 0 for s in qdd})
        assert sp.simplify(eqs - (mass * sp.Matrix(qdd) - forcing)) == sp.zeros(4, 1)  # linear in qdd

        self.symbols = dict(q=q, qd=qd, qdd=qdd, u1=u1, tau=tau)
        self.mass, self.forcing = mass, forcing
        args = (*q, *qd, u1, tau, *self.params)
        self._mass = sp.lambdify(args, mass, "numpy")
        self._forcing = sp.lambdify(args, forcing, "numpy")
        a_l = plain(r_l.diff(t, 2))
        self._payload_acc = sp.lambdify((*q, *qd, *qdd, *self.params), a_l, "numpy")
        self._energy = sp.lambdify((*q, *qd, *self.params), plain(T + V), "numpy")
        power = sum(Qi * qdi for Qi, qdi in zip(Q, qd_fun))
        self._power = sp.lambdify((*q, *qd, u1, tau, *self.params), plain(power), "numpy")

    @staticmethod
    def _pvals(p):
        return [p[n] for n in PARAM_NAMES]

    def accelerations(self, state, u1, tau_y, p):
        args = (*state, u1, tau_y, *self._pvals(p))
        mass = np.array(self._mass(*args), dtype=float)
        forcing = np.array(self._forcing(*args), dtype=float).ravel()
        return np.linalg.solve(mass, forcing)

    def payload_acceleration(self, state, qdd, p):
        return np.array(self._payload_acc(*state, *qdd, *self._pvals(p)), dtype=float).ravel()

    def energy(self, state, p):
        return float(self._energy(*state, *self._pvals(p)))

    def power(self, state, u1, tau_y, p):
        return float(self._power(*state, u1, tau_y, *self._pvals(p)))


@pytest.fixture(scope="module")
def sym():
    return SymbolicModel()


def random_cases(seed, n):
    """``n`` random (params, state, u1, tau_y) cases, inputs scaled to hover."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        p = random_params(rng)
        state = random_state(rng, swing=math.pi, rate=5.0)
        hover = (p["m_Q"] + p["m_l"]) * p["g"]
        cases.append((p, state, rng.uniform(0.0, 3.0) * hover, rng.uniform(-1.0, 1.0)))
    return cases


# -- 1. equations of motion -----------------------------------------------------
def test_accelerations_match_symbolic_euler_lagrange(sym):
    """``accelerations`` equals the sympy Euler-Lagrange solution at 100 random
    states, inputs and parameter sets (point mass and I_l > 0): the hand
    derivation in the model (signs of the phi_ddot coupling, the closed form
    of phi_ddot) is right."""
    n_inertia = 0
    for p, state, u1, tau in random_cases(seed=1, n=100):
        plant = PlanarPlant(**rigid_if_inertia(p))
        ref = sym.accelerations(state, u1, tau, p)
        got = np.array(plant.accelerations(state[2], state[3], state[6], u1, tau))
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref).max()))
        got_d = np.array(plant.derivatives(state, u1, tau))
        np.testing.assert_allclose(got_d[:4], np.array(state)[4:], rtol=0, atol=0)
        np.testing.assert_allclose(got_d[4:], ref, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref).max()))
        n_inertia += p["I_l"] > 0
    assert n_inertia >= 50  # the I_l > 0 branch is exercised, not only the point mass


def test_point_mass_swing_equation_is_paper_eq16(sym):
    """For I_l = 0, phi_ddot = -u1 sin(phi - theta)/(m_Q l) (paper eq. 16):
    symbolically from the derivation, and numerically from the model."""
    q, u1 = sym.symbols["q"], sym.symbols["u1"]
    m_Q, m_l, l, g, I_yy, I_l = sym.params
    phi_dd = sym.mass[:3, :3].LUsolve(sym.forcing[:3, :])[2]
    eq16 = -u1 * sp.sin(q[2] - q[3]) / (m_Q * l)
    assert sp.simplify(sp.expand_trig(phi_dd.subs(I_l, 0) - eq16)) == 0

    rng = np.random.default_rng(16)
    for _ in range(50):
        p = random_params(rng, point_mass=True)
        plant = PlanarPlant(**rigid_if_inertia(p))
        phi, theta, phi_dot = rng.uniform(-math.pi, math.pi, 3)
        u = rng.uniform(0, 40)
        expected = -u * math.sin(phi - theta) / (p["m_Q"] * p["l"])
        got = plant.accelerations(phi, theta, phi_dot, u, rng.uniform(-1, 1))[2]
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_energy_and_power_match_definitions(sym):
    """``energy`` is T + V and ``power`` is the virtual-power sum Q . qdot of
    the symbolic model, so the conservation tests below test the dynamics
    against the right energy."""
    for p, state, u1, tau in random_cases(seed=2, n=50):
        plant = PlanarPlant(**rigid_if_inertia(p))
        e_ref = sym.energy(state, p)
        assert plant.energy(state) == pytest.approx(e_ref, rel=1e-12, abs=1e-12)
        assert plant.power(state, u1, tau) == pytest.approx(sym.power(state, u1, tau, p), rel=1e-12, abs=1e-12)
        x_l, z_l = plant.payload_position(state)
        assert x_l == pytest.approx(state[0] - p["l"] * math.sin(state[2]), abs=1e-14)
        assert z_l == pytest.approx(state[1] - p["l"] * math.cos(state[2]), abs=1e-14)


# -- 2. energy conservation -----------------------------------------------------
def test_energy_conserved_without_inputs():
    """With u1 = tau_y = 0 (free fall with swing and pitch rate) nothing does
    work, so the stepped energy stays constant: drift < 1e-6 of the energy
    scale over 2 s, for point-mass and rigid payloads."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for i in range(6):
        plant = PlanarPlant(**rigid_if_inertia(random_params(rng, point_mass=(i % 2 == 0))))
        state0 = random_state(rng)
        states, _ = simulate(plant, state0, 0.0, 0.0)
        energies = np.array([plant.energy(s) for s in states])
        drift = np.abs(energies - energies[0]).max() / energy_scale(plant, state0)
        worst = max(worst, drift)
        assert drift < 1e-6
        assert states[-1, 1] < state0[1]  # it did fall: the test is not trivially at rest
    print(f"\nmax relative energy drift, unforced, 2 s: {worst:.3e}")


# -- 3. power balance -----------------------------------------------------------
def test_power_balance_under_constant_inputs():
    """E(T) - E(0) equals the work W(T) = int power dt of thrust and torque
    (DOP853 on derivatives augmented with W), and ``step`` lands on the same
    final state: the inputs enter the dynamics consistently with their work."""
    rng = np.random.default_rng(4)
    worst_balance, worst_state = 0.0, 0.0
    for _ in range(5):
        plant = PlanarPlant(**rigid_if_inertia(random_params(rng)))
        state0 = random_state(rng)
        u1, tau = rng.uniform(0.5, 2.0) * plant.hover_thrust(), rng.uniform(-0.02, 0.02)

        def rhs(t, y):
            return (*plant.derivatives(y[:8], u1, tau), plant.power(y[:8], u1, tau))

        T_end = DT * N_STEPS
        sol = solve_ivp(rhs, (0.0, T_end), np.r_[state0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12)
        assert sol.success
        y_end = sol.y[:, -1]
        balance = plant.energy(y_end[:8]) - plant.energy(state0) - y_end[8]
        rel = abs(balance) / energy_scale(plant, state0)
        worst_balance = max(worst_balance, rel)
        assert rel < 1e-8
        assert abs(y_end[8]) > 1.0  # the inputs did real work

        states, _ = simulate(plant, state0, u1, tau)
        err = np.abs(states[-1] - y_end[:8]).max()
        worst_state = max(worst_state, err)
        assert err < 1e-6
    print(f"\npower balance: max |E(T)-E(0)-W(T)|/scale = {worst_balance:.3e}; "
          f"step vs DOP853 final state: {worst_state:.3e}")


# -- 4. integrator accuracy -----------------------------------------------------
def test_step_matches_dop853_reference():
    """With the paper's parameters, 200 steps of 0.01 s (RK4 with SUBSTEPS
    substeps) against DOP853 at rtol = atol = 1e-12, every state at every
    communication point, open loop with constant inputs u1 in [0.5, 2] hover
    and tau_y in [-0.02, 0.02] and random initial swing: max abs error <= 1e-6."""
    rng = np.random.default_rng(5)
    plant = PlanarPlant(**rigid_if_inertia(DEFAULT_PARAMS))
    worst = 0.0
    per_state = np.zeros(8)
    for _ in range(8):
        state0 = random_state(rng, swing=0.8, rate=2.0)
        u1, tau = rng.uniform(0.5, 2.0) * plant.hover_thrust(), rng.uniform(-0.02, 0.02)
        states, _ = simulate(plant, state0, u1, tau)
        ref = reference_trajectory(plant, state0, u1, tau)
        err = np.abs(states - ref)
        per_state = np.maximum(per_state, err.max(axis=0))
        worst = max(worst, err.max())
    detail = ", ".join(f"{n}={e:.1e}" for n, e in zip(STATE_NAMES, per_state))
    print(f"\nRK4 (SUBSTEPS={SUBSTEPS}, dt={DT}) vs DOP853 over 2 s, paper parameters: "
          f"max abs error {worst:.3e} ({detail})")
    assert worst <= 1e-6


def test_step_converges_at_fourth_order():
    """For random parameters (including short cables and high thrust, where
    the swing is fast), halving the substep divides the error against DOP853
    by about 2^4 = 16: ``step`` is a correct classical RK4, not merely a
    small-step integrator."""
    rng = np.random.default_rng(55)
    ratios = []
    for _ in range(4):
        plant = PlanarPlant(**rigid_if_inertia(random_params(rng)))
        state0 = random_state(rng, swing=0.8, rate=2.0)
        u1, tau = rng.uniform(0.5, 2.0) * plant.hover_thrust(), rng.uniform(-0.02, 0.02)
        ref = reference_trajectory(plant, state0, u1, tau, n=100)
        errs = []
        for sub in (1, 2):
            state = state0
            for _ in range(100):
                state, _ = plant.step(state, u1, tau, DT, substeps=sub)
            errs.append(np.abs(np.array(state) - ref[-1]).max())
        assert errs[1] > 1e-10  # well above the reference's own error
        ratios.append(errs[0] / errs[1])
    print(f"\nerror ratio substeps 1 -> 2: {', '.join(f'{r:.1f}' for r in ratios)}")
    assert all(12.0 < r < 20.0 for r in ratios)


# -- 5. equilibrium -------------------------------------------------------------
@pytest.mark.parametrize("params", [DEFAULT_PARAMS, dict(DEFAULT_PARAMS, I_l=0.05, m_Q=2.3, l=1.4, g=3.7)])
def test_hover_equilibrium(params):
    """Hanging payload, level quad, u1 = (m_Q + m_l) g: all accelerations 0,
    the state does not move in 10 s, and the cable carries the payload weight
    m_l g (also as the step's minimum tension)."""
    plant = PlanarPlant(**rigid_if_inertia(params))
    hover = (params["m_Q"] + params["m_l"]) * params["g"]
    assert plant.hover_thrust() == pytest.approx(hover, rel=1e-15)
    state0 = (0.3, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert np.abs(plant.accelerations(0.0, 0.0, 0.0, hover, 0.0)).max() <= 1e-12
    states, tensions = simulate(plant, state0, hover, 0.0, n=1000)
    assert np.abs(states - np.array(state0)).max() <= 1e-12
    weight = params["m_l"] * params["g"]
    assert plant.cable_tension(state0, hover, 0.0) == pytest.approx(weight, rel=1e-12)
    np.testing.assert_allclose(tensions, weight, rtol=1e-12)


# -- 6. mirror symmetry ---------------------------------------------------------
def mirror(state):
    x, z, phi, th, vx, vz, pd, om = state
    return (-x, z, -phi, -th, -vx, vz, -pd, -om)


def test_mirror_symmetry():
    """The plane x -> -x is a symmetry: mirrored initial state and torque give
    the mirrored trajectory and the same tensions."""
    rng = np.random.default_rng(6)
    for _ in range(4):
        plant = PlanarPlant(**rigid_if_inertia(random_params(rng)))
        state0 = random_state(rng)
        u1, tau = rng.uniform(0.5, 2.0) * plant.hover_thrust(), rng.uniform(-0.02, 0.02)
        states, tensions = simulate(plant, state0, u1, tau)
        m_states, m_tensions = simulate(plant, mirror(state0), u1, -tau)
        assert np.abs(states[-1] - state0).max() > 0.1  # it really moved
        np.testing.assert_allclose(m_states, np.array([mirror(s) for s in states]), rtol=0, atol=1e-11)
        np.testing.assert_allclose(m_tensions, tensions, rtol=1e-11, atol=1e-11)


# -- 7. cable tension -----------------------------------------------------------
def test_cable_tension_from_payload_acceleration(sym):
    """``cable_tension`` equals m_l (a_l - g_vec) . e, with e the unit vector
    payload -> quad and a_l from the symbolic accelerations; for I_l = 0 also
    the closed form m_l/(m_Q+m_l) (u1 cos(phi-theta) + m_Q l phi_dot^2)."""
    for p, state, u1, tau in random_cases(seed=7, n=60):
        plant = PlanarPlant(**rigid_if_inertia(p))
        qdd = sym.accelerations(state, u1, tau, p)
        a_l = sym.payload_acceleration(state, qdd, p)
        e = np.array([math.sin(state[2]), math.cos(state[2])])
        expected = p["m_l"] * float(np.dot(a_l - np.array([0.0, -p["g"]]), e))
        scale = p["m_l"] * (p["g"] + p["l"] * state[6] ** 2) + u1
        got = plant.cable_tension(state, u1, tau)
        assert got == pytest.approx(expected, rel=1e-10, abs=1e-10 * scale)
        if p["I_l"] == 0.0:
            closed = p["m_l"] / (p["m_Q"] + p["m_l"]) * (
                u1 * math.cos(state[2] - state[3]) + p["m_Q"] * p["l"] * state[6] ** 2)
            assert got == pytest.approx(closed, rel=1e-10, abs=1e-10 * scale)


# -- 8. slack detection ---------------------------------------------------------
@pytest.mark.parametrize("I_l", [0.0, 0.05])
def test_step_reports_slack_and_taut_cable(I_l):
    """The step's minimum tension is ~0 in free fall (u1 = 0, no swing rate),
    negative when thrust pushes the quad down faster than g (upside-down quad),
    and positive at hover; with u1 = 0 but a swing rate the cable stays taut
    (centripetal force), as the closed form says."""
    p = dict(DEFAULT_PARAMS, I_l=I_l)
    plant = PlanarPlant(**rigid_if_inertia(p))
    weight = p["m_l"] * p["g"]

    # Thrust cut, payload at rest relative to the quad: both fall at g.
    _, t_min = plant.step((0.0, 10.0, 0.4, 0.1, 1.0, -2.0, 0.0, 0.0), 0.0, 0.0, DT)
    assert abs(t_min) <= 1e-12 * weight
    assert t_min <= 1e-12 * weight

    # Upside down with thrust: the quad accelerates down faster than g.
    _, t_min = plant.step((0.0, 10.0, 0.0, math.pi, 0.0, 0.0, 0.0, 0.0), plant.hover_thrust(), 0.0, DT)
    assert t_min < -0.1 * weight

    # Hover: taut with the payload weight.
    _, t_min = plant.step((0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), plant.hover_thrust(), 0.0, DT)
    assert t_min == pytest.approx(weight, rel=1e-12)

    # Thrust cut while swinging: taut (for I_l = 0 exactly m_l m_Q l phi_dot^2 / M).
    state = (0.0, 10.0, 0.3, 0.0, 0.0, 0.0, 2.0, 0.0)
    _, t_min = plant.step(state, 0.0, 0.0, DT)
    assert t_min > 0.0
    if I_l == 0.0:
        expected = p["m_l"] * p["m_Q"] * p["l"] * 2.0 ** 2 / (p["m_Q"] + p["m_l"])
        assert plant.cable_tension(state, 0.0, 0.0) == pytest.approx(expected, rel=1e-12)


def test_step_reports_slack_inside_the_step():
    """A slack episode between the ends of a step is reported: the quad spins
    so that the thrust points away from the cable (cos(phi - theta) < 0) at
    the inner substep boundary only.  The step's minimum equals the smallest
    tension over the substep states obtained by single-substep steps."""
    plant = PlanarPlant(**rigid_if_inertia(DEFAULT_PARAMS))
    u1, dt, substeps = plant.hover_thrust(), 0.2, 2
    omega = (math.pi - 1.2) / (dt / substeps)  # phi - theta: -1.2, about -pi, about -5.1
    state0 = (0.0, 10.0, 0.0, 1.2, 0.0, 0.0, 0.0, omega)
    state_end, t_min = plant.step(state0, u1, 0.0, dt, substeps=substeps)

    boundary, tensions = state0, [plant.cable_tension(state0, u1, 0.0)]
    for _ in range(substeps):
        boundary, _ = plant.step(boundary, u1, 0.0, dt / substeps, substeps=1)
        tensions.append(plant.cable_tension(boundary, u1, 0.0))
    np.testing.assert_allclose(boundary, state_end, rtol=0, atol=1e-12)
    assert tensions[0] > 0 and tensions[-1] > 0 and min(tensions[1:-1]) < 0  # slack only inside
    assert t_min == pytest.approx(min(tensions), rel=1e-12)


# -- 9. parameter validation ----------------------------------------------------
BAD_VALUES = [("m_Q", 0.0), ("m_Q", -1.0), ("m_l", -0.1), ("l", 0.0), ("l", -0.75), ("g", 0.0),
              ("g", -9.81), ("I_yy", 0.0), ("I_yy", -0.02), ("I_l", -0.01)]
BAD_VALUES += [(name, bad) for name in PARAM_NAMES for bad in (math.nan, math.inf, -math.inf)]


@pytest.mark.parametrize("name,value", BAD_VALUES)
def test_invalid_parameter_is_rejected_by_name(name, value):
    """Each non-physical or non-finite parameter raises ModelInputError (a
    ValueError) whose message starts with that parameter and gives its value."""
    with pytest.raises(ModelInputError, match=bad_value_pattern(name, value)) as info:
        PlanarPlant(**rigid_if_inertia(dict(DEFAULT_PARAMS, **{name: value})))
    assert isinstance(info.value, ValueError)


def test_massless_payload_rules():
    """m_l = I_l = 0 leaves the swing without inertia and is refused; a
    massless cable with a rigid payload inertia, or a point mass, is fine."""
    with pytest.raises(ModelInputError, match="^m_l and I_l are both 0"):
        PlanarPlant(**rigid_if_inertia(dict(DEFAULT_PARAMS, m_l=0.0, I_l=0.0)))
    PlanarPlant(**rigid_if_inertia(dict(DEFAULT_PARAMS, m_l=0.0, I_l=0.1)))
    PlanarPlant(**rigid_if_inertia(dict(DEFAULT_PARAMS, I_l=0.0)))


# -- 10. sensor -----------------------------------------------------------------
def test_sensor_is_reproducible_by_seed():
    """Same seed, same measurements; another seed, another sequence."""
    angles = np.linspace(-0.5, 0.5, 50)
    s1, s2, s3 = CableAngleSensor(0.1, 7), CableAngleSensor(0.1, 7), CableAngleSensor(0.1, 8)
    m1 = np.array([s1.measure(x) for x in angles])
    m2 = np.array([s2.measure(x) for x in angles])
    m3 = np.array([s3.measure(x) for x in angles])
    np.testing.assert_array_equal(m1, m2)
    assert np.abs(m1 - m3).min() > 0.0
    assert np.abs(m1 - angles).max() > 0.0  # noise is actually added


def test_sensor_draws_numpys_sequence_one_value_per_measurement():
    """The sensor draws its noise in blocks: the measurements are those of one
    scalar draw of numpy's PCG64 Generator per call, across block ends."""
    generator = np.random.Generator(np.random.PCG64(11))
    sensor = CableAngleSensor(0.2, 11)
    n = 3 * sensors.DRAWS_PER_CALL + 5
    expected = [0.1 + 0.2 * float(generator.standard_normal()) for _ in range(n)]
    assert [sensor.measure(0.1) for _ in range(n)] == expected


def test_sensor_noise_statistics():
    """Over 20000 draws the noise mean is within 5 standard errors of 0 and
    the sample std within 5 standard errors of noise_std; std = 0 is exact."""
    n, std, phi = 20000, 0.1, 0.3
    sensor = CableAngleSensor(std, 123)
    noise = np.array([sensor.measure(phi) for _ in range(n)]) - phi
    assert abs(noise.mean()) < 5 * std / math.sqrt(n)
    assert abs(noise.std(ddof=1) - std) < 5 * std / math.sqrt(2 * (n - 1))
    exact = CableAngleSensor(0.0, 1)
    assert all(exact.measure(x) == x for x in (-1.0, 0.0, 0.25))


@pytest.mark.parametrize("kwargs", [dict(noise_std=-0.1), dict(noise_std=math.nan),
                                    dict(noise_seed=-1), dict(noise_seed=1.5)])
def test_sensor_rejects_bad_settings(kwargs):
    """Negative or non-finite noise std, and a negative or fractional seed,
    raise ModelInputError."""
    (key, value), = kwargs.items()
    name = "phi_l_noise_std" if key == "noise_std" else key  # the sensor's FMU parameter
    with pytest.raises(ModelInputError, match=bad_value_pattern(name, value)):
        CableAngleSensor(**kwargs)


def test_the_fused_step_is_its_substeps_to_the_bit_and_refuses_a_negative_tension():
    """PlanarSystem.taut_step (a whole step of fused substeps, the plant's
    usual step) against taut_f, tension and the generic RK4 step, substep by
    substep: the same state, smallest tension and end tension to the last
    bit where every tension is >= 0, and None where one is not (the start's
    included), over random states, inputs and substep counts; absent with
    external forces.  The RK4 here is the plain loops' (fmus/integration.py)."""
    from fmus.integration import rk4_plain

    plant, r = PlanarPlant(**DEFAULTS), np.random.default_rng(11)

    def rk4_step(f, y, h, k):
        return rk4_plain(f, y, h, k, PlanarSystem.constant_rates)

    refused = []
    for _ in range(600):
        sys = plant.system(float(r.uniform(-5.0, 30.0)), float(r.uniform(-1.0, 1.0)))
        start = y = tuple(float(v) for v in r.uniform(-2.0, 2.0, 8))
        h, n = float(r.choice([0.01 / 3, 1e-3, 0.05])), int(r.integers(1, 5))
        k = sys.taut_f(y)
        tensions = [sys.tension(y, k)]
        for _ in range(n):
            y = rk4_step(sys.taut_f, y, h, k)
            k = sys.taut_f(y)
            tensions.append(sys.tension(y, k))
        taut = all(T >= 0.0 for T in tensions)
        refused.append(not taut)
        got = sys.taut_step(start, h, n)
        if not taut:
            assert got is None
        else:  # the bytes, so that -0.0 against 0.0 would show
            assert struct.pack('10d', *got[0], *got[1:]) == struct.pack('10d', *y, min(tensions), tensions[-1])
    assert 0.1 < np.mean(refused) < 0.9  # both outcomes were tried
    assert plant.system(13.0, 0.0, forces=lambda *a: ((0.0, 0.0), (0.0, 0.0))).taut_step is None
