"""The controllers' external-force estimate (``tau_d``, fmus/controls.py) and
the swing's slow mean (``tau_trail``): the observer against its closed-form
response on a point mass (a constant and a ramp force), the closed loops
against the PD law's closed-form offset, anti-windup under a force the tilt
limit cannot hold, the estimate beside the mass estimate, both off giving
main's bytes in every case, and case 5's bounds over a few wind seeds."""
import math

import numpy as np
import pytest

from cosim.cases import get_case
from pure_models import COLUMNS, CASE3_PLANT, S, run_inprocess, run_spatial_arrays
from cosim.results import metrics
from fmus.checks import ModelInputError
from fmus.controller.model import PayloadController
from fmus.controller3d.model import PayloadController3D
from fmus.controls import DisturbanceEstimate, SlowMean
from fmus.plant.model import PlanarPlant
from helpers import DATA, run_cli

G = 9.81
DT = 0.01


# -- the observer alone, on a point mass -----------------------------------------------------
def point_mass_estimate(force, M=1.5, tau=0.3, thrust=(2.0, 16.0), n=300, axes=2):
    """A point mass M pushed by a held thrust and the external force
    ``force(t0, t1)`` (its mean over the step), integrated exactly over each
    step; returns the times and the estimate after each step."""
    est = DisturbanceEstimate(M, tau, G, axes)
    v = [0.0] * axes
    est.start(v)
    out = []
    for k in range(n):
        d = force(k * DT, (k + 1) * DT)
        v = [v[i] + DT * ((thrust[i] + d[i]) / M - (G if i == axes - 1 else 0.0)) for i in range(axes)]
        out.append(list(est.update(DT, v, M, thrust, [0.0] * axes, frozen=False)))
    return DT * np.arange(1, n + 1), np.array(out)


def test_constant_force_is_a_first_order_lag_exactly():
    """A constant force D: at every sample d_hat = D (1 - exp(-t/tau_d)), the
    observer's closed form, to rounding."""
    D = (0.6, -1.1)
    t, d_hat = point_mass_estimate(lambda t0, t1: D)
    for i in range(2):
        np.testing.assert_allclose(d_hat[:, i], D[i] * (1.0 - np.exp(-t / 0.3)), rtol=1e-10, atol=1e-12)


def test_ramp_force_lags_by_its_rate_times_tau():
    """A ramp r t: the continuous lag's closed form r (t - tau (1 - exp(-t/tau)))
    within r dt / 2 (the sampled estimate reads the ramp's mean over each step,
    within r dt / 2 of the ramp; the lag has unit gain), so the steady lag is r tau."""
    r, tau = 2.0, 0.3
    t, d_hat = point_mass_estimate(lambda t0, t1: (r * 0.5 * (t0 + t1), 0.0), tau=tau, n=600)
    closed = r * (t - tau * (1.0 - np.exp(-t / tau)))
    assert np.max(np.abs(d_hat[:, 0] - closed)) <= 0.5 * r * DT + 1e-12
    assert r * t[-1] - d_hat[-1, 0] == pytest.approx(r * tau, abs=0.5 * r * DT)
    assert np.all(d_hat[:, 1] == pytest.approx(0.0, abs=1e-9))


def test_three_axes_and_the_vertical_left_to_the_mass_estimate():
    D = (0.4, -0.3, 0.8)
    t, d_hat = point_mass_estimate(lambda t0, t1: D, thrust=(1.0, -1.0, 16.0), axes=3)
    for i in range(3):
        np.testing.assert_allclose(d_hat[:, i], D[i] * (1.0 - np.exp(-t / 0.3)), rtol=1e-10, atol=1e-12)
    est = DisturbanceEstimate(1.5, 0.3, G, 3, vertical=False)
    est.start((0.0, 0.0, 0.0))
    est.update(DT, (0.01, 0.01, 0.5), 1.5, (0.0, 0.0, 14.0), (0.0, 0.0, 0.0), frozen=False)
    assert est.d_hat[2] == 0.0 and est.d_hat[0] != 0.0


def test_estimate_freezes_while_saturated():
    est = DisturbanceEstimate(1.5, 0.3, G, 2)
    est.start((0.0, 0.0))
    assert est.update(DT, (0.1, 0.0), 1.5, (0.0, 14.7), (0.0, 0.0), frozen=True) == [0.0, 0.0]
    # the velocity of the frozen step is the start of the next difference quotient
    est.update(DT, (0.1, 0.0), 1.5, (0.0, 1.5 * G), (0.0, 0.0), frozen=False)
    assert est.d_hat == [0.0, 0.0]


def test_slow_mean_is_a_first_order_lag():
    mean = SlowMean(10.0, 2)
    for k in range(1, 501):
        mean.update(DT, (0.1, -0.2))
    np.testing.assert_allclose(mean.value, np.array([0.1, -0.2]) * (1.0 - math.exp(-5.0 / 10.0)), rtol=1e-12)


@pytest.mark.parametrize("cls", [PayloadController, PayloadController3D])
@pytest.mark.parametrize("name,value", [("tau_d", -0.1), ("tau_d", math.nan), ("tau_trail", -1.0)])
def test_bad_parameters_are_refused_by_name(cls, name, value):
    with pytest.raises(ModelInputError, match=rf"^{name} must .*got {value!r}$"):
        cls(**{name: value})


# -- the planar closed loop under a known external force --------------------------------------
def planar_loop(stop_time, controller_kw, force, m_l=0.5, u1_max=None):
    """Plant (mass m_l), the true swing, controller; ``force(t)`` = (F_x, F_z)
    on the quad, held over each step.  Returns time, x_Q, z_Q, d_hat (n, 2),
    M_hat, saturated flags and the controller."""
    plant = PlanarPlant(m_l=m_l)
    kw = dict(controller_kw)
    if u1_max is not None:
        kw["u1_max"] = u1_max
    controller = PayloadController(**kw)
    state = (0.0,) * 8

    def meas(s):
        return (s[0], s[1], s[4], s[5], s[3], s[7], s[2], s[6])

    n = int(round(stop_time / DT))
    rows = np.empty((n + 1, 7))
    u1, tau_y, _ = controller.start(0.0, meas(state))
    rows[0] = (0.0, 0.0, 0.0, 0.0, 0.0, controller.mass.M_hat, controller._saturated)
    for k in range(n):
        F = force(k * DT)

        def forces(X_Q, V_Q, X_l, V_l, F=F):
            return F, (0.0, 0.0)

        state, _ = plant.step(state, u1, tau_y, DT, forces=forces)
        u1, tau_y, _ = controller.control((k + 1) * DT, meas(state))
        d = controller.disturbance.d_hat
        rows[k + 1] = ((k + 1) * DT, state[0], state[1], d[0], d[1], controller.mass.M_hat, controller._saturated)
    return rows.T, controller


def test_constant_force_hold_position_and_the_pd_law_offset():
    """A constant push (0.6 N along x, -0.3 N along z) on the quad: without the
    estimate the PD law settles at its closed-form offset, F_z / (M kp_z) in
    altitude and F_x / (m_Q kp_x) along x (at rest with phi = 0 the law's
    thrust is M (u_x - lambda phi_ddot) = m_Q u_x: it expects the payload to
    react to the commanded acceleration); with tau_d = 0.3 s the quad returns
    to the origin and d_hat is the force."""
    F = (0.6, -0.3)
    (t, x, z, dx, dz, _, _), _ = planar_loop(30.0, {}, lambda t: F)
    assert x[-1] == pytest.approx(F[0] / (1.0 * 1.0), rel=1e-3)
    assert z[-1] == pytest.approx(F[1] / (1.5 * 4.0), rel=1e-3)
    (t, x, z, dx, dz, _, _), _ = planar_loop(30.0, dict(tau_d=0.3), lambda t: F)
    assert abs(x[-1]) <= 1e-6 and abs(z[-1]) <= 1e-6
    assert dx[-1] == pytest.approx(F[0], abs=1e-6) and dz[-1] == pytest.approx(F[1], abs=1e-6)
    assert np.abs(x).max() <= 0.25 * F[0]  # the estimate takes over before the PD offset builds


def test_a_force_the_tilt_limit_cannot_hold_stays_bounded_and_recovers():
    """12 N along x for 4 s: the tilt limit (30 deg) holds at most
    M g tan(30 deg) = 8.5 N, and the quad is blown away for seconds.  The
    estimate does not move over a step that follows a saturated command,
    stays within the force applied, and once the push ends returns to 0 as
    the quad returns to the origin; it is blown less far than with the
    estimate off."""
    push = 12.0

    def force(t):
        return (push if t < 4.0 else 0.0, 0.0)

    assert push > 1.5 * G * math.tan(math.radians(30.0))
    (t, x, z, dx, dz, _, sat), _ = planar_loop(40.0, dict(tau_d=0.3), force)
    saturated = sat[:-1] > 0.5
    assert saturated.sum() * DT >= 1.0
    assert (np.diff(dx)[saturated] == 0.0).all() and (np.diff(dz)[saturated] == 0.0).all()
    assert np.abs(dx).max() <= push and np.abs(dz).max() <= push
    assert abs(dx[-1]) <= 1e-3 and abs(x[-1]) <= 1e-3 and abs(z[-1]) <= 1e-3
    (_, x_off, _, _, _, _, _), _ = planar_loop(40.0, {}, force)
    assert x.max() < x_off.max()


def test_estimate_beside_the_mass_estimate():
    """A 0.8 kg payload (the controller assumes 0.5 kg) and a 0.6 N push along
    x, both estimates on: M_hat is the true mass, d_hat_x the push, d_hat_z
    stays 0 (the vertical is the mass estimate's), and the quad holds the
    origin; with tau_d alone the vertical estimate takes the mass error as the
    force -(M - M_nominal) g and also holds altitude."""
    (t, x, z, dx, dz, M_hat, _), c = planar_loop(30.0, dict(tau_d=0.3, tau_M=0.1), lambda t: (0.6, 0.0), m_l=0.8)
    assert not c.disturbance.vertical
    assert M_hat[-1] == pytest.approx(1.8, rel=1e-4)
    assert dx[-1] == pytest.approx(0.6, abs=1e-4) and (dz == 0.0).all()
    assert abs(x[-1]) <= 1e-3 and abs(z[-1]) <= 1e-3
    (t, x, z, dx, dz, M_hat, _), _ = planar_loop(30.0, dict(tau_d=0.3), lambda t: (0.6, 0.0), m_l=0.8)
    assert (M_hat == 1.5).all()
    assert dz[-1] == pytest.approx(-(1.8 - 1.5) * G, rel=1e-3)
    assert abs(x[-1]) <= 1e-3 and abs(z[-1]) <= 1e-3


def test_spatial_estimate_holds_a_lateral_push():
    """The 3D controller against a constant 0.5 N push along y on the quad
    (case 3's release, the true swing): the closed-form PD offset
    F_y / (m_Q kp_y) without the estimate (as along x in the plane), the
    origin with it."""
    F = (0.0, 0.5, 0.0)
    off = spatial_push(F, {})
    on = spatial_push(F, dict(tau_d=0.3))
    assert off[1] == pytest.approx(0.5 / (1.0 * 1.0), rel=1e-3)
    assert abs(on[0]) <= 1e-3 and abs(on[1]) <= 1e-3 and abs(on[2]) <= 1e-3


def spatial_push(F, controller_kw, stop_time=40.0):
    from pure_models import meas3
    from fmus.plant3d.model import SpatialPlant, STATE_NAMES

    plant = SpatialPlant()
    ctrl = PayloadController3D(**controller_kw)
    state = tuple(float(CASE3_PLANT.get(f"{n}_0", 0.0)) for n in STATE_NAMES)

    def forces(X_Q, V_Q, X_l, V_l):
        return F, (0.0, 0.0, 0.0)

    u = ctrl.start(0.0, meas3(state))
    motion, events = plant.motion(state), []
    for k in range(int(round(stop_time / DT))):
        system = plant.system(u[:4], forces, phi_ref=state[S["phi_l"]])
        motion.advance(system, k * DT, DT, 4, events)
        state, _ = plant.outputs(motion, system.phi_ref)
        u = ctrl.control((k + 1) * DT, meas3(state))
    return state[S["x_Q"]], state[S["y_Q"]], state[S["z_Q"]]


# -- both off: the results from before either estimate existed ---------------------------------
def _layout_before_the_trajectory(text):
    """A CSV's text in the columns it had before the commanded trajectory
    became a component of its own: the trajectory's columns out, its
    positions back as the controller's last outputs (``controller.x_d``, ...),
    each value's text as written."""
    rows = [line.split(",") for line in text.splitlines()]
    header = rows[0]
    moved = [name for name in ("trajectory.x_d", "trajectory.y_d", "trajectory.z_d") if name in header]
    keep = [i for i, name in enumerate(header) if not name.startswith("trajectory.")]
    last = max(j for j, i in enumerate(keep) if header[i].startswith("controller."))
    order = keep[:last + 1] + [header.index(name) for name in moved] + keep[last + 1:]
    names = [header[i].replace("trajectory.", "controller.") for i in order]
    return "".join(",".join(row) + "\n" for row in [names] + [[row[i] for i in order] for row in rows[1:]])


def _sampled_rows(path):
    """``(columns, rows)`` of a CSV's header and its every 50th row (0.5 s) and last row."""
    import gzip

    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        text = f.read()
    if path.suffix != ".gz":  # a run's CSV in the stored one's columns
        text = _layout_before_the_trajectory(text)
    lines = text.splitlines()
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    if path.suffix != ".gz":  # a run's whole CSV: sample it as the stored one was
        rows = [r for k, r in enumerate(rows) if k % 50 == 0 or k == len(rows) - 1]
    return lines[0].split(","), np.array(rows)


@pytest.mark.stored
@pytest.mark.parametrize("case,args", [("case1", ()), ("case2", ()), ("case3", ()), ("case4", ()), ("case6", ()),
                                       ("case5", ("--estimator", "cdkf", "--set", "controller.tau_d=0",
                                                  "--set", "controller.tau_trail=0"))])
def test_both_off_every_case_gives_the_earlier_results(fmu_dir, tmp_path, case, args):
    """tau_d = tau_trail = 0 (the default; case 5 with the CDKF it ran with
    before): every CSV is the one the code wrote before either existed
    (tests/data/tau_d_off/: every 50th row, stored), within the stored tier,
    in the columns it had then (the commanded trajectory was the
    controller's x_d, z_d)."""
    from stored import assert_columns_close

    done = run_cli(case, "--out", str(tmp_path), "--fmus", str(fmu_dir), "--no-plot", *args)
    assert done.returncode in (0, 3), done.stderr  # 3: case 5 with both off misses bounds; not what this checks
    written = sorted(tmp_path.glob("*.csv"))
    assert written
    for path in written:
        columns, rows = _sampled_rows(path)
        stored_columns, stored = _sampled_rows(DATA / "tau_d_off" / f"{path.stem}.csv.gz")
        assert columns == stored_columns, path.name
        assert_columns_close(rows, stored, columns, where=path.name)


# -- case 5 -------------------------------------------------------------------------------------
CASE5_COLUMNS = list(COLUMNS) + [f"wind.{n}" for n in ("wind_x", "wind_y", "wind_z")]


def case5_rows(seed, turbulence=True, true_force=False, estimator="ekf"):
    case = get_case("case5")
    parameters = {k: dict(v) for k, v in case.parameters.items()}
    parameters["wind"]["noise_seed"] = seed
    if not turbulence:
        parameters["wind"]["turbulence_level"] = 0
    data = run_inprocess(case.stop_time, parameters, estimator=estimator, wind=True, true_force=true_force)
    return {label: (value, ok) for label, value, _, _, ok in metrics(case, CASE5_COLUMNS, data)}, data


def trailing_angle(airspeed, cd_area_l=0.01, rho=1.225, m_l=0.5):
    """The quasi-static trailing angle at constant velocity: the cable along
    gravity plus the payload's drag, tan(phi) = D_l / (m_l g)."""
    return math.degrees(math.atan(0.5 * rho * cd_area_l * airspeed ** 2 / (m_l * G)))


def test_case5_steady_wind_meets_the_issues_targets():
    """The steady 5 m/s headwind: |x_Q - 150 m| <= 0.02 m at the end (the PD
    law alone: ~0.45 m), peak |z_Q| <= 0.3 m, RMS swing about the trailing
    angle <= 0.5 deg in both windows; the trailing angle (the window's mean
    swing) is the closed form at 8 m/s through the air (cruise) and 5 m/s
    (hover)."""
    rows, _ = case5_rows(0, turbulence=False)
    assert rows["|x_Q - 150 m| at end"][0] <= 0.02
    assert rows["peak |z_Q|"][0] <= 0.3
    assert rows["RMS swing about trail, 30-50 s"][0] <= 0.5
    assert rows["RMS swing about trail, 90-100 s"][0] <= 0.5
    assert rows["trailing angle, 30-50 s"][0] == pytest.approx(trailing_angle(8.0), abs=0.01)
    assert rows["trailing angle, 90-100 s"][0] == pytest.approx(trailing_angle(5.0), abs=0.02)
    assert all(ok is not False for _, ok in rows.values())
    case = get_case("case5")
    parameters = {k: dict(v) for k, v in case.parameters.items()}
    parameters["wind"]["turbulence_level"] = 0
    parameters["controller"].update(tau_d=0.0, tau_trail=0.0)
    data = run_inprocess(case.stop_time, parameters, estimator="ekf", wind=True)
    x_end = abs(data[-1, CASE5_COLUMNS.index("plant.x_Q")] - 150.0)
    assert 0.3 <= x_end <= 0.6


@pytest.mark.parametrize("seed", [0, 7, 13])
def test_case5_every_bound_holds_in_turbulence(seed):
    rows, _ = case5_rows(seed)
    failed = [label for label, (_, ok) in rows.items() if ok is False]
    assert not failed, failed


def test_the_issues_2_deg_swing_bound_is_out_of_reach_in_turbulence():
    """The reference (the true drag force and the true swing fed to this
    controller: the best its structure can do) swings more than 2 deg about
    the trailing angle over 30-50 s in wind seed 7, and holds the trailing
    angle to 1e-4 deg in the steady wind; case 5's bound is set from it."""
    rows, _ = case5_rows(7, true_force=True, estimator="truth")
    assert rows["RMS swing about trail, 30-50 s"][0] > 2.0
    steady, _ = case5_rows(0, turbulence=False, true_force=True, estimator="truth")
    assert steady["RMS swing about trail, 30-50 s"][0] <= 1e-4
    assert steady["|x_Q - 150 m| at end"][0] <= 1e-3


def test_case5_from_the_command_line_meets_every_bound(fmu_dir, tmp_path):
    done = run_cli("case5", "--out", str(tmp_path), "--fmus", str(fmu_dir), "--no-plot")
    assert done.returncode == 0, done.stderr
    assert "EKF in the loop" in done.stdout
    table = [line for line in done.stdout.splitlines() if line.rstrip().endswith((" yes", " NO"))]
    assert len(table) >= 8 and not any(line.rstrip().endswith(" NO") for line in table), done.stdout


# -- case 7 -------------------------------------------------------------------------------------
def case7_rows(seed, turbulence=True, true_force=False, estimator="ekf", stop_time=None):
    from pure_models import run_spatial

    case = get_case("case7")
    parameters = {k: dict(v) for k, v in case.parameters.items()}
    parameters["wind"]["noise_seed"] = seed
    if not turbulence:
        parameters["wind"]["turbulence_level"] = 0
    columns, data = run_spatial(stop_time or case.stop_time, parameters, estimator=estimator, wind=True,
                                true_force=true_force)
    return {label: (value, ok) for label, value, _, _, ok in metrics(case, columns, data)}, (columns, data)


def test_case7_fmus_give_the_pure_models_numbers(fmu_dir):
    """The spatial system in the wind through the master (3D EKF, wind FMU
    stepped last) equals the in-process loop over the pure models to 1e-12."""
    from cosim.master import Master
    from cosim.system import SPATIAL_WIND
    from helpers import columns_of

    case = get_case("case7")
    master = Master(SPATIAL_WIND.fmu_paths(fmu_dir), SPATIAL_WIND.wiring(), SPATIAL_WIND.order)
    result = master.run(5.0, case.parameters)
    assert result.error is None
    from pure_models import run_spatial

    columns, reference = run_spatial(5.0, case.parameters, estimator="ekf", wind=True)
    got = columns_of(result)
    for i, name in enumerate(columns):
        np.testing.assert_allclose(got[name], reference[:, i], rtol=0, atol=1e-12, err_msg=name)
    assert np.std(got["wind.wind_y"]) > 0.5 and abs(np.mean(got["wind.wind_y"])) > 2.0


def test_case7_steady_crosswind_trails_at_the_closed_form_angle():
    """Steady 5 m/s along y, no turbulence: the quad holds the origin (within
    1 cm at 30 s, after case 3's release), the lateral swing trails at
    atan(D_l / (m_l g)) at 5 m/s and the longitudinal one hangs at 0."""
    rows, _ = case7_rows(0, turbulence=False)
    assert rows["|x_Q| at end"][0] <= 0.01 and rows["|y_Q| at end"][0] <= 0.01
    assert rows["trailing theta_l, last 10 s"][0] == pytest.approx(trailing_angle(5.0), abs=0.01)
    assert abs(rows["trailing phi_l, last 10 s"][0]) <= 0.01
    assert rows["RMS theta_l about trail, last 10 s"][0] <= 0.5


@pytest.mark.parametrize("seed", [0, 2, 5])
def test_case7_every_bound_holds_in_turbulence(seed):
    rows, _ = case7_rows(seed)
    failed = [label for label, (_, ok) in rows.items() if ok is False]
    assert not failed, failed


def test_case7_reference_misses_2_deg_lateral_swing_in_seed_2():
    """The reference loop (true drag, true swing) swings more than 2 deg
    about the lateral trailing angle in wind seed 2: the bound is set from it."""
    rows, _ = case7_rows(2, true_force=True, estimator="truth")
    assert rows["RMS theta_l about trail, last 10 s"][0] > 2.0
    assert rows["|y_Q| at end"][0] <= 0.1


def test_case7_from_the_command_line(fmu_dir, tmp_path):
    done = run_cli("case7", "--out", str(tmp_path), "--fmus", str(fmu_dir))
    assert done.returncode == 0, done.stderr
    assert "3D EKF in the loop" in done.stdout
    table = [line for line in done.stdout.splitlines() if line.rstrip().endswith((" yes", " NO"))]
    assert len(table) >= 6 and not any(line.rstrip().endswith(" NO") for line in table), done.stdout
    assert (tmp_path / "case7.png").exists() and (tmp_path / "case7_path.png").exists()


@pytest.mark.parametrize("case", ["case1", "case2", "case3", "case4", "case6"])
def test_the_other_cases_meet_every_bound_with_both_on(fmu_dir, tmp_path, case):
    """tau_d = 0.05 s and tau_trail = 10 s (case 5's) on cases 1-4 and 6: every bound still holds."""
    done = run_cli(case, "--out", str(tmp_path), "--fmus", str(fmu_dir), "--no-plot",
                   "--set", "controller.tau_d=0.05", "--set", "controller.tau_trail=10")
    assert done.returncode == 0, done.stderr
    table = [line for line in done.stdout.splitlines() if line.rstrip().endswith((" yes", " NO"))]
    assert len(table) >= 4 and not any(line.rstrip().endswith(" NO") for line in table), done.stdout
