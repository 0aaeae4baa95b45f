"""Tests of the cable (``fmus/cable.py``) in both plants: the external-force
hook, the taut/slack hybrid and its jerk, against references written here in
Cartesian coordinates (Newton's law for quad and payload with the cable's
tension as the constraint force), independently of the plants' swing
coordinates."""
import math
import re

import numpy as np
import pytest

from scipy.integrate import solve_ivp

from fmus.plant.model import SUBSTEPS, PlanarPlant
from fmus.plant3d.model import SpatialPlant, from_planar

DT = 0.01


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


# -- an event-driven reference: scipy's solve_ivp with event functions -----------------
RTOL = ATOL = 1e-12


def jerk_reference(V_Q, V_l, n, m_Q, m_l, e):
    """Velocities after the cable snaps taut, from momentum conservation
    ``m_Q dV_Q + m_l dV_l = 0`` with the impulse along ``n`` and Newton's
    restitution law ``n . (V_Q' - V_l') = -e n . (V_Q - V_l)``: a 2x2 linear
    system in the two velocity changes along ``n``."""
    s = n @ (V_Q - V_l)
    A = np.array([[m_Q, m_l], [1.0, -1.0]])
    dq, dl = np.linalg.solve(A, [0.0, -(1.0 + e) * s])
    return V_Q + dq * n, V_l + dl * n


class CartesianReference:
    """Quad and payload as two bodies in Cartesian coordinates (plane or
    space); the quad's attitude as a rotation matrix with body rates (Euler's
    equations), so nothing here shares the plants' swing or Euler-angle
    coordinates.  y = (X_Q, V_Q, X_l, V_l, R (9), w (3))."""

    def __init__(self, m_Q, m_l, l, g, inertia, u1, tau, e=0.0, dim=3):
        self.m_Q, self.m_l, self.l, self.g, self.e, self.dim = m_Q, m_l, l, g, e, dim
        self.I = np.diag(inertia)
        self.u1, self.tau = u1, np.asarray(tau, float)

    def unpack(self, y):
        d = self.dim
        X_Q, V_Q, X_l, V_l = y[:d], y[d:2 * d], y[2 * d:3 * d], y[3 * d:4 * d]
        R = y[4 * d:4 * d + 9].reshape(3, 3)
        return X_Q, V_Q, X_l, V_l, R, y[4 * d + 9:]

    def thrust(self, R):
        f = R[:, 2] * self.u1
        return f if self.dim == 3 else f[[0, 2]]

    def attitude_rates(self, R, w):
        skew = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return (R @ skew).ravel(), np.linalg.solve(self.I, self.tau - np.cross(w, self.I @ w))

    def rhs(self, taut):
        def f(t, y):
            X_Q, V_Q, X_l, V_l, R, w = self.unpack(y)
            if taut:
                a_Q, a_l, _ = newton_taut(X_Q, V_Q, X_l, V_l, self.thrust(R), np.zeros(self.dim),
                                          self.m_Q, self.m_l, self.g)
            else:
                e_z = np.zeros(self.dim)
                e_z[-1] = 1.0
                a_Q, a_l = self.thrust(R) / self.m_Q - self.g * e_z, -self.g * e_z
            dR, dw = self.attitude_rates(R, w)
            return np.concatenate([V_Q, a_Q, V_l, a_l, dR, dw])
        return f

    def tension(self, t, y):
        X_Q, V_Q, X_l, V_l, R, _ = self.unpack(y)
        return newton_taut(X_Q, V_Q, X_l, V_l, self.thrust(R), np.zeros(self.dim), self.m_Q, self.m_l, self.g)[2]

    def stretch(self, t, y):
        X_Q, _, X_l, _, _, _ = self.unpack(y)
        return np.linalg.norm(X_Q - X_l) - self.l

    def run(self, y0, t_end, taut):
        """Integrate through the events up to ``t_end``; returns (dense
        pieces [(t0, t1, sol)], events [(t, kind, energy lost)])."""
        self.tension.__func__.terminal, self.tension.__func__.direction = True, -1
        self.stretch.__func__.terminal, self.stretch.__func__.direction = True, 1
        t, y, pieces, events = 0.0, np.array(y0, float), [], []
        if taut and self.tension(0.0, y) < 0:
            taut = False
            events.append((0.0, "slack", 0.0))
        while t < t_end:
            sol = solve_ivp(self.rhs(taut), (t, t_end), y, method="DOP853", rtol=RTOL, atol=ATOL,
                            events=[self.tension] if taut else [self.stretch], dense_output=True)
            pieces.append((t, sol.t[-1], sol.sol))
            if sol.status != 1:
                break
            t, y = sol.t[-1], sol.y[:, -1].copy()
            if taut:
                taut = False
                events.append((t, "slack", 0.0))
                continue
            X_Q, V_Q, X_l, V_l, _, _ = self.unpack(y)
            n = (X_Q - X_l) / np.linalg.norm(X_Q - X_l)
            before = 0.5 * (self.m_Q * V_Q @ V_Q + self.m_l * V_l @ V_l)
            V_Q, V_l = jerk_reference(V_Q, V_l, n, self.m_Q, self.m_l, self.e)
            d = self.dim
            y[d:2 * d], y[3 * d:4 * d] = V_Q, V_l
            events.append((t, "taut", before - 0.5 * (self.m_Q * V_Q @ V_Q + self.m_l * V_l @ V_l)))
            taut = self.e == 0.0
        return pieces, events

    @staticmethod
    def at(pieces, t):
        for t0, t1, sol in pieces:
            if t0 <= t <= t1:
                return sol(t)
        raise ValueError(t)


def planar_reference_state(state, l):
    X_Q, V_Q, X_l, V_l = planar_cartesian(state, l)
    th, om = state[3], state[7]
    R = np.array([[math.cos(th), 0, math.sin(th)], [0, 1, 0], [-math.sin(th), 0, math.cos(th)]])
    return np.concatenate([X_Q, V_Q, X_l, V_l, R.ravel(), [0.0, om, 0.0]])


def run_plant(plant, state, u, t_end, planar=True):
    """The plant's Motion with inputs held, sampled at the communication
    points: (times, quad positions, payload positions, phi_l, events)."""
    from fmus.cable import SLACK  # noqa: F401

    motion, events = plant.motion(state), []
    phi_index = 2 if planar else 4
    system = plant.system(*u) if planar else plant.system(u)
    motion.settle(system, 0.0, events)
    ref = state[phi_index]
    times, X_Q, X_l, phi = [0.0], [], [], []

    def sample(ref):
        s, p = plant.outputs(motion, ref)
        if planar:
            X_Q.append((s[0], s[1]))
            X_l.append(p[0:2])
        else:
            X_Q.append(s[0:3])
            X_l.append(p[0:3])
        phi.append(s[phi_index])
        return s[phi_index]

    ref = sample(ref)
    n = int(round(t_end / DT))
    for k in range(n):
        system = plant.system(*u, phi_ref=ref) if planar else plant.system(u, phi_ref=ref)
        motion.advance(system, k * DT, DT, SUBSTEPS, events)
        ref = sample(system.phi_ref)
        times.append((k + 1) * DT)
    return np.array(times), np.array(X_Q), np.array(X_l), np.array(phi), events


SCENARIOS = {
    # hover thrust, payload released above the horizontal: slack at once, falls, jerk, swings
    "released at 120 deg": dict(state=(0.0, 0.0, math.radians(120.0), 0.0, 0.0, 0.0, 0.0, 0.0), u1=14.715, tau=0.0),
    # a fast swing over the top with a pitch torque: slack near the top, located inside a substep
    "swing over the top": dict(state=(0.0, 0.0, 0.3, 0.05, 0.5, 0.0, 6.5, 0.0), u1=12.0, tau=0.002),
}


@pytest.mark.parametrize("name", SCENARIOS)
def test_planar_hybrid_plant_follows_the_event_driven_reference(name):
    """Through slack phases and jerks the planar plant (RK4, 0.01 s steps,
    events located in the substep) follows solve_ivp's DOP853 at 1e-12 with
    terminal event functions: positions and swing to 1e-6, event times to 1e-8 s."""
    sc = SCENARIOS[name]
    plant = PlanarPlant()
    t_end = 1.0
    t, X_Q, X_l, phi, events = run_plant(plant, sc["state"], (sc["u1"], sc["tau"]), t_end)
    ref = CartesianReference(plant.m_Q, plant.m_l, plant.l, plant.g, (1.0, plant.I_yy, 1.0), sc["u1"],
                             (0.0, sc["tau"], 0.0), dim=2)
    # measured: 1.3e-9 m, 4.5e-10 rad, event times 8e-11 s, 1.1e-9 J
    assert_follows(ref, planar_reference_state(sc["state"], plant.l), (t, X_Q, X_l, phi, events), dim=2)


def assert_follows(ref, y0, plant_run, dim):
    """The plant's run (from :func:`run_plant`) follows the reference from
    ``y0``: the same events within 1e-9 s and 1e-8 J, positions and phi_l
    (geometric, from the reference's positions) within 1e-8 m and rad."""
    t, X_Q, X_l, phi, events = plant_run
    pieces, ref_events = ref.run(y0, t[-1], taut=True)
    kinds = [e.kind for e in events]
    assert kinds == [k for _, k, _ in ref_events] and "taut" in kinds, (events, ref_events)
    np.testing.assert_allclose([e.t for e in events], [t for t, _, _ in ref_events], rtol=0, atol=1e-9)
    np.testing.assert_allclose([e.energy_lost for e in events], [x for _, _, x in ref_events], rtol=0, atol=1e-8)
    Y = np.array([ref.at(pieces, tk) for tk in t])
    Y_Q, Y_l = Y[:, 0:dim], Y[:, 2 * dim:3 * dim]
    np.testing.assert_allclose(X_Q, Y_Q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(X_l, Y_l, rtol=0, atol=1e-8)
    phi_ref = np.unwrap(np.arctan2(Y_Q[:, 0] - Y_l[:, 0], Y_Q[:, -1] - Y_l[:, -1]))
    np.testing.assert_allclose(phi, phi_ref + 2 * np.pi * np.round((phi[0] - phi_ref[0]) / (2 * np.pi)),
                               rtol=0, atol=1e-8)


def euler_matrix(phi, theta, psi):
    """R = R_z(psi) R_y(theta) R_x(phi), the plants' Z-Y-X convention."""
    cx, sx, cy, sy, cz, sz = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


SCENARIOS_3D = {
    "released at theta_l = 20 deg, phi_l = 120 deg": dict(
        q=(0.0, 0.0, 0.0, math.radians(20.0), math.radians(120.0), 0.05, -0.05, 0.1),
        u=(14.715, 0.001, 0.002, -0.001)),
    "swing over the top, out of the plane": dict(
        q=(0.0, 0.0, 0.0, 0.2, 0.3, 0.0, 0.05, 0.0), qd=(0.5, 0.0, 0.0, 1.0, 6.5, 0.0, 0.0, 0.0),
        u=(12.0, 0.0, 0.002, 0.0)),
}


@pytest.mark.parametrize("name", SCENARIOS_3D)
def test_spatial_hybrid_plant_follows_the_event_driven_reference(name):
    """The same for the 3D plant, whose attitude the reference integrates as a
    rotation matrix with Euler's equations (starting at rest in rotation)."""
    sc = SCENARIOS_3D[name]
    plant = SpatialPlant()
    q, qd = sc["q"], sc.get("qd", (0.0,) * 8)
    state = q + qd
    t, X_Q, X_l, phi, events = run_plant(plant, state, sc["u"], 1.0, planar=False)
    ref = CartesianReference(plant.m_Q, plant.m_l, plant.l, plant.g, (plant.I_xx, plant.I_yy, plant.I_zz),
                             sc["u"][0], sc["u"][1:], dim=3)
    X_l0, V_l0, _, _ = plant.system(sc["u"]).payload(state)
    y0 = np.concatenate([q[:3], qd[:3], X_l0, V_l0, euler_matrix(*q[5:8]).ravel(), np.zeros(3)])
    # measured: 2.5e-9 m, event times 1.0e-10 s, 5.5e-10 J
    assert_follows(ref, y0, (t, X_Q, X_l, phi, events), dim=3)


# -- the jerk ------------------------------------------------------------------------------
@pytest.mark.parametrize("e", [0.0, 0.3, 1.0])
def test_jerk_conserves_momentum_and_loses_the_analytic_energy(e):
    """Across the impulse: total momentum to 1e-12, the kinetic energy lost
    equal to 1/2 mu s^2 (1 - e^2) with mu = m_Q m_l/(m_Q + m_l) the reduced
    mass along the cable and s the separating speed (none for e = 1), the
    separating speed reversed times e, the velocities across the cable
    unchanged; and the same velocities as the momentum/restitution reference."""
    from fmus.cable import jerk

    rng = np.random.default_rng(3)
    for dim in (2, 3):
        for _ in range(50):
            m_Q, m_l = rng.uniform(0.2, 3.0, 2)
            X_Q, X_l = rng.uniform(-1, 1, dim), rng.uniform(-1, 1, dim)
            V_Q, V_l = rng.uniform(-3, 3, dim), rng.uniform(-3, 3, dim)
            n = (X_Q - X_l) / np.linalg.norm(X_Q - X_l)
            s = n @ (V_Q - V_l)
            V_Q1, V_l1, P, lost = jerk(X_Q, V_Q, X_l, V_l, m_Q, m_l, e)
            V_Q1, V_l1 = np.array(V_Q1), np.array(V_l1)
            p0, p1 = m_Q * V_Q + m_l * V_l, m_Q * V_Q1 + m_l * V_l1
            np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * max(1.0, np.abs(p0).max()))
            kinetic = lambda a, b: 0.5 * (m_Q * a @ a + m_l * b @ b)  # noqa: E731
            mu = m_Q * m_l / (m_Q + m_l)
            assert kinetic(V_Q, V_l) - kinetic(V_Q1, V_l1) == pytest.approx(0.5 * mu * s * s * (1 - e * e),
                                                                             abs=1e-12)
            assert lost == pytest.approx(0.5 * mu * s * s * (1 - e * e), rel=1e-12, abs=1e-15)
            if e == 1.0:
                assert abs(kinetic(V_Q, V_l) - kinetic(V_Q1, V_l1)) < 1e-12
            assert n @ (V_Q1 - V_l1) == pytest.approx(-e * s, abs=1e-12)
            tangential = lambda v: v - (v @ n) * n  # noqa: E731
            np.testing.assert_allclose(tangential(V_Q1), tangential(V_Q), atol=1e-12)
            ref_Q, ref_l = jerk_reference(V_Q, V_l, n, m_Q, m_l, e)
            np.testing.assert_allclose(V_Q1, ref_Q, atol=1e-12)
            np.testing.assert_allclose(V_l1, ref_l, atol=1e-12)
            assert P == pytest.approx(m_l * (V_l1 - V_l) @ n, rel=1e-9)


# -- energy ------------------------------------------------------------------------------
def _slack_start(plant, planar=True):
    """A slack state with no input: the payload inside the cable's circle,
    flying towards it at 2 m/s relative to the quad (both fall alike)."""
    from fmus.cable import SLACK, Motion

    if planar:
        z = (0.0, 0.0, 0.0, -0.2, -0.3, 0.5, 0.0, 0.0, -1.5, -1.3)
    else:
        z = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.2, 0.1, -0.3, 0.5, 0.2, 0.0, 0.0, 0.0, 0.0, -1.5, -0.4, -1.3)
    return Motion(z, plant.cable_model, plant.restitution, mode=SLACK)


@pytest.mark.parametrize("planar", [True, False], ids=["planar", "spatial"])
@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_without_input_energy_never_increases_and_drops_by_each_jerk(planar, e):
    """No thrust, no torque: energy is conserved in flight and in the taut
    phases, and each jerk removes exactly what it reports; with e < 1 the
    energy never increases, with e = 1 it is conserved."""
    from fmus.cable import SLACK

    plant = PlanarPlant(restitution=e) if planar else SpatialPlant(restitution=e)
    motion = _slack_start(plant, planar)
    u = (0.0, 0.0) if planar else ((0.0,) * 4,)

    def energy():
        return plant.energy_slack(motion.y) if motion.mode == SLACK else plant.energy(motion.y)

    E, lost, events, ref = [energy()], [0.0], [], 0.0
    for k in range(200):
        system = plant.system(*u, phi_ref=ref)
        motion.advance(system, k * DT, DT, SUBSTEPS, events)
        ref = plant.outputs(motion, system.phi_ref)[0][2 if planar else 4]
        E.append(energy())
        lost.append(sum(ev.energy_lost for ev in events))
    E, lost = np.array(E), np.array(lost)
    jerks = [ev for ev in events if ev.kind != "slack"]
    assert jerks and (lost[-1] > 0.1) == (e < 1.0)
    np.testing.assert_allclose(E + lost, E[0], rtol=0, atol=1e-9)  # energy balance, event by event
    if e < 1.0:
        assert np.all(np.diff(E) <= 1e-9)
    else:
        assert len(jerks) >= 2 and all(ev.kind == "rebound" for ev in jerks)
        np.testing.assert_allclose(E, E[0], rtol=0, atol=1e-9)


def test_taut_without_input_energy_is_conserved_as_by_the_rigid_rod():
    """A swinging payload with no input stays taut (T = m_Q m_l l phi_dot^2/M
    >= 0): the hybrid plant conserves energy and equals the rigid rod."""
    hybrid, rigid = PlanarPlant(), PlanarPlant(cable_model=0)
    state = (0.0, 0.0, 1.0, 0.1, 0.3, -0.2, 2.0, 0.05)
    motion, events = hybrid.motion(state), []
    rod = state
    for k in range(300):
        motion.advance(hybrid.system(0.0, 0.0), k * DT, DT, SUBSTEPS, events)
        rod, _ = rigid.step(rod, 0.0, 0.0, DT)
    assert not events and motion.y == rod
    assert hybrid.energy(motion.y) == pytest.approx(hybrid.energy(state), abs=1e-9)


# -- rigid and hybrid agree while taut; the planar restriction of the 3D plant ---------
@pytest.mark.parametrize("case", ["case1", "case2", "case3"])
def test_rigid_and_hybrid_agree_where_the_cable_stays_taut(case):
    """Both paper cases and case 3 keep the cable taut: the closed loops with
    the rigid rod and with the cable agree to 1e-12 (the same arithmetic)."""
    from pure_models import run_inprocess, run_spatial_arrays

    if case == "case3":
        a = run_spatial_arrays(30.0, plant=dict(theta_l_0=math.radians(20), phi_l_0=math.radians(30), cable_model=0))
        b = run_spatial_arrays(30.0, plant=dict(theta_l_0=math.radians(20), phi_l_0=math.radians(30), cable_model=1))
        assert np.all(b[4] > 0)
        diff = max(np.max(np.abs(x - y)) for x, y in zip(a[1:4], b[1:4]))
    else:
        from cosim.cases import get_case

        parameters = {k: dict(v) for k, v in get_case(case).parameters.items()}
        stop = get_case(case).stop_time
        runs = []
        for model in (0, 1):
            parameters.setdefault("plant", {})["cable_model"] = model
            runs.append(run_inprocess(stop, parameters))
        diff = np.max(np.abs(runs[0] - runs[1]))
    assert diff <= 1e-12


def test_planar_restriction_of_the_spatial_hybrid_is_the_planar_hybrid():
    """In the plane (no out-of-plane state or torque) the 3D hybrid plant
    goes slack and snaps taut as the planar one, to 1e-9."""
    planar, spatial = PlanarPlant(), SpatialPlant()
    for sc in SCENARIOS.values():
        u = (sc["u1"], sc["tau"])
        t2, XQ2, Xl2, phi2, ev2 = run_plant(planar, sc["state"], u, 1.0)
        t3, XQ3, Xl3, phi3, ev3 = run_plant(spatial, from_planar(sc["state"]), (u[0], 0.0, u[1], 0.0), 1.0,
                                            planar=False)
        assert [e.kind for e in ev2] == [e.kind for e in ev3] and len(ev2) >= 2
        np.testing.assert_allclose([e.t for e in ev2], [e.t for e in ev3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(XQ3[:, [0, 2]], XQ2, rtol=0, atol=1e-9)
        np.testing.assert_allclose(Xl3[:, [0, 2]], Xl2, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.abs(XQ3[:, 1]) + np.abs(Xl3[:, 1]), 0.0, atol=1e-12)
        np.testing.assert_allclose(phi3, phi2, rtol=0, atol=1e-9)


# -- the FMUs -----------------------------------------------------------------------------
PLANT_FMUS = {"plant": "QuadPayloadPlant.fmu", "plant3d": "QuadPayloadPlant3D.fmu"}


@pytest.mark.parametrize("fmu", PLANT_FMUS)
@pytest.mark.parametrize("name,value,pattern", [
    ("cable_model", 2, r"^cable_model must be 0 \(rigid rod\) or 1 \(taut/slack cable\), got 2$"),
    ("restitution", 1.5, r"^restitution must be in \[0, 1\], got 1\.5$"),
    ("restitution", -0.25, r"^restitution must be >= 0, got -0\.25$"),
    ("I_l", 0.1, r"^I_l must be 0 with cable_model = 1 \(a point-mass payload\), got 0\.1$"),
])
def test_bad_cable_configuration_gives_fmi2Error_naming_it(fmu_dir, tmp_path, fmu, name, value, pattern):
    from fmpy.fmi1 import FMICallException
    from helpers import FMI2_ERROR, Instance

    plant = Instance(fmu_dir / PLANT_FMUS[fmu], tmp_path)
    plant.set(**{name: value})
    with pytest.raises(FMICallException) as info:
        plant.slave.exitInitializationMode()
    plant.close()
    assert info.value.status == FMI2_ERROR
    errors = [m.split(": ", 1)[1] for s, m in plant.messages if s == FMI2_ERROR]
    assert any(re.search(pattern, m) for m in errors), plant.messages


@pytest.mark.parametrize("fmu", PLANT_FMUS)
def test_non_finite_thrust_gives_fmi2Error_while_slack(fmu_dir, tmp_path, fmu):
    from fmpy.fmi1 import FMICallException
    from helpers import FMI2_ERROR, Instance

    plant = Instance(fmu_dir / PLANT_FMUS[fmu], tmp_path)
    plant.set(phi_l_0=math.radians(120.0))
    plant.slave.exitInitializationMode()
    plant.slave.doStep(0.0, DT)
    plant.set(u1=math.inf)
    with pytest.raises(FMICallException) as info:
        plant.slave.doStep(DT, DT)
    plant.close()
    assert info.value.status == FMI2_ERROR
    assert any(re.search(r"^input u1 must be finite, got inf\b", m) for s, m in plant.messages if s == FMI2_ERROR)


def test_planar_fmu_through_slack_and_jerk_equals_the_model(fmu_dir, tmp_path):
    """The FMU released at 120 deg with hover thrust: its outputs equal the
    pure model's Motion to 1e-12; slack, the tension is 0, the distance below
    l, and phi_l is the geometric angle of the positions it reports; the
    energy lost is the jerk's; one message per event."""
    from helpers import Instance

    plant = Instance(fmu_dir / PLANT_FMUS["plant"], tmp_path)
    plant.set(phi_l_0=math.radians(120.0), phi_l_noise_std=0.0)
    plant.slave.exitInitializationMode()
    names = ("x_Q", "z_Q", "phi_l", "x_l", "z_l", "vx_l", "vz_l", "cable_distance", "cable_tension",
             "cable_energy_lost", "phi_l_meas")
    rows, slack = [plant.get(*names)], [plant.slave.getBoolean([plant.vr["cable_slack"]])[0]]
    for k in range(60):
        plant.slave.doStep(k * DT, DT)
        rows.append(plant.get(*names))
        slack.append(plant.slave.getBoolean([plant.vr["cable_slack"]])[0])
    plant.close()
    rows = np.array(rows)
    model = PlanarPlant()
    t, X_Q, X_l, phi, events = run_plant(model, (0.0, 0.0, math.radians(120.0), 0.0, 0.0, 0.0, 0.0, 0.0),
                                         (model.hover_thrust(), 0.0), 0.6)
    np.testing.assert_allclose(rows[:, 0:2], X_Q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 3:5], X_l, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 2], phi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 2], np.arctan2(rows[:, 0] - rows[:, 3], rows[:, 1] - rows[:, 4]), atol=1e-12)
    np.testing.assert_allclose(rows[:, 10], rows[:, 2], atol=0)  # noise off: the measurement is the angle
    jerk = next(e for e in events if e.kind == "taut")
    k_jerk = int(jerk.t / DT) + 1  # the first communication point after the jerk
    assert all(slack[:k_jerk + 1]) and not any(slack[k_jerk + 1:])
    assert np.all(rows[1:k_jerk, 8] == 0.0) and np.all(rows[k_jerk:, 8] > 0.0)
    assert np.all(rows[1:k_jerk, 7] < model.l) and np.all(rows[k_jerk:, 7] == model.l)
    np.testing.assert_allclose(rows[k_jerk:, 9], jerk.energy_lost, rtol=0, atol=0)
    assert np.all(rows[:k_jerk, 9] == 0.0)
    infos = [m for _, m in plant.messages if "snapped taut" in m or "went slack" in m]
    assert len(infos) == 2 and f"{jerk.energy_lost:.6g} J lost" in infos[1]


@pytest.mark.parametrize("e", [0.5, 0.9])
def test_a_chain_of_rebounds_ends_taut(e):
    """Hover thrust, the payload hanging slack 1 cm inside the cable's length:
    it falls onto the cable and rebounds ever less (a Zeno chain: infinitely
    many rebounds in finite time for the exact model); the guard makes the
    small ones inelastic, so the cable ends taut after finitely many events."""
    from fmus.cable import MIN_REBOUND_SPEED, SLACK, TAUT, Motion

    plant = PlanarPlant(restitution=e)
    z = (0.0, 0.0, 0.0, 0.0, -0.99 * plant.l, 0.0, 0.0, 0.0, 0.0, 0.0)
    motion, events, ref = Motion(z, plant.cable_model, e, mode=SLACK), [], 0.0
    for k in range(300):
        system = plant.system(plant.hover_thrust(), 0.0, phi_ref=ref)
        motion.advance(system, k * DT, DT, SUBSTEPS, events)
        ref = plant.outputs(motion, system.phi_ref)[0][2]
    kinds = [ev.kind for ev in events]
    assert motion.mode == TAUT and kinds.count("rebound") >= 3 and kinds.count("taut") == 1
    # without the guard a rebound of separating speed s comes back after
    # ~2 e s / g: the chain would need ln(1e-4 m/s / s_1) / ln(e) rebounds to
    # slow below MIN_REBOUND_SPEED; the guard ends it there or earlier
    s_1 = events[0].impulse / ((1 + e) * plant.m_Q * plant.m_l / plant.M)
    assert kinds[-1] == "taut" and len(events) <= math.log(MIN_REBOUND_SPEED / s_1) / math.log(e) + 2
    assert events[-1].t < 1.0
    mu = plant.m_Q * plant.m_l / plant.M
    speeds = [math.sqrt(2 * ev.energy_lost / (1 - e * e) / mu) for ev in events if ev.kind == "rebound"]
    assert all(a > b for a, b in zip(speeds, speeds[1:]))  # each rebound slower than the last
