"""Tests of the cooperative plant (``fmus/coop_plant``): N quads, one payload,
cables taut or slack each on its own.

The references are independent of the code under test: the same mechanics as
one KKT system in world-frame rotation matrices (``coop_reference.py``, numpy
and scipy: no Euler-angle formula, no Schur complement, no hand-written
solve), integrated by ``solve_ivp`` at 1e-12 with its own event location;
the single-cable spatial plant (``fmus/plant3d``, minimal coordinates by
Euler-Lagrange); and conservation of energy and momentum.
"""
import itertools
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coop_reference import Reference
from fmus.checks import ModelInputError
from fmus.coop_plant.component import CoopPlant2, CoopPlant3, ROTORTM, coop_plant_class
from fmus.coop_plant.model import CoopModel, CoopMotion, rotation
from fmus.plant3d.model import SpatialPlant

TOL = 1e-9


def random_system(rng, n, rigid):
    m = rng.uniform(0.2, 1.5, n)
    J = rng.uniform(0.001, 0.03, (n, 3))
    l = rng.uniform(0.5, 1.5, n)
    m_L = rng.uniform(0.1, 1.0)
    J_L = rng.uniform(0.002, 0.05, 3) if rigid else None
    r = rng.uniform(-0.4, 0.4, (n, 3)) if rigid else None
    return CoopModel(m, J, l, m_L, J_L, r), Reference(m, J, l, m_L, J_L, r)


def random_state(rng, model, taut):
    """Taut cables at their length, slack ones shorter; every velocity random."""
    y = [0.0] * model.size
    b = model.base
    y[b:b + 3], y[b + 3:b + 6] = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
    if model.rigid:
        y[b + 6:b + 9], y[b + 9:b + 12] = rng.uniform(-0.8, 0.8, 3), rng.uniform(-1, 1, 3)
    R = np.array(rotation(*y[b + 6:b + 9])).reshape(3, 3) if model.rigid else np.eye(3)
    for i in range(model.n):
        k = 12 * i
        u = rng.normal(size=3)
        u[2] = abs(u[2]) + 0.5
        u /= np.linalg.norm(u)
        length = model.l[i] * (1.0 if taut[i] else rng.uniform(0.3, 0.95))
        y[k:k + 3] = np.array(y[b:b + 3]) + R @ np.array(model.r[i]) + length * u
        y[k + 3:k + 6], y[k + 6:k + 9] = rng.uniform(-0.8, 0.8, 3), rng.uniform(-1, 1, 3)
        y[k + 9:k + 12] = rng.uniform(-2, 2, 3)
    return [float(v) for v in y]


def euler_R(y, k):
    return Rotation.from_euler("ZYX", [y[k + 2], y[k + 1], y[k]]).as_matrix()


def compare(model, ref, y, u, taut, loops=False):
    """The largest difference of accelerations and tensions, model (its
    generated code, or with ``loops`` its loops) against reference."""
    dy, T = (model.derivative_loops if loops else model.derivative)(y, u, taut)
    per_quad, a_L, alpha_L, T_ref = ref.solve(ref.from_model(y), u, taut)
    err = [np.max(np.abs(np.array(T) - T_ref)) / max(1.0, np.max(np.abs(T_ref)))]
    for i in range(model.n):
        k = 12 * i
        R = euler_R(y, k + 3)
        err.append(np.max(np.abs(np.array(dy[k + 6:k + 9]) - per_quad[i][0])))
        err.append(np.max(np.abs(R @ np.array(dy[k + 9:k + 12]) - per_quad[i][1])))  # body -> world
    b = model.base
    err.append(np.max(np.abs(np.array(dy[b + 3:b + 6]) - a_L)))
    if model.rigid:
        err.append(np.max(np.abs(euler_R(y, b + 6) @ np.array(dy[b + 9:b + 12]) - alpha_L)))
    return max(err)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("rigid", [False, True], ids=["point-mass", "rigid-body"])
def test_accelerations_match_the_kkt_reference_in_every_taut_slack_combination(n, rigid):
    rng = np.random.default_rng(10 * n + rigid)
    for taut in itertools.product([True, False], repeat=n):
        for _ in range(2):
            model, ref = random_system(rng, n, rigid)
            y = random_state(rng, model, taut)
            u = [(rng.uniform(0, 20), *rng.uniform(-0.5, 0.5, 3)) for _ in range(n)]
            assert compare(model, ref, y, u, taut) < TOL, taut
            assert compare(model, ref, y, u, taut, loops=True) < TOL, taut


def test_one_quad_with_a_point_mass_is_the_single_cable_plant():
    """N = 1, point mass: the accelerations of fmus/plant3d's Euler-Lagrange
    model in its swing coordinates, at 40 random states and inputs."""
    rng = np.random.default_rng(5)
    for _ in range(40):
        p = dict(m_Q=rng.uniform(0.3, 3.0), m_l=rng.uniform(0.05, 2.0), l=rng.uniform(0.2, 2.0),
                 g=rng.uniform(1.0, 20.0), I_xx=rng.uniform(0.005, 0.1), I_yy=rng.uniform(0.005, 0.1),
                 I_zz=rng.uniform(0.005, 0.1))
        single = SpatialPlant(**p, cable_model=0)
        coop = CoopModel([p["m_Q"]], [(p["I_xx"], p["I_yy"], p["I_zz"])], [p["l"]], p["m_l"], g=p["g"])
        q = list(rng.uniform(-1, 1, 8))
        qd = list(rng.uniform(-1.5, 1.5, 8))
        u = (rng.uniform(0, 40), *rng.uniform(-1, 1, 3))
        qdd = single.accelerations(q, qd, *u)
        state = q + qd
        sys = single.system(u)
        X_l, V_l, _, _ = sys.payload(state)
        tension = sys.tension(state, sys.taut_f(state))
        w = single.body_rates(state)
        y = list(q[:3]) + [q[5], q[6], q[7]] + list(qd[:3]) + list(w) + list(X_l) + list(V_l)
        dy, T = coop.derivative(y, [u], [True])
        # the Euler-angle accelerations as body-rate derivatives: w = J2(eta) eta_dot
        ph, th = q[5], q[6]
        phd, thd = qd[5], qd[6]
        J2 = np.array([[1, 0, -math.sin(th)], [0, math.cos(ph), math.sin(ph) * math.cos(th)],
                       [0, -math.sin(ph), math.cos(ph) * math.cos(th)]])
        J2_dot = np.array([[0, 0, -math.cos(th) * thd],
                           [0, -math.sin(ph) * phd, math.cos(ph) * math.cos(th) * phd - math.sin(ph) * math.sin(th) * thd],
                           [0, -math.cos(ph) * phd, -math.sin(ph) * math.cos(th) * phd - math.cos(ph) * math.sin(th) * thd]])
        w_dot = J2 @ np.array(qdd[5:8]) + J2_dot @ np.array(qd[5:8])
        assert np.max(np.abs(np.array(dy[6:9]) - qdd[0:3])) < TOL
        assert np.max(np.abs(np.array(dy[9:12]) - w_dot)) < TOL * max(1.0, np.max(np.abs(w_dot)))
        assert abs(T[0] - tension) < TOL * max(1.0, abs(tension))
        # the payload's acceleration from the momentum balance of the whole system
        R = euler_R(y, 3)
        a_l = (u[0] * R[:, 2] - (p["m_Q"] + p["m_l"]) * p["g"] * np.array([0, 0, 1.0])
               - p["m_Q"] * np.array(qdd[0:3])) / p["m_l"]
        assert np.max(np.abs(np.array(dy[15:18]) - a_l)) < TOL * max(1.0, np.max(np.abs(a_l)))


def _motion_run(model, y0, u, taut, t_end, substeps=40, dt=0.01, restitution=0.0):
    motion = CoopMotion(model, y0, restitution, taut=list(taut))
    events = []
    for k in range(round(t_end / dt)):
        motion.advance(u, k * dt, dt, substeps, events)
    return motion, events


def _positions(model, y):
    return np.array([y[12 * i:12 * i + 3] for i in range(model.n)]), np.array(y[model.base:model.base + 3])


def _triangle(rng=None):
    m_l, J_l, attach = ROTORTM[3]
    r = [a for a, _ in attach]
    l = [b for _, b in attach]
    m, J = [0.25] * 3, [(0.000601, 0.000589, 0.001076)] * 3
    return CoopModel(m, J, l, m_l, J_l, r), Reference(m, J, l, m_l, J_l, r)


def _hanging(model, slack=(), tilt=0.3, by=0.05):
    """The triangle hanging with each cable tilted outwards by ``tilt`` (rad),
    at rest; the cables in ``slack`` shorter than their length by ``by``."""
    y = [0.0] * model.size
    for i in range(model.n):
        r = np.array(model.r[i])
        out = np.array([r[0], r[1], 0.0]) / np.hypot(r[0], r[1])
        u = math.sin(tilt) * out + math.cos(tilt) * np.array([0, 0, 1.0])
        y[12 * i:12 * i + 3] = r + (model.l[i] - (by if i in slack else 0.0)) * u
    return y


@pytest.mark.parametrize("slack", [(), (1,)], ids=["all-taut", "one-slack"])
def test_short_trajectory_matches_the_reference_integrated_at_1e_12(slack):
    model, ref = _triangle()
    y0 = _hanging(model, slack, by=0.3)  # slack by 0.3 m: it stays slack for the 0.15 s
    u = [(4.0, 1e-4, -2e-4, 1e-4), (2.6 if slack else 3.5, -1e-4, 0.0, 2e-4), (4.2, 0.0, 1e-4, -1e-4)]
    taut = [i not in slack for i in range(3)]
    motion, events = _motion_run(model, y0, u, taut, 0.15)
    assert events == []
    sol = ref.integrate(ref.from_model(y0), u, taut, 0.15)
    X, XL = _positions(model, motion.y)
    X_ref, XL_ref = ref.positions(sol.y[:, -1])
    assert np.max(np.abs(X - X_ref)) < TOL and np.max(np.abs(XL - XL_ref)) < TOL
    # the payload's attitude
    b = model.base
    R = euler_R(motion.y, b + 6)
    assert np.max(np.abs(R - ref.unpack(sol.y[:, -1])[3])) < TOL


def test_energy_is_conserved_with_every_cable_taut_and_no_input():
    """Free fall without thrust or torque, the system spinning about the
    vertical with its cables stretched outwards: the total energy (the
    gravity's included) stays constant to 1e-9 J over 2 s, no cable slackens."""
    model, _ = _triangle()
    y = _hanging(model, tilt=1.2)
    omega = np.array([0.3, -0.2, 3.0])  # mostly about the vertical
    b = model.base
    XL = np.array(y[b:b + 3])
    for i in range(3):
        X = np.array(y[12 * i:12 * i + 3])
        y[12 * i + 6:12 * i + 9] = np.cross(omega, X - XL)
    y[b + 9:b + 12] = omega  # the payload level: body rates = world rates
    u = [(0.0, 0.0, 0.0, 0.0)] * 3
    E0 = model.energy(y)
    motion, events = _motion_run(model, y, u, [True] * 3, 2.0, substeps=10)
    assert events == [] and all(motion.taut)
    assert abs(model.energy(motion.y) - E0) < 1e-9
    assert min(model.derivative(motion.y, u, motion.taut)[1]) > 0.0


def _released(model, i, speed):
    """The triangle at rest with cable ``i`` 5 cm slack and its quad flying away from the attachment point."""
    y = _hanging(model, slack=(i,))
    cab = model.cables(y)
    y[12 * i + 6:12 * i + 9] = list(speed * np.array(cab[i][2]))
    return y


@pytest.mark.parametrize("e", [0.0, 0.5])
def test_momentum_is_conserved_through_a_jerk(e):
    """One cable of three snaps taut while the other two are taut: at the
    jerk, linear and angular momentum are unchanged (the impulses are
    internal), each quad's momentum changes by -P_i n_i, the taut cables keep
    a zero separating speed and the new one's is -e times what it was."""
    model, _ = _triangle()
    y0 = _released(model, 1, 1.0)
    motion, events = _motion_run(model, y0, [(0.0,) * 4] * 3, [True, False, True], 0.2, substeps=4, restitution=e)
    jerks = [ev for ev in events if ev.kind in ("taut", "rebound")]
    assert jerks and jerks[0].cables == (1,)
    ev = jerks[0]
    p0, L0 = model.momentum(ev.before)
    p1, L1 = model.momentum(ev.after)
    assert np.max(np.abs(np.array(p1) - p0)) < 1e-12 and np.max(np.abs(np.array(L1) - L0)) < 1e-12
    cab = model.cables(ev.before)
    for i in range(3):
        dp = model.m[i] * (np.array(ev.after[12 * i + 6:12 * i + 9]) - ev.before[12 * i + 6:12 * i + 9])
        assert np.max(np.abs(dp + ev.impulses[i] * np.array(cab[i][2]))) < 1e-12
    assert min(ev.impulses) >= 0.0 and ev.impulses[1] > 0.0
    sigma0 = model.separating_speeds(cab)
    sigma1 = model.separating_speeds(model.cables(ev.after))
    assert abs(sigma1[0]) < 1e-12 and abs(sigma1[2]) < 1e-12
    assert abs(sigma1[1] + e * sigma0[1]) < 1e-12
    assert ev.energy_lost > 0.0


def test_slack_then_taut_episode_of_one_cable_of_three_matches_the_reference():
    """Cable 2 of the triangle starts 5 cm slack, its quad climbing under
    more thrust than it needs alone: the event time and state against
    solve_ivp's event location on the reference, the jerk against the
    reference's impulse (its KKT system with the velocity jump), momentum."""
    model, ref = _triangle()
    y0 = _hanging(model, slack=(1,))
    u = [(4.0, 0.0, 0.0, 0.0), (5.0, 0.0, 0.0, 0.0), (4.0, 0.0, 0.0, 0.0)]
    motion, events = _motion_run(model, y0, u, [True, False, True], 0.3, substeps=40)
    jerk = [ev for ev in events if ev.kind == "taut"]
    assert [ev.cables for ev in events] == [(1,)], [(ev.kind, ev.cables, ev.t) for ev in events]
    ev = jerk[0]

    def gap(t, z):
        return ref.gap(z, 1)

    gap.terminal, gap.direction = True, 1
    sol = ref.integrate(ref.from_model(y0), u, [True, False, True], 0.3, events=gap)
    t_ref, z_ref = sol.t_events[0][0], sol.y_events[0][0]
    assert abs(ev.t - t_ref) < TOL
    X, XL = _positions(model, ev.before)
    X_ref, XL_ref = ref.positions(z_ref)
    assert np.max(np.abs(X - X_ref)) < TOL and np.max(np.abs(XL - XL_ref)) < TOL
    # the reference's jerk: M dv + G^T P = 0, G (v + dv) = 0 on the three cables
    after_ref = ref.impulse(z_ref, [True, True, True])
    after = ref.from_model(ev.after)
    velocities = [slice(18 * i + 12, 18 * i + 15) for i in range(3)] + [slice(57, 60), slice(69, 72)]
    for s in velocities:
        assert np.max(np.abs(after[s] - after_ref[s])) < 1e-8
    p0, L0 = model.momentum(ev.before)
    p1, L1 = model.momentum(ev.after)
    assert np.max(np.abs(np.array(p1) - p0)) < 1e-12 and np.max(np.abs(np.array(L1) - L0)) < 1e-12


def test_a_taut_cable_goes_slack_where_its_tension_crosses_zero():
    """Quad 1 of the bar cuts its thrust: its cable's tension falls through
    zero inside a step, and the event is where the reference's tension (its
    own KKT multiplier) is zero, at the time solve_ivp locates."""
    m_l, J_l, attach = ROTORTM[2]
    r, l = [a for a, _ in attach], [b for _, b in attach]
    m, J = [0.25] * 2, [(0.000601, 0.000589, 0.001076)] * 2
    model, ref = CoopModel(m, J, l, m_l, J_l, r), Reference(m, J, l, m_l, J_l, r)
    y0 = [0.0] * model.size
    for i in range(2):
        y0[12 * i:12 * i + 3] = [r[i][0] + 0.1, r[i][1], r[i][2] + math.sqrt(l[i] ** 2 - 0.01)]
    # quad 1 accelerates downwards faster than the payload can fall only after a while: a thrust
    # that decreases the tension gradually through the swing
    u = [(2.0, 0.0, 0.0, 0.0), (3.2, 0.0, 0.0, 0.0)]
    motion, events = _motion_run(model, y0, u, [True, True], 0.5, substeps=10)
    slack = [ev for ev in events if ev.kind == "slack"]
    assert slack and slack[0].cables == (0,)
    ev = slack[0]

    def tension(t, z):
        return ref.solve(z, u, [True, True])[3][0]

    tension.terminal, tension.direction = True, -1
    sol = ref.integrate(ref.from_model(y0), u, [True, True], 0.5, events=tension)
    assert abs(ev.t - sol.t_events[0][0]) < TOL
    assert abs(model.derivative(ev.before, u, [True, True])[1][0]) < 1e-8


@pytest.mark.parametrize("change, message", [
    (dict(payload_model=2), "payload_model must be 0"),
    (dict(slack_1_0=0.6), "slack_1_0"),
    (dict(l_1=-1.0), "l_1"),
    (dict(nonsense=1.0), "unknown plant parameter"),
])
def test_bad_parameters_are_refused_by_name(change, message):
    with pytest.raises(ModelInputError, match=message):
        CoopPlant2(**dict(CoopPlant2.defaults(), **change))


def test_seven_quads_are_refused():
    with pytest.raises(ModelInputError, match="1 to 6 quads"):
        CoopModel([1.0] * 7, [(0.01,) * 3] * 7, [1.0] * 7, 1.0)


def test_a_quad_beyond_its_cable_is_refused():
    model, _ = _triangle()
    y = _hanging(model)
    y[2] += 0.01
    with pytest.raises(ModelInputError, match="beyond the cable length"):
        CoopMotion(model, y)


def test_the_bar_hovers_at_rest_under_the_static_thrusts():
    """The component at its defaults (RotorTM's bar under two quads, cables
    vertical) with thrusts (m_Q + m_l/2) g holds still: tensions m_l g / 2."""
    plant = CoopPlant2(**CoopPlant2.defaults())
    m_l = ROTORTM[2][0]
    inputs = dict(CoopPlant2.start_inputs(), u1_1=(0.25 + m_l / 2) * 9.81, u1_2=(0.25 + m_l / 2) * 9.81)
    out = plant.start(0.0, inputs)
    for k in range(100):
        out = plant.step(0.01 * k, 0.01, inputs)
    for i in (1, 2):
        assert abs(out[f"cable_tension_{i}"] - m_l * 9.81 / 2) < 1e-9
    assert abs(out["z_l"]) < 1e-9 and abs(out["x_l"]) < 1e-12


def test_a_slack_cable_of_the_triangle_snaps_taut_with_a_note():
    plant = CoopPlant3(**dict(CoopPlant3.defaults(), slack_2_0=0.1))
    inputs = CoopPlant3.start_inputs()
    plant.start(0.0, inputs)
    slack = []
    for k in range(30):
        out = plant.step(0.01 * k, 0.01, inputs)
        slack.append(out["cable_slack_2"])
    notes = [text for _, text in plant.messages()]
    assert any("cable 2 snapped taut" in text for text in notes)
    assert slack[0] and not slack[-1] and out["cable_energy_lost"] > 0.0
    assert abs(out["cable_distance_2"] - plant.model.l[1]) < 1e-12


def test_any_n_builds_its_ports():
    cls = coop_plant_class(6)
    names = [p.name for p in cls.PORTS]
    assert "u1_6" in names and "cable_tension_6" in names and "u1_7" not in names


def test_a_jerk_of_several_cables_solves_its_complementarity_problem():
    """Random states of the triangle with cable 2 meeting its length while
    the others are taut: every impulse >= 0, a cable with an impulse leaves
    at its target speed (0; -e sigma for the new one), a cable without one
    does not separate (a taut one goes slack), and momentum is unchanged;
    over 40 states some jerks release a taut cable, so both branches are seen."""
    model, _ = _triangle()
    rng = np.random.default_rng(4)
    released_seen = 0
    for _ in range(40):
        y = _hanging(model, tilt=0.4)
        for k in range(model.size):
            if k % 12 >= 6 or k >= model.base:
                y[k] = float(rng.uniform(-1, 1))
        y = model.project(y, [True, False, True])  # cables 1 and 3 taut, at rest relative to their points
        cab = model.cables(y)
        sigma = model.separating_speeds(cab)
        if sigma[1] <= 0.0:
            continue
        e = float(rng.choice([0.0, 0.4]))
        after, P, released, joined = model.impulse(y, [True, False, True], [1], e)
        s1 = model.separating_speeds(model.cables(after))
        assert min(P) >= 0.0 and joined == [1] and P[1] > 0.0
        assert abs(s1[1] + e * sigma[1]) < 1e-12
        for i in (0, 2):
            if P[i] > 0.0:
                assert abs(s1[i]) < 1e-12 and i not in released
            else:
                assert s1[i] <= 1e-12 and i in released
        released_seen += bool(released)
        p0, L0 = model.momentum(y)
        p1, L1 = model.momentum(after)
        assert np.max(np.abs(np.array(p1) - p0)) < 1e-12 and np.max(np.abs(np.array(L1) - L0)) < 1e-12
    assert released_seen > 0
