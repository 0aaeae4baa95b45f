"""The cooperative cases (8: two quads carry a bar; 9: three quads carry a
triangle on unequal cables; 10: their dash, with slack cables; 11: four quads carry a box along a
path) through the built FMUs and the fmpy master: their
bounds, their figures, and the same run over the component classes wired by
the system's own connections (no FMI) to the bit."""
import numpy as np
import pytest

from cosim.cases import CASES
from cosim.system import get_system
from fmus.registry import component_class
from helpers import assert_meets_case, csv_columns, run_case

#: each case's payload at the end within this of its commanded position (m)
COOP_CASES = {"case8": 0.02, "case9": 0.02, "case10": 0.02, "case11": 0.02}


@pytest.fixture(scope="module", params=list(COOP_CASES))
def coop_run(request, fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    run_case(request.param, fmu_dir=fmu_dir, out=out)
    return request.param, out


def _over_the_components(case, stop_time, dt=0.01):
    """The system stepped as the Gauss-Seidel master steps it, over the
    component classes: each instance in order, its inputs from the
    connections' sources as they stand (already stepped, or still at t_k)."""
    system = get_system(case.system)
    instances = {name: component_class(file[:-len(".fmu")]) for name, file in system.fmus.items()}
    models = {name: cls(**dict(cls.defaults(), **case.parameters.get(name, {}))) for name, cls in instances.items()}
    inputs = {name: cls.start_inputs() for name, cls in instances.items()}
    outputs = {}

    def feed(name):
        for source, target in system.connections:
            s, t = source.split("."), target.split(".")
            if t[0] == name and s[0] in outputs:
                inputs[name][t[1]] = outputs[s[0]][s[1]]
        return dict(inputs[name])

    for name in system.order:
        outputs[name] = models[name].start(0.0, feed(name))
    rows = [dict(outputs["plant"])]
    for k in range(round(stop_time / dt)):
        for name in system.order:
            outputs[name] = models[name].step(k * dt, dt, feed(name))
        rows.append(dict(outputs["plant"]))
    return rows


def test_the_case_meets_its_bounds(coop_run):
    name, out = coop_run
    case = CASES[name]
    c = csv_columns(out / f"{name}.csv")
    assert c["time"][-1] == pytest.approx(case.stop_time)
    assert_meets_case(name, c)
    # the payload's target: the trajectory's where it commands the payload (reference_mode 1), else the allocation's
    commander = "trajectory" if case.parameters["allocation"].get("reference_mode", 0) == 1 else "allocation"
    target = [case.parameters.get(commander, {}).get(f"{a}_ref", 0.0) for a in "xyz"]
    assert [c[f"plant.{a}_l"][-1] for a in "xyz"] == pytest.approx(target, abs=COOP_CASES[name])
    assert (out / f"{name}.png").stat().st_size > 0 and (out / f"{name}_path.png").stat().st_size > 0


def test_through_fmi_the_case_is_the_components_run_to_the_bit(coop_run):
    name, out = coop_run
    c = csv_columns(out / f"{name}.csv")
    rows = _over_the_components(CASES[name], 2.0)
    for column in ("x_l", "z_l", "pitch_l", "roll_l", "x_Q_1", "z_Q_2", "phi_1", "cable_tension_2"):
        ours = np.array([row[column] for row in rows])
        assert np.array_equal(c[f"plant.{column}"][:len(ours)], ours), column


@pytest.mark.parametrize("name", ["case8", "case9", "case11"])
def test_the_trajectory_commands_the_payload_as_the_allocations_own_step(fmu_dir, tmp_path, name):
    """Cases 8, 9 and 11 take the payload's command from the trajectory component
    (reference_mode 1): the run is, to the bit, the one in which the
    allocation follows its own shaped step to the same target from t = 0
    (the closed form of fmus/trajectories.py both ways), and the allocation's
    commanded position is the trajectory's output."""
    case = CASES[name]
    assert case.parameters["allocation"]["reference_mode"] == 1
    target = case.parameters["trajectory"]
    run_case(name, "--stop-time", "3", "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "trajectory")
    own = [f"allocation.{a}_ref={target.get(f'{a}_ref', 0.0)!r}" for a in "xyz"]
    own += ["allocation.reference_mode=0", "allocation.t_move=0", f"allocation.omega_ref={target['omega_ref']!r}"]
    run_case(name, "--stop-time", "3", "--no-plot", *[a for s in own for a in ("--set", s)], fmu_dir=fmu_dir,
             out=tmp_path / "internal")
    ours = csv_columns(tmp_path / "trajectory" / f"{name}.csv")
    own_run = csv_columns(tmp_path / "internal" / f"{name}.csv")
    assert float(np.max(ours["trajectory.vx_d"])) > 0.1  # the move is under way within the 3 s
    for column in own_run:
        if column.startswith(("plant.", "allocation.", "vehicle_")):
            assert np.array_equal(ours[column], own_run[column]), column
    for a in "xyz":
        assert np.array_equal(ours[f"allocation.{a}_l_ref"], ours[f"trajectory.{a}_d"]), a


@pytest.mark.parametrize("engine", ["libcosim", "ecos"])
def test_case8_in_another_engine_is_the_jacobi_run(fmu_dir, tmp_path, engine):
    """libcosim and ecos step every FMU from the outputs of the step before
    (Jacobi): through the case's SSP they give the fmpy master's Jacobi run."""
    import importlib.util

    if importlib.util.find_spec({"libcosim": "libcosimpy", "ecos": "ecospy"}[engine]) is None:
        pytest.skip(f"{engine} is not installed here (the engines extra)")
    run_case("case8", "--stop-time", "3", "--no-plot", "--algorithm", "jacobi", fmu_dir=fmu_dir, out=tmp_path / "jacobi")
    run_case("case8", "--stop-time", "3", "--no-plot", "--master", engine, fmu_dir=fmu_dir, out=tmp_path / engine)
    ref, other = csv_columns(tmp_path / "jacobi" / "case8.csv"), csv_columns(tmp_path / engine / "case8.csv")
    assert set(ref) == set(other) and len(ref["time"]) == 301
    for name, column in ref.items():
        # (libcosim records no Boolean at the start time: NaN in its first row)
        first = slice(1, None) if name.startswith("plant.cable_slack") else slice(None)
        assert np.max(np.abs(other[name][first] - column[first])) < 1e-9, name


def test_the_animation_shows_each_cable_where_the_run_has_it(coop_run, tmp_path):
    """A frame of the run's animation (cosim/coop_animate.py, which
    run.py --animate uses for a cooperative run): each cable from its quad to
    its attachment point as the CSV has them, dashed where it is slack, the
    payload through its attachment points; and a GIF of a few frames is written."""
    from cosim.animate import animate
    from cosim.coop_animate import CoopScene
    from cosim.results import read_csv

    name, out = coop_run
    columns, data = read_csv(out / f"{name}.csv")
    c = csv_columns(out / f"{name}.csv")
    n = sum(1 for column in columns if column.startswith("plant.x_Q_"))
    slack_rows = np.flatnonzero(c["plant.cable_slack_1"] > 0.5)
    k = int(slack_rows[0]) if len(slack_rows) else len(data) // 2
    scene = CoopScene(columns, data, name)
    try:
        scene.render(k)
        for view, h in zip(scene.views, "xy"):
            for i in range(n):
                slack = c[f"plant.cable_slack_{i + 1}"][k] > 0.5
                line = view["slack" if slack else "taut"][i]
                other = view["taut" if slack else "slack"][i]
                assert np.array_equal(np.asarray(line.get_xdata(), float),
                                      [c[f"plant.{h}_Q_{i + 1}"][k], c[f"plant.{h}_P_{i + 1}"][k]])
                assert np.array_equal(np.asarray(line.get_ydata(), float),
                                      [c[f"plant.z_Q_{i + 1}"][k], c[f"plant.z_P_{i + 1}"][k]])
                assert len(other.get_xdata()) == 0
            ring = np.asarray(view["payload"].get_xdata(), float)
            assert np.array_equal(ring, [c[f"plant.{h}_P_{i + 1}"][k] for i in list(range(n)) + [0]])
    finally:
        scene.close()
    path, _ = animate(columns, data[:21], tmp_path / "short.gif", name, fps=10.0)
    assert path.stat().st_size > 0


def test_a_sweep_over_case8_gives_the_runs_run_py_gives(fmu_dir, tmp_path):
    """``python cosim/sweep.py case8`` with the payload's true mass drawn (the allocation keeps assuming
    RotorTM's 0.104 kg), 2 runs of 1 s on one worker: a row per run, no error, each drawn mass in its
    range; each row's payload position error and slack count are those computed here (numpy) from the
    CSV of run.py run with that mass."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from cosim.sweeps.store import read_table

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "sweep"
    done = subprocess.run([sys.executable, str(root / "cosim" / "sweep.py"), "case8", "--runs", "2", "--stop-time",
                           "1", "--vary", "plant.m_l=uniform:0.09:0.12", "--workers", "1", "--fmus", str(fmu_dir),
                           "--out", str(out), "--no-progress", "--no-plot"],
                          capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(root)), cwd=root,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    header, rows = read_table(out / "runs.csv")
    assert len(rows) == 2
    col = {name: header.index(name) for name in header}
    masses = [float(row[col["plant.m_l"]]) for row in rows]
    assert all(0.09 <= m <= 0.12 for m in masses) and masses[0] != masses[1]
    for row, m_l in zip(rows, masses):
        assert row[col["error"]] == "" and row[col["all ok"]] == "true"
        run_case("case8", "--stop-time", "1", "--no-plot", "--set", f"plant.m_l={m_l!r}", fmu_dir=fmu_dir,
                 out=tmp_path / row[0])
        c = csv_columns(tmp_path / row[0] / "case8.csv")
        error = np.sqrt(sum((c[f"plant.{a}_l"] - c[f"allocation.{a}_l_ref"]) ** 2 for a in "xyz"))
        assert float(row[col["peak |p_Q - p_d|"]]) == float(np.max(error))
        slack = sum(int(np.sum(c[f"plant.cable_slack_{i}"] > 0.5)) for i in (1, 2))
        assert float(row[col["steps with a slack cable"]]) == slack


def test_case8_on_rotor_thrusts_meets_its_bounds_and_is_the_force_run(fmu_dir, tmp_path):
    """Case 8 with its plant driven by each quad's four rotor thrusts (``--plant coop2-rotors``: the
    vehicles' rotor outputs wired to CoopPlant2Rotors.fmu): the case's bounds, no rotor clipped, and the
    force-driven run to 1e-9 on every column both have (the thrusts are the controller's inverse of the
    mixer, which the plant applies again: only rounding between them)."""
    run_case("case8", "--no-plot", "--plant", "coop2-rotors", fmu_dir=fmu_dir, out=tmp_path / "rotors")
    run_case("case8", "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "forces")
    rotors, forces = csv_columns(tmp_path / "rotors" / "case8.csv"), csv_columns(tmp_path / "forces" / "case8.csv")
    assert_meets_case("case8", rotors)
    assert not np.any(rotors["plant.rotor_saturated_1"]) and not np.any(rotors["plant.rotor_saturated_2"])
    assert float(np.max(rotors["vehicle_1.f_4"])) > 0.9  # a rotor near its 1.06 N limit in the move
    common = set(rotors) & set(forces)
    assert {"plant.x_l", "plant.cable_tension_1", "vehicle_2.tau_y"} <= common
    for name in common:
        assert np.max(np.abs(rotors[name] - forces[name])) < 1e-9, name
