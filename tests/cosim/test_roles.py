"""Roles as contracts (cosim/roles.py): a swapped FMU is checked against its
role before anything is instantiated; one that lacks a required port is
refused in one message naming it, one that lacks optional ports only runs and
says what is skipped; the metrics a run cannot compute print n/a; a missed
bound has its own exit status; docs/roles.md is its generator's output."""
import math
import re
import subprocess
import sys

import numpy as np
import pytest

import cosim
from cosim.cases import CASES, NotAvailable, evaluate
from quadpayload_util.errors import ConfigurationError
from cosim.results import format_metrics, read_csv
from cosim.roles import PAGE, page, role_ports
from cosim.system import PLANAR, SPATIAL
from helpers import DATA, RUN, build_test_fmu

ROLES = DATA / "roles"


@pytest.fixture(scope="session")
def role_fmus(tmp_path_factory):
    """The test-only FMUs of tests/data/roles, built once with plain pythonfmu."""
    out = tmp_path_factory.mktemp("roles")
    return {name: build_test_fmu(ROLES / f"{name}.py", out) for name in ("HoverPD", "NoThrust", "HoldOrigin")}


def _run(*args, env=None):
    return subprocess.run([*RUN, *map(str, args)], capture_output=True, text=True, env=env)


def test_the_roles_page_is_its_generator_output():
    assert PAGE.read_text() == page()
    done = subprocess.run([sys.executable, "-m", "cosim.roles", "--check"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_a_roles_required_ports_are_what_the_system_wires():
    """Every port the planar wiring connects to the controller is required, with
    our FMU's unit; theta_d is optional (read by a metric and a figure only);
    the commanded trajectory's inputs are optional (wired when present)."""
    ports = {p.name: p for p in role_ports(PLANAR, "controller")}
    wired_in = {t.split(".")[1] for s, t in PLANAR.connections if t.startswith("controller.")}
    wired_out = {s.split(".")[1] for s, t in PLANAR.connections if s.startswith("controller.")}
    assert {n for n, p in ports.items() if p.causality == "input"} == wired_in
    assert {n for n, p in ports.items() if p.causality == "output" and p.required} == wired_out == {"u1", "tau_y"}
    assert ports["u1"][:5] == ("u1", "output", "Real", "N", True)
    assert not ports["theta_d"].required and not ports["x_d"].required and ports["phi_l"].required
    # the EKF variant adds the thrust and the pitch to the estimator's role
    ekf = {p.name for p in role_ports(PLANAR, "estimator", estimator="ekf") if p.required}
    assert ekf == {"phi_l_meas", "u1", "theta", "phi_l_hat", "phi_l_dot_hat"}
    spatial = {p.name for p in role_ports(SPATIAL, "trajectory") if p.required}
    assert spatial == {"x_d", "vx_d", "ax_d", "y_d", "vy_d", "ay_d", "z_d", "vz_d", "az_d", "psi_d"}


def test_a_swap_missing_required_ports_is_refused_before_instantiation(role_fmus, fmu_dir, tmp_path, monkeypatch):
    marker = tmp_path / "instantiated"
    monkeypatch.setenv("ROLES_MARKER", str(marker))
    with pytest.raises(ConfigurationError) as refused:
        cosim.simulate("case1", swap={"controller": role_fmus["NoThrust"]}, fmus=fmu_dir, stop_time=0.1)
    message = str(refused.value)
    assert "NoThrust.fmu cannot be the controller of the planar system" in message
    assert "controller.u1 (output, Real, N): NoThrust.fmu has no variable 'u1'" in message
    assert "controller.omega_y (input, Real, rad/s): NoThrust.fmu has no variable 'omega_y'" in message
    assert "\n" not in message
    for master in ("fmpy", "ecos", "libcosim"):
        done = _run("case1", "--swap", f"controller={role_fmus['NoThrust']}", "--fmus", fmu_dir, "--no-plot",
                    "--master", master, "--out", tmp_path / master)
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and "controller.u1 (output, Real, N): NoThrust" in done.stderr, done.stderr
    assert not marker.exists()


def test_a_swap_missing_optional_ports_runs_and_says_what_is_skipped(role_fmus, fmu_dir, tmp_path):
    """The issue's controller from scratch (measurements in, u1 and tau_y out)
    flies case 1 through every engine, and the printout names what it lacks."""
    for master in ("fmpy", "ecos", "libcosim"):
        done = _run("case1", "--stop-time", "2", "--swap", f"controller={role_fmus['HoverPD']}", "--fmus", fmu_dir,
                    "--no-plot", "--master", master, "--out", tmp_path / master)
        assert done.returncode == 0, done.stderr
        note = [line for line in done.stderr.splitlines() if line.startswith("note: HoverPD.fmu")]
        assert len(note) == 1, done.stderr
        assert "lacks optional x_d, vx_d, ax_d, z_d, vz_d, az_d (inputs: the commanded trajectory" in note[0]
        assert "theta_d (output: case 5's tilt-limit metric" in note[0]
        columns, data = read_csv(tmp_path / master / "case1.csv")
        assert "controller.theta_d" not in columns and "trajectory.x_d" in columns
        x = data[:, columns.index("plant.x_Q")]
        assert data[-1, 0] == pytest.approx(2.0) and np.all(np.isfinite(x))
        assert np.max(np.abs(x)) < 1.0  # it hovers


def test_another_tools_trajectory_takes_the_trajectorys_place(role_fmus, fmu_dir, tmp_path):
    """Case 1's commanded trajectory is the origin at rest (start at 0, x_ref =
    z_ref = 0): a trajectory FMU that always commands it, with no start-position
    inputs, gives case 1's numbers exactly."""
    ours = _run("case1", "--stop-time", "2", "--fmus", fmu_dir, "--no-plot", "--out", tmp_path / "ours")
    theirs = _run("case1", "--stop-time", "2", "--swap", f"trajectory={role_fmus['HoldOrigin']}", "--fmus", fmu_dir,
                  "--no-plot", "--out", tmp_path / "theirs")
    assert ours.returncode == 0 and theirs.returncode == 0, theirs.stderr
    assert "note: HoldOrigin.fmu in trajectory's place lacks optional x_Q, z_Q (inputs:" in theirs.stderr
    a, b = read_csv(tmp_path / "ours" / "case1.csv"), read_csv(tmp_path / "theirs" / "case1.csv")
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[1], b[1])


def test_a_missed_bound_exits_3_and_the_api_says_so(role_fmus, fmu_dir, tmp_path):
    """The hover controller knows nothing of case 2's cruise: it stays at the
    start, |x_Q - 150 m| = 150 m, and the run ends with exit status 3."""
    done = _run("case2", "--swap", f"controller={role_fmus['HoverPD']}", "--fmus", fmu_dir, "--no-plot",
                "--out", tmp_path)
    assert done.returncode == 3, done.stderr
    assert "bound not met: " in done.stderr and "|x_Q - 150 m| at end" in done.stderr.splitlines()[-1]
    row = [line for line in done.stdout.splitlines() if line.startswith("|x_Q - 150 m| at end")][0]
    assert re.fullmatch(r"\|x_Q - 150 m\| at end +150 +m +<= 0.2 +NO", row.rstrip()), row
    sim = cosim.simulate("case2", swap={"controller": role_fmus["HoverPD"]}, fmus=fmu_dir)
    assert sim.bounds_met is False and sim.error is None
    assert cosim.simulate("case1", fmus=fmu_dir, master="python").bounds_met is True
    assert cosim.simulate("case4", fmus=fmu_dir, master="python", stop_time=2.0).bounds_met is None
    # a run stopped early is not the case: its slack steps miss the generic bound, and it exits 0
    early = _run("case4", "--stop-time", "2", "--fmus", fmu_dir, "--no-plot", "--out", tmp_path / "early")
    assert early.returncode == 0 and "steps with a slack cable" in early.stdout, early.stderr
    ours = _run("case1", "--fmus", fmu_dir, "--no-plot", "--out", tmp_path / "ours")
    assert ours.returncode == 0, ours.stderr


def test_a_metric_without_its_columns_is_na_with_the_reason():
    """Case 5's tilt metric reads controller.theta_d, an optional output: a run
    without it prints n/a and why, not a traceback; a bounded metric without
    its column is n/a and not met; an optional one is left out."""
    t = np.arange(0.0, 100.005, 0.01)
    columns = ["time", "plant.x_Q", "plant.z_Q", "plant.theta", "plant.vx_Q", "plant.phi_l", "plant.phi_l_dot",
               "estimator.phi_l_dot_hat", "controller.u1", "wind.wind_x", "wind.wind_z"]
    data = np.column_stack([t] + [np.zeros_like(t)] * (len(columns) - 1))
    rows = {m.label: (m, value, ok) for m, value, ok in evaluate(CASES["case5"].metrics, columns, data)}
    _, value, ok = rows["peak |theta_d| (tilt limit 30 deg)"]
    assert isinstance(value, NotAvailable) and math.isnan(value) and ok is None
    assert value.reason == "the run recorded no controller.theta_d"
    _, value, ok = rows["|x_Q - 150 m| at end"]
    assert value == 150.0 and ok is False
    assert "steps with a slack cable" not in rows  # optional
    text = format_metrics([(m.label, v, m.unit, m.bound_text, ok) for m, v, ok in rows.values()])
    line = [row for row in text.splitlines() if row.startswith("peak |theta_d|")][0]
    assert re.fullmatch(r"peak \|theta_d\| \(tilt limit 30 deg\) +n/a  deg +\(the run recorded no controller.theta_d\)",
                        line), line
    bounded = evaluate(CASES["case1"].metrics, ["time", "plant.z_Q"], np.zeros((3, 2)))
    peak_x = [(v, ok) for m, v, ok in bounded if m.label == "peak |x_Q|"][0]
    assert isinstance(peak_x[0], NotAvailable) and peak_x[1] is False


def test_setting_a_trajectory_parameter_on_the_controller_says_where_it_went(fmu_dir, tmp_path):
    done = _run("case2", "--set", "controller.vx_cruise=2", "--fmus", fmu_dir, "--no-plot", "--out", tmp_path)
    assert done.returncode == 2
    assert done.stderr == ("error: the commanded trajectory is the trajectory instance's: "
                           "--set trajectory.vx_cruise=... (not controller.vx_cruise)\n")
