"""The system model (cosim/system.py, cosim/cases.py) and how run.py uses it:
variants, the SSP's staleness check, and cases' metrics as data."""
import math
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cases import CASES, GENERIC_METRICS, Metric, evaluate
from cosim.ssp import read_connections, stale, write_ssp
from cosim.system import PLANAR, SPATIAL, SYSTEMS
from helpers import RUN

ROOT = Path(__file__).resolve().parents[2]


def test_every_case_names_a_system_whose_fmus_the_build_makes():
    from fmus import build

    built = {f"{identifier}.fmu" for identifier, _ in build.COMPONENTS.values()}
    for name, case in CASES.items():
        system = SYSTEMS[case.system]
        assert set(system.all_fmu_files()) <= built, name
        # every instance a case sets a parameter of is one of its system's
        assert set(case.parameters) <= set(system.fmus), name


def test_variants_replace_fmus_and_sources_and_nothing_else():
    truth = PLANAR.wiring(estimator="truth")
    changed = [(a, b) for a, b in zip(PLANAR.connections, truth) if a != b]
    assert changed == [(("estimator.phi_l_hat", "controller.phi_l"), ("plant.phi_l", "controller.phi_l")),
                       (("estimator.phi_l_dot_hat", "controller.phi_l_dot"),
                        ("plant.phi_l_dot", "controller.phi_l_dot"))]
    assert PLANAR.fmu_files(estimator="eso") == dict(PLANAR.fmus, estimator="CableAngleESO.fmu")
    assert PLANAR.fmu_files(plant="3d") == dict(PLANAR.fmus, plant="QuadPayloadPlant3D.fmu")
    assert PLANAR.wiring(estimator="eso", plant="3d") == list(PLANAR.connections)
    with pytest.raises(KeyError, match=r"^\"planar system: unknown estimator 'kalman'; choose one of cdkf, "):
        PLANAR.variant(estimator="kalman")
    with pytest.raises(KeyError, match=r"^\"spatial system: unknown plant 'planar'; choose one of 3d\""):
        SPATIAL.variant(plant="planar")


def _copy_build(fmu_dir, tmp_path):
    build = tmp_path / "build"
    shutil.copytree(fmu_dir, build / "fmus")
    shutil.copy2(fmu_dir.parent / PLANAR.ssp, build / PLANAR.ssp)
    return build


def _rewrite_ssp(path, connections, fmu_dir):
    fmus = PLANAR.fmu_paths(fmu_dir)
    write_ssp(path, fmus, connections, {"case1": CASES["case1"]})


def test_the_built_ssp_is_current_and_an_older_one_is_named(fmu_dir, tmp_path):
    assert stale(fmu_dir.parent / PLANAR.ssp, PLANAR) is None
    older = tmp_path / "older.ssp"
    _rewrite_ssp(older, [c for c in PLANAR.connections if c != ("plant.theta", "controller.theta")], fmu_dir)
    why = stale(older, PLANAR)
    assert why.startswith(f"{older} is older than the planar system in cosim/system.py: its wiring lacks "
                          "[('plant.theta', 'controller.theta')] and has nothing beyond it")
    assert read_connections(older)[0] != list(PLANAR.connections)


def test_run_py_refuses_a_stale_ssp_outside_the_default_build(fmu_dir, tmp_path):
    build = _copy_build(fmu_dir, tmp_path)
    swapped = [c for c in PLANAR.connections if c[0] != "plant.omega_y"] + [("plant.omega_y", "controller.omega_y")]
    _rewrite_ssp(build / PLANAR.ssp, swapped, fmu_dir)
    done = subprocess.run(RUN + ["case1", "--fmus", str(build / "fmus"), "--out", str(tmp_path / "out"),
                                 "--stop-time", "0.1", "--no-plot"], capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"error: {build / PLANAR.ssp} is older than the planar system")
    assert done.stderr.rstrip().endswith(f"run python build_fmus.py --out {build}")
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, message", [
    (["case1", "--estimator", "kalman"], "error: planar system: unknown estimator 'kalman'; choose one of "),
    (["case3", "--plant", "planar"], "error: spatial system: unknown plant 'planar'; choose one of 3d"),
    (["case99"], "error: unknown case 'case99'; known cases: case1, "),
])
def test_run_py_names_an_unknown_variant_or_case(argv, message, tmp_path):
    done = subprocess.run(RUN + argv + ["--out", str(tmp_path), "--no-plot"], capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.startswith(message), done.stderr


def test_metrics_are_data_computed_from_the_columns():
    """A synthetic run whose metrics are known by construction."""
    t = np.arange(0.0, 30.005, 0.01)
    phi = math.radians(1.0) * np.sign(np.sin(7.0 * t) + 1e-12)  # |phi| = 1 deg throughout
    columns = ["time", "plant.x_Q", "plant.z_Q", "plant.theta", "plant.phi_l", "plant.phi_l_dot",
               "estimator.phi_l_dot_hat", "plant.cable_slack", "trajectory.x_d"]
    data = np.column_stack([t, 0.5 * np.sin(t), np.full_like(t, -0.1), np.full_like(t, math.radians(40.0)),
                            phi, np.zeros_like(t), np.full_like(t, 0.3), (t > 29.0).astype(float), np.zeros_like(t)])
    rows = {m.label: (value, ok) for m, value, ok in evaluate(CASES["case1"].metrics, columns, data)}
    assert rows["peak |x_Q|"][0] == pytest.approx(np.max(np.abs(0.5 * np.sin(t))), rel=0, abs=1e-15)
    assert rows["|x_Q| at end"] == (pytest.approx(abs(0.5 * math.sin(t[-1])), rel=1e-15), False)  # bound 0.1
    assert rows["peak |theta|"] == (pytest.approx(40.0), False)            # bound 30 deg
    assert rows["RMS swing, last 10 s"] == (pytest.approx(1.0, rel=1e-12), True)
    assert rows["RMS swing-rate estimation error"] == (pytest.approx(0.3), False)  # bound 0.25
    assert rows["steps with a slack cable"] == (100.0, False)
    # a run without a column fails a required metric and drops an optional one
    keep = [i for i, c in enumerate(columns) if c not in ("plant.z_Q", "plant.cable_slack")]
    rows = {m.label: (value, ok) for m, value, ok in
            evaluate(CASES["case1"].metrics, [columns[i] for i in keep], data[:, keep])}
    assert math.isnan(rows["peak |z_Q|"][0]) and rows["peak |z_Q|"][1] is False
    assert "steps with a slack cable" not in rows
    assert [m.label for m in GENERIC_METRICS][0] == "peak |p_Q - p_d|"


def test_a_metric_bound_holds_on_either_side():
    at_most, at_least = Metric("a", "", lambda r: 0.0, 1.0), Metric("b", "", lambda r: 0.0, 1.0, op=">=")
    assert (at_most.holds(1.0), at_most.holds(1.0 + 1e-12)) == (True, False)
    assert (at_least.holds(1.0), at_least.holds(1.0 - 1e-12)) == (True, False)
    assert Metric("c", "", lambda r: 0.0).holds(5.0) is None
    with pytest.raises(ValueError, match=r"^metric 'd': op must be '<=' or '>=', got '<'$"):
        Metric("d", "", lambda r: 0.0, 1.0, op="<").holds(0.5)
