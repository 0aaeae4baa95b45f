"""Values outside a model's range (Integer's 32 bits, the plants' declared
ranges, a state that diverges), the title of a run with --set, and the
temporary folder ecos leaves behind."""
import math
import os
import subprocess

import numpy as np
import pytest
from fmpy import read_model_description

from fmus.cable import INITIAL_RANGES, LENGTH_RANGE, TENSION_LIMIT, check_validity
from fmus.checks import ModelInputError
from helpers import RUN


def run(fmu_dir, tmp_path, *args, env=None):
    return subprocess.run([*RUN, "case1", "--stop-time", "0.1", "--no-plot", "--fmus", str(fmu_dir), "--out",
                           str(tmp_path), *args], capture_output=True, text=True, env=env)


@pytest.mark.parametrize("value, words", [
    ("4294967296", "an FMI Integer is 32-bit, from -2147483648 to 2147483647"),
    ("2147483648", "an FMI Integer is 32-bit, from -2147483648 to 2147483647"),
    ("-1", "outside its declared range, [0, 2147483647]"),
])
@pytest.mark.parametrize("master", ["fmpy", "libcosim"])
def test_an_integer_outside_its_range_is_refused_as_given(fmu_dir, tmp_path, value, words, master):
    """It used to wrap: 4294967296 ran seed 0, 2147483648 was reported as -2147483648."""
    done = run(fmu_dir, tmp_path, "--set", f"plant.noise_seed={value}", "--master", master)
    assert done.returncode == 2, done.stderr
    assert f"plant.noise_seed = {value}: {words}" in done.stderr
    assert not (tmp_path / "case1.csv").exists()


def test_the_largest_32_bit_seed_runs(fmu_dir, tmp_path):
    done = run(fmu_dir, tmp_path, "--set", "plant.noise_seed=2147483647")
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("setting, name, value, unit, valid", [
    ("plant.l=1e-12", "l", 1e-12, "m", LENGTH_RANGE),
    ("plant.l=100.5", "l", 100.5, "m", LENGTH_RANGE),
    ("plant.phi_l_0=1e10", "phi_l_0", 1e10, "rad", INITIAL_RANGES["rad"]),
    ("plant.x_Q_0=-1500", "x_Q_0", -1500.0, "m", INITIAL_RANGES["m"]),
])
def test_a_physical_value_outside_its_range_is_refused_at_initialization(fmu_dir, tmp_path, setting, name, value,
                                                                         unit, valid):
    done = run(fmu_dir, tmp_path, "--set", setting)
    assert done.returncode == 1, done.stderr
    assert (f"plant failed during initialization: invalid parameter or initial value: {name} = {value!r} {unit} is "
            f"outside the range the model is valid in, [{valid[0]!r}, {valid[1]!r}] {unit}") in done.stderr


def test_the_ranges_are_in_the_modeldescription(fmu_dir):
    for fmu in ("QuadPayloadPlant.fmu", "QuadPayloadPlant3D.fmu"):
        variables = {v.name: v for v in read_model_description(str(fmu_dir / fmu)).modelVariables}
        assert (float(variables["l"].min), float(variables["l"].max)) == LENGTH_RANGE
        assert (float(variables["phi_l_0"].min), float(variables["phi_l_0"].max)) == (-2 * math.pi, 2 * math.pi)
        # every declared range holds its default
        for v in variables.values():
            if v.max is not None and v.type == "Real":
                assert float(v.min) <= float(v.start) <= float(v.max), v.name


def test_a_state_that_diverges_stops_the_run_with_a_message(fmu_dir, tmp_path):
    """A 100 m cable swinging at 100 rad/s: a tension of some 3e5 N, 70 times
    the 1000 payload weights the model is checked for, refused at t = 0."""
    done = run(fmu_dir, tmp_path, "--set", "plant.l=100", "--set", "plant.phi_l_dot_0=100")
    assert done.returncode == 1, done.stderr
    assert (f"plant failed during initialization: invalid parameter or initial value: t = 0 s: cable tension "
            f"333338 N is more than {TENSION_LIMIT:g} times the payload's weight (4.905 N): the run has diverged"
            in done.stderr)
    assert (tmp_path / "case1.csv").read_text().count("\n") == 1  # the header: no step was completed


def test_a_run_that_flies_away_stops_10_km_out(fmu_dir, tmp_path):
    """An absurd position gain with no thrust limit (the rigid rod: a cable
    would chatter first): the quad leaves, and the run stops when it is more
    than 10 km from the origin, with every row before that finite."""
    done = run(fmu_dir, tmp_path, "--set", "controller.kp_x=1e12", "--set", "controller.u1_max=1e300", "--set",
               "plant.cable_model=0")
    assert done.returncode == 1, done.stderr
    assert "m from the origin, beyond the 10000 m the model is valid for: the run has diverged" in done.stderr
    data = np.loadtxt(tmp_path / "case1.csv", delimiter=",", skiprows=1, ndmin=2)
    columns = (tmp_path / "case1.csv").read_text().splitlines()[0].split(",")
    assert 1 < len(data) < 11 and np.isfinite(data).all()
    x, z = data[:, columns.index("plant.x_Q")], data[:, columns.index("plant.z_Q")]
    assert np.hypot(x, z).max() <= 10_000.0


def test_check_validity_bounds_the_distance_and_the_tension():
    check_validity(1.0, (9999.0, 0.0), 4904.0, 0.5, 9.81)
    with pytest.raises(ModelInputError, match=r"the quad is 10000\.5 m from the origin, beyond the 10000 m"):
        check_validity(1.0, (8000.0, 0.0, 6000.8), 0.0, 0.5, 9.81)
    with pytest.raises(ModelInputError, match="more than 1000 times the payload's weight"):
        check_validity(1.0, (0.0, 0.0), 1000 * 0.5 * 9.81 + 1e-6, 0.5, 9.81)
    check_validity(1.0, (0.0, 0.0), 1e9, 0.0, 9.81)  # no payload, no tension to bound


def test_the_title_says_what_was_run(fmu_dir, tmp_path):
    done = run(fmu_dir, tmp_path, "--set", "plant.phi_l_0=0.1")
    assert done.returncode == 0, done.stderr
    title = done.stdout.splitlines()[0]
    assert title.startswith("Case 1: ") and "; run with plant.phi_l_0=0.1 [" in title


def test_ecos_leaves_no_temporary_folder(fmu_dir, tmp_path):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    done = run(fmu_dir, tmp_path / "out", "--master", "ecos", env=dict(os.environ, TMPDIR=str(scratch)))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "case1.csv").exists()
    assert list(scratch.iterdir()) == []


@pytest.mark.parametrize("case, setting, who, name, value, unit, valid", [
    ("case1", "estimator.l=1e-12", "estimator", "l", 1e-12, "m", LENGTH_RANGE),
    ("case1", "estimator.g=1000", "estimator", "g", 1000.0, "m/s2", (0.1, 100.0)),
    ("case5", "wind.mean_speed=500", "wind", "mean_speed", 500.0, "m/s", (0.0, 100.0)),
    ("case1", "controller.m_Q=5000", "controller", "m_Q", 5000.0, "kg", (0.01, 1000.0)),
    ("case3", "controller.I_xx=1e-9", "controller", "I_xx", 1e-9, "kg.m2", (1e-6, 1000.0)),
])
def test_other_components_refuse_values_outside_their_range(fmu_dir, tmp_path, case, setting, who, name, value,
                                                            unit, valid):
    done = subprocess.run([*RUN, case, "--stop-time", "0.1", "--no-plot", "--fmus", str(fmu_dir), "--out",
                           str(tmp_path), "--set", setting], capture_output=True, text=True)
    assert done.returncode == 1, done.stderr
    assert f"{who} failed during initialization" in done.stderr
    assert (f"{name} = {value!r} {unit} is outside the range the model is valid in, [{valid[0]!r}, {valid[1]!r}] "
            f"{unit}") in done.stderr
