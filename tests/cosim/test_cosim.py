"""The built FMUs through the real master: the paper's cases, reproducibility,
the FMU/in-process equivalence, and what happens with bad input."""
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.cases import get_case
from pure_models import COLUMNS, run_inprocess
from cosim.master import ConfigurationError, Master
from cosim.results import read_csv
from cosim.system import PLANAR
from helpers import (DATA, build_test_fmu, columns_of, csv_columns, run_case, run_cli, assert_lines, assert_meets_case,
                     assert_png_of, bad_value_pattern)

ROOT = Path(__file__).resolve().parents[2]
@pytest.fixture(scope="module")
def case_runs(fmu_dir, tmp_path_factory):
    """Both cases run once by the command line, as a user would."""
    out = tmp_path_factory.mktemp("results")
    runs = {}
    for case in ("case1", "case2"):
        run_case(case, "--no-plot", fmu_dir=fmu_dir, out=out)
        runs[case] = csv_columns(out / f"{case}.csv")
    return runs


def test_case1_meets_the_papers_goal(case_runs):
    """Swing decays and the quad returns home, with the CDKF in the loop."""
    c = case_runs["case1"]
    t = c["time"]
    assert t[-1] == pytest.approx(30.0) and np.allclose(np.diff(t), 0.01)
    assert_meets_case("case1", c)
    assert not np.any(c["plant.cable_slack"])


def test_case2_cruises_and_comes_to_rest_at_150_m(case_runs):
    c = case_runs["case2"]
    t = c["time"]
    assert t[-1] == pytest.approx(100.0)
    assert_meets_case("case2", c)
    # the shaped command never passes the hover point
    assert np.max(c["trajectory.x_d"]) <= 150.0 + 1e-9


def test_csv_has_every_output_of_every_fmu(case_runs, fmu_paths):
    from fmpy import read_model_description

    expected = {"time"}
    for name, path in fmu_paths.items():
        md = read_model_description(str(path))
        expected |= {f"{name}.{v.name}" for v in md.modelVariables if v.causality == "output"}
    assert set(case_runs["case1"]) == expected


@pytest.mark.parametrize("estimator,settings", [("cdkf", {}), ("truth", {}), ("ekf", {}),
                                                ("ekf", {"estimator": {"q_kappa": 1e-4}})])
def test_fmus_give_the_same_numbers_as_the_pure_models(fmu_dir, estimator, settings):
    """The FMI layer adds nothing: same numbers as a plain loop over the model classes."""
    case = get_case("case1")
    parameters = dict(case.parameters, **settings)
    master = Master(PLANAR.fmu_paths(fmu_dir, estimator=estimator), PLANAR.wiring(estimator=estimator), PLANAR.order)
    result = master.run(10.0, parameters)
    assert result.error is None
    reference = run_inprocess(10.0, parameters, estimator=estimator)
    got = columns_of(result)
    for i, name in enumerate(COLUMNS):
        np.testing.assert_allclose(got[name], reference[:, i], rtol=0, atol=1e-12, err_msg=name)


def test_same_seed_same_bytes_other_seed_other_numbers(fmu_dir, tmp_path):
    outs = []
    for folder, seed in (("a", 3), ("b", 3), ("c", 4)):
        done = run_cli("case1", "--out", str(tmp_path / folder), "--fmus", str(fmu_dir), "--no-plot",
                       "--stop-time", "3", "--set", f"plant.noise_seed={seed}")
        assert done.returncode == 0, done.stderr
        outs.append((tmp_path / folder / "case1.csv").read_bytes())
    assert outs[0] == outs[1]
    assert outs[0] != outs[2]


def test_set_overrides_a_parameter(fmu_dir, tmp_path):
    done = run_cli("case1", "--out", str(tmp_path), "--fmus", str(fmu_dir), "--no-plot",
                   "--stop-time", "2", "--set", "plant.phi_l_0=0.1", "--set", "plant.phi_l_noise_std=0")
    assert done.returncode == 0, done.stderr
    c = csv_columns(tmp_path / "case1.csv")
    assert c["plant.phi_l"][0] == 0.1
    np.testing.assert_array_equal(c["plant.phi_l_meas"], c["plant.phi_l"])


def test_truth_run_writes_its_own_csv_and_the_figure_overlays_both(fmu_dir, tmp_path):
    for extra in ([], ["--estimator", "truth"]):
        done = run_cli("case1", "--out", str(tmp_path), "--fmus", str(fmu_dir), "--stop-time", "2", *extra)
        assert done.returncode == 0, done.stderr
    assert (tmp_path / "case1.csv").exists() and (tmp_path / "case1_truth.csv").exists()
    columns, data = read_csv(tmp_path / "case1_truth.csv")
    assert "estimator.phi_l_dot_hat" in columns  # the estimator still runs beside the truth
    assert_png_of(tmp_path / "case1.png", check_case_figure(
        {"A": read_csv(tmp_path / "case1.csv"), "B": read_csv(tmp_path / "case1_truth.csv")}))


def check_case_figure(runs):
    """The paper's panels drawn from ``runs`` (label -> CSV) show, for every
    run, the named columns (angles in degrees), labelled; the first run
    also the commands and the noisy measurement.  Returns the figure."""
    from matplotlib import pyplot

    from cosim.plots import case_figure

    fig = case_figure("the title", runs)
    pyplot.close(fig)
    deg = 180.0 / math.pi
    panels = [[] for _ in range(8)]
    for i, (label, (columns, data)) in enumerate(runs.items()):
        c = {name: data[:, j] for j, name in enumerate(columns)}
        t, tag = c["time"], f" ({label})"
        if i == 0:
            panels[0].append(("commanded x_d", t, c["trajectory.x_d"]))
            panels[1].append(("commanded z_d", t, c["trajectory.z_d"]))
            panels[2].append(("measured (noisy)", t, deg * c["plant.phi_l_meas"]))
        panels[0].append(("x_Q" + tag, t, c["plant.x_Q"]))
        panels[1].append(("z_Q" + tag, t, c["plant.z_Q"]))
        panels[2].append(("phi_l" + tag, t, deg * c["plant.phi_l"]))
        panels[3] += [("theta" + tag, t, deg * c["plant.theta"]), ("theta_d" + tag, t, deg * c["controller.theta_d"])]
        # rates in rad/s, the unit of the swing-rate metric
        panels[4] += [("CDKF estimate" + tag, t, c["estimator.phi_l_dot_hat"]), ("actual" + tag, t, c["plant.phi_l_dot"])]
        error = c["estimator.phi_l_dot_hat"] - c["plant.phi_l_dot"]
        panels[5].append((f"CDKF - actual{tag}: RMS {math.sqrt(np.mean(error ** 2)):.3f} rad/s", t, error))
        panels[6].append(("x_Q - x_d" + tag, t, c["plant.x_Q"] - c["trajectory.x_d"]))
        panels[7].append(("vx_Q" + tag, t, c["plant.vx_Q"]))
        if i == 0:
            panels[7].append(("commanded vx_d", t, c["trajectory.vx_d"]))
    ylabels = ["x_Q (m)", "z_Q (m)", "swing angle phi_l (deg)", "pitch theta (deg)", "swing rate (rad/s)",
               "rate error (rad/s)", "x_Q - x_d (m)", "vx_Q (m/s)"]
    figures = ["Fig. 2 / 7", "Fig. 3 / 8", "Fig. 4 / 9", "Fig. 5 / 10", "Fig. 6 / 11", "estimation error",
               "tracking error", "speed"]
    assert len(fig.axes) == 8
    for ax, expected, ylabel, paper in zip(fig.axes, panels, ylabels, figures):
        assert_lines(ax, expected)
        assert ax.get_ylabel() == ylabel and paper in ax.get_title(loc="left")
        assert [text.get_text() for text in ax.get_legend().get_texts()] == [e[0] for e in expected]
    assert fig.axes[-1].get_xlabel() == "time (s)" and [text.get_text() for text in fig.texts] == ["the title"]
    return fig


@pytest.mark.parametrize("args, words", [
    (["case99"], ["unknown case", "case1", "case2"]),
    (["case1", "--set", "plantx.m_l=1"], ["plantx"]),
    (["case1", "--set", "plant.mass=1"], ["plant.mass", "no such variable"]),
    # the spatial EKF's prior has the planar filters' names since issue 19; the old ones are no variables
    (["case3", "--estimator", "ekf", "--set", "estimator.P_angle_0=0.5"], ["estimator.P_angle_0", "no such variable"]),
    (["case1", "--set", "plant.x_Q=1"], ["plant.x_Q", "output"]),
    (["case1", "--set", "plant.m_l=heavy"], ["plant.m_l=heavy", "not a number"]),
])
def test_configuration_errors_name_what_is_wrong(fmu_dir, tmp_path, args, words):
    done = run_cli(*args, "--out", str(tmp_path), "--fmus", str(fmu_dir), "--no-plot")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    for word in words:
        assert word in done.stderr


@pytest.mark.parametrize("setting", [
    "plant.m_Q=-1", "plant.m_l=-0.5", "plant.l=0", "plant.g=nan", "plant.I_yy=0", "plant.phi_l_0=inf",
    "plant.phi_l_noise_std=-0.1", "estimator.r_v=0", "estimator.q_w=-1", "controller.kp_x=-1",
    "controller.theta_max=2",
])
def test_bad_parameters_stop_the_run_with_the_fmus_message(fmu_dir, tmp_path, setting):
    """The message names the failing instance, the parameter (as a whole
    word: "l" is not found in "m_l") and the value the FMU received."""
    target, text = setting.split("=")
    instance, name = target.split(".")
    done = run_cli("case1", "--out", str(tmp_path), "--fmus", str(fmu_dir), "--no-plot", "--set", setting)
    assert done.returncode == 1, done.stdout
    assert "Traceback" not in done.stderr
    assert re.search(rf"(?<![\w.]){instance}\b.*\binitialization\b", done.stderr), done.stderr
    assert re.search(bad_value_pattern(name, float(text), anchored=False), done.stderr), done.stderr
    columns, data = read_csv(tmp_path / "case1.csv")  # written, with no step completed
    assert columns[0] == "time" and data.shape == (0, len(columns))


def test_a_nan_input_stops_the_run_and_keeps_every_good_step(fmu_paths, tmp_path):
    """A component that emits NaN at t = 1 s: the plant refuses the input, the
    master stops and still returns every communication point before it."""
    broken = build_test_fmu(DATA / "nan_controller" / "NaNController.py", tmp_path)
    fmus = dict(fmu_paths, controller=broken)
    result = Master(fmus, PLANAR.wiring(), PLANAR.order).run(5.0, get_case("case1").parameters)
    assert result.error is not None
    assert re.search(r"(?<![\w.])plant\b", result.error), result.error
    assert re.search(bad_value_pattern("input u1", math.nan, anchored=False), result.error), result.error
    assert result.data[-1, 0] == pytest.approx(1.0)
    assert np.all(np.isfinite(result.data[:, result.columns.index("plant.x_Q")]))


def test_cli_writes_the_csv_up_to_the_failure(fmu_dir, tmp_path):
    """Same through run.py: exit 1, the message, no traceback, the partial CSV."""
    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_dir, fmus)
    shutil.copy(fmu_dir.parent / "QuadPayload.ssp", tmp_path)  # the wiring
    broken = build_test_fmu(DATA / "nan_controller" / "NaNController.py", tmp_path)
    shutil.copy(broken, fmus / "PayloadController.fmu")
    done = run_cli("case1", "--out", str(tmp_path / "out"), "--fmus", str(fmus), "--no-plot")
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert re.search(bad_value_pattern("input u1", math.nan, anchored=False), done.stderr), done.stderr
    _, data = read_csv(tmp_path / "out" / "case1.csv")
    assert data[-1, 0] == pytest.approx(1.0) and len(data) == 101


def test_each_fmu_runs_its_own_code_beside_a_foreign_python_fmu(fmu_paths, tmp_path):
    """A foreign pythonfmu FMU with modules named model, dynamics and utils,
    loaded first in the same process, changes nothing in ours, nor ours in it."""
    project = DATA / "foreign_fmu"
    foreign = build_test_fmu(project / "Foreign.py", tmp_path, *(project / f"{m}.py" for m in ("model", "dynamics", "utils")))
    fmus = {"foreign": foreign, **fmu_paths}
    master = Master(fmus, PLANAR.wiring(), ["foreign", *PLANAR.order])
    case = get_case("case1")
    result = master.run(5.0, case.parameters)
    assert result.error is None
    got = columns_of(result)
    reference = run_inprocess(5.0, case.parameters)
    for i, name in enumerate(COLUMNS):
        np.testing.assert_allclose(got[name], reference[:, i], rtol=0, atol=1e-12, err_msg=name)
    assert np.all(got["foreign.mark"] == 42.0) and np.all(got["foreign.rate"] == 7.0)
    assert got["foreign.y"][-1] == pytest.approx(-1.0 + 7.0 * 5.0)


def test_a_copy_of_the_fmu_alone_runs_in_a_fresh_process_outside_the_repo(fmu_paths, tmp_path):
    """Everything the FMU needs is in the .fmu: run it from a bare folder, in
    an isolated interpreter (-I: no PYTHONPATH, no current folder on sys.path)."""
    for path in fmu_paths.values():
        shutil.copy(path, tmp_path)
    script = tmp_path / "check.py"
    # The project may be pip-installed (CI installs it editable), so the
    # repository's packages are blocked outright rather than merely absent.
    script.write_text(
        "import importlib.abc, sys\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('fmus', 'cosim', 'build_fmus'):\n"
        "            raise ImportError(f'{name}: the FMU must not need the repository')\n"
        "sys.meta_path.insert(0, Block())\n"
        "from fmpy import simulate_fmu\n"
        "r = simulate_fmu('QuadPayloadPlant.fmu', stop_time=1.0, output_interval=0.01,\n"
        "                 start_values={'phi_l_0': 0.2, 'phi_l_noise_std': 0.0})\n"
        "print(len(r), r['phi_l'][0], r['phi_l'][-1], r['cable_tension'][-1])\n"
        "for f in ('CableAngleCDKF.fmu', 'PayloadController.fmu'):\n"
        "    r2 = simulate_fmu(f, stop_time=0.1, output_interval=0.01)\n"
        "    print(f, len(r2))\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-I", str(script)], cwd=tmp_path, capture_output=True,
                          text=True, env=env)
    assert done.returncode == 0, done.stderr
    first = done.stdout.split("\n")[0].split()
    assert int(first[0]) == 101 and float(first[1]) == 0.2
    assert abs(float(first[2])) < 0.2 and float(first[3]) > 0  # a swinging, taut pendulum


def test_master_refuses_a_wrong_connection_before_running(fmu_paths):
    wrong = PLANAR.wiring() + [("plant.u1", "controller.x_Q"), ("plant.nothing", "estimator.phi_l_meas")]
    with pytest.raises(ConfigurationError) as info:
        Master(fmu_paths, wrong, PLANAR.order)
    text = str(info.value)
    assert "plant.u1: causality is input, expected output" in text
    assert "plant.nothing" in text and "connected twice" in text


def test_record_keeps_a_chosen_subset(fmu_dir, tmp_path):
    """--record writes only the named outputs, with the full run's values."""
    full = run_cli("case1", "--out", str(tmp_path / "full"), "--fmus", str(fmu_dir), "--no-plot", "--stop-time", "2")
    part = run_cli("case1", "--out", str(tmp_path / "part"), "--fmus", str(fmu_dir), "--no-plot", "--stop-time", "2",
                   "--record", "plant.x_Q,plant.phi_l")
    assert full.returncode == 0 and part.returncode == 0, part.stderr
    columns, data = read_csv(tmp_path / "part" / "case1.csv")
    full_columns, full_data = read_csv(tmp_path / "full" / "case1.csv")
    assert columns == ["time", "plant.x_Q", "plant.phi_l"]
    for i, name in enumerate(columns):
        np.testing.assert_array_equal(data[:, i], full_data[:, full_columns.index(name)])
    refused = run_cli("case1", "--out", str(tmp_path / "x"), "--fmus", str(fmu_dir), "--record", "plant.x_Q")
    assert refused.returncode == 2 and "--no-plot" in refused.stderr
    unknown = run_cli("case1", "--out", str(tmp_path / "y"), "--fmus", str(fmu_dir), "--no-plot",
                      "--record", "plant.nothing")
    assert unknown.returncode == 2 and "plant.nothing" in unknown.stderr
