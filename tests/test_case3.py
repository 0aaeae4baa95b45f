"""Case 3 (issue 4) through the built FMUs and the real master."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.cases import CASES
from cosim.master import Master
from cosim.results import read_csv
from cosim.system import SPATIAL
from fmus.plant3d.model import STATE_NAMES
from cosim.inprocess import run_spatial_arrays as run_case3_inprocess

ROOT = Path(__file__).resolve().parent.parent
#: the 3D plant FMU's names for the model's rate states
FMU_NAME = {"x_Q_dot": "vx_Q", "y_Q_dot": "vy_Q", "z_Q_dot": "vz_Q"}


@pytest.fixture(scope="module")
def case3_runs(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("case3")
    runs = {}
    for estimator, suffix in (("cdkf", ""), ("truth", "_truth")):
        done = subprocess.run([sys.executable, str(ROOT / "cosim" / "run.py"), "case3", "--estimator", estimator,
                               "--fmus", str(fmu_dir), "--out", str(out)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        columns, data = read_csv(out / f"case3{suffix}.csv")
        runs[estimator] = {name: data[:, i] for i, name in enumerate(columns)}
    runs["out"] = out
    return runs


@pytest.mark.parametrize("estimator", ["cdkf", "truth"])
def test_case3_damps_both_swings_and_holds_position(case3_runs, estimator):
    c = case3_runs[estimator]
    t = c["time"]
    last = t >= 20.0
    assert t[-1] == pytest.approx(30.0)
    for angle in ("plant.phi_l", "plant.theta_l"):
        assert math.degrees(math.sqrt(np.mean(c[angle][last] ** 2))) <= 2.0
    assert np.max(np.abs(c["plant.x_Q"])) <= 1.0 and np.max(np.abs(c["plant.y_Q"])) <= 1.0
    assert not np.any(c["plant.cable_slack"])
    assert c["plant.theta_l"][0] == pytest.approx(math.radians(20)) and c["plant.phi_l"][0] == pytest.approx(
        math.radians(30))


def test_case3_figures(case3_runs):
    for name in ("case3.png", "case3_path.png"):
        assert (case3_runs["out"] / name).stat().st_size > 20_000


def test_case3_fmus_give_the_pure_models_numbers(fmu_dir):
    """The four FMUs through the master equal the plain in-process loop."""
    fmus = SPATIAL.fmu_paths(fmu_dir)
    result = Master(fmus, SPATIAL.wiring(), SPATIAL.order).run(
        10.0, CASES["case3"].parameters)
    assert result.error is None
    time, states, _, estimates, _ = run_case3_inprocess(stop_time=10.0)
    np.testing.assert_allclose(result.column("time"), time, rtol=0, atol=1e-12)
    for i, name in enumerate(STATE_NAMES):
        np.testing.assert_allclose(result.column(f"plant.{FMU_NAME.get(name, name)}"), states[:, i],
                                   rtol=0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(result.column("estimator_lat.phi_l_dot_hat"), estimates[:, 3], rtol=0, atol=1e-12)
