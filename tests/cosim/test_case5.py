"""Case 5 and the system in the wind: the wind FMU in the loop, swapped, set;
the plants' drag inputs and parameters through FMI."""
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosim.cases import get_case
from cosim.master import Master
from cosim.results import read_csv
from cosim.system import PLANAR_WIND
from helpers import DATA, build_test_fmu, columns_of, csv_columns, run_cli
from helpers import FMI2_ERROR, Instance

CASE5 = get_case("case5")


def _cli(fmu_dir, out, *args):
    return run_cli("case5", "--out", str(out), "--fmus", str(fmu_dir), "--no-plot", *args)


@pytest.mark.parametrize("estimator", ["cdkf", "ekf"])
def test_the_wind_fmus_give_the_same_numbers_as_the_pure_models(fmu_dir, estimator):
    """Plant with drag, the estimator, controller and the wind FMU through the
    master equal the in-process loop over the pure models (wind stepped last) to 1e-12."""
    result = Master(PLANAR_WIND.fmu_paths(fmu_dir, estimator), PLANAR_WIND.wiring(estimator=estimator),
                    PLANAR_WIND.order).run(10.0, CASE5.parameters)
    assert result.error is None
    from pure_models import run_planar_wind  # benchmarks/, on pytest's pythonpath

    columns, reference = run_planar_wind(10.0, CASE5.parameters, estimator)
    got = columns_of(result)
    for i, name in enumerate(columns):
        np.testing.assert_allclose(got[name], reference[:, i], rtol=0, atol=1e-12, err_msg=name)
    assert np.std(got["wind.wind_x"]) > 0.5  # there was turbulence


def test_case5_reruns_byte_for_byte_and_the_wind_seed_matters(fmu_dir, tmp_path):
    outs = []
    for folder, seed in (("a", 0), ("b", 0), ("c", 1)):
        done = _cli(fmu_dir, tmp_path / folder, "--stop-time", "3", "--set", f"wind.noise_seed={seed}")
        assert done.returncode == 0, done.stderr
        outs.append((tmp_path / folder / "case5.csv").read_bytes())
    assert outs[0] == outs[1] and outs[0] != outs[2]


def test_set_reaches_the_wind(fmu_dir, tmp_path):
    """--set wind.mean_speed=2 --set wind.turbulence_level=0: a steady 2 m/s headwind."""
    done = _cli(fmu_dir, tmp_path, "--stop-time", "1", "--set", "wind.mean_speed=2",
                "--set", "wind.turbulence_level=0")
    assert done.returncode == 0, done.stderr
    c = csv_columns(tmp_path / "case5.csv")
    np.testing.assert_allclose(c["wind.wind_x"], -2.0, rtol=0, atol=1e-15)
    assert np.all(c["wind.wind_z"] == 0.0)


@pytest.mark.parametrize("setting, words", [
    ("wind.mean_speed=-5", ["mean_speed", "-5"]),
    ("wind.sigma_u=-1", ["sigma_u", "-1"]),
    ("plant.cd_area_Q=-0.03", ["cd_area_Q", "-0.03"]),
    ("plant.cd_area_l=-1", ["cd_area_l", "-1"]),
    ("plant.rho_air=-1.2", ["rho_air", "-1.2"]),
])
def test_bad_air_parameters_stop_the_run_with_the_fmus_message(fmu_dir, tmp_path, setting, words):
    done = _cli(fmu_dir, tmp_path, "--set", setting)
    assert done.returncode == 1, done.stdout
    assert "Traceback" not in done.stderr and "initialization" in done.stderr
    for word in words:
        assert word in done.stderr


def test_another_wind_fmu_swapped_in(fmu_dir, tmp_path):
    """A user's wind FMU (one discrete gust) takes the wind's place; the
    quad is pushed back by it and recovers."""
    gust = build_test_fmu(DATA / "gust_wind" / "GustWind.py", tmp_path)
    done = _cli(fmu_dir, tmp_path / "out", "--swap", f"wind={gust}", "--stop-time", "8")
    assert done.returncode == 0, done.stderr
    c = csv_columns(tmp_path / "out" / "case5.csv")
    assert c["wind.wind_x"].min() == pytest.approx(-8.0, abs=1e-3)
    assert "GustWind.fmu" in done.stdout


def test_a_wind_fmu_without_the_ports_is_refused(fmu_dir, tmp_path):
    done = _cli(fmu_dir, tmp_path, "--swap", f"wind={fmu_dir / 'CableAngleCDKF.fmu'}")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    for port in ("wind.wind_x", "wind.wind_z"):
        assert port in done.stderr


@pytest.mark.parametrize("file, names", [("QuadPayloadPlant.fmu", ("wind_x", "wind_z")),
                                         ("QuadPayloadPlant3D.fmu", ("wind_x", "wind_y", "wind_z"))])
def test_a_non_finite_wind_input_gives_fmi2Error(fmu_dir, tmp_path, file, names):
    for name in names:
        plant = Instance(fmu_dir / file, tmp_path)
        plant.set(cd_area_Q=0.03)
        plant.slave.exitInitializationMode()
        plant.set(**{name: math.nan})
        with pytest.raises(FMICallException) as info:
            plant.slave.doStep(0.0, 0.01)
        plant.close()
        assert info.value.status == FMI2_ERROR
        assert any(name in m and "nan" in m for s, m in plant.messages if s == FMI2_ERROR), plant.messages


@pytest.mark.parametrize("file", ["QuadPayloadPlant.fmu", "QuadPayloadPlant3D.fmu"])
@pytest.mark.parametrize("name, value", [("cd_area_Q", -0.01), ("cd_area_l", -0.5), ("rho_air", -1.0)])
def test_negative_drag_areas_and_density_give_fmi2Error(fmu_dir, tmp_path, file, name, value):
    plant = Instance(fmu_dir / file, tmp_path)
    plant.set(**{name: value})
    with pytest.raises(FMICallException) as info:
        plant.slave.exitInitializationMode()
    plant.close()
    assert info.value.status == FMI2_ERROR
    errors = [m for s, m in plant.messages if s == FMI2_ERROR]
    assert any(f"{name} must be >= 0, got {value!r}" in m for m in errors), plant.messages


def test_no_drag_is_the_papers_plant_bit_for_bit(fmu_dir):
    """Case 2 in the windy system with the drag areas 0 (the default) and a
    wind blowing: every plant output equals case 2's in the plain system
    (case 2's controller and estimator: case 5's own are the EKF and the
    force estimate)."""
    case2 = get_case("case2").parameters
    plain = Master(PLANAR_WIND.fmu_paths(fmu_dir, "cdkf"), PLANAR_WIND.wiring(estimator="cdkf"), PLANAR_WIND.order)
    windy = plain.run(20.0, dict(CASE5.parameters, plant={}, controller={}, trajectory=case2["trajectory"]))
    from cosim.system import PLANAR
    base = Master(PLANAR.fmu_paths(fmu_dir), PLANAR.wiring(), PLANAR.order).run(20.0, case2)
    a, b = columns_of(windy), columns_of(base)
    assert np.std(a["wind.wind_x"]) > 0.5
    for name in b:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_the_3d_plant_in_the_wind_flies_the_planar_plants_motion(fmu_dir):
    """With the 3D plant (only the in-plane wind connected) case 5 gives the
    planar plant's numbers, as cases 1 and 2 do."""
    case = CASE5.parameters
    runs = [columns_of(Master(PLANAR_WIND.fmu_paths(fmu_dir, plant=plant), PLANAR_WIND.wiring(plant=plant),
                              PLANAR_WIND.order).run(10.0, case)) for plant in ("planar", "3d")]
    for name in ("plant.x_Q", "plant.z_Q", "plant.phi_l", "plant.theta", "estimator.phi_l_dot_hat", "wind.wind_x"):
        np.testing.assert_allclose(runs[1][name], runs[0][name], rtol=0, atol=1e-9, err_msg=name)


def test_libcosim_runs_the_windy_system_from_its_ssp(fmu_dir, tmp_path):
    """The wind is in the system's SSP like the other components: libcosim,
    which reads nothing but the SSP, steps case 5 as our master does in
    Jacobi order."""
    for out, extra in (("libcosim", ["--master", "libcosim"]), ("jacobi", ["--algorithm", "jacobi"])):
        done = _cli(fmu_dir, tmp_path / out, "--stop-time", "3", *extra)
        assert done.returncode == 0, done.stderr
    (ca, a), (cb, b) = (read_csv(tmp_path / out / "case5.csv") for out in ("libcosim", "jacobi"))
    assert "wind.wind_x" in ca
    A, B = dict(zip(ca, a.T)), dict(zip(cb, b.T))
    for name in ("plant.x_Q", "plant.phi_l", "plant.theta", "wind.wind_x", "wind.wind_z"):
        np.testing.assert_allclose(A[name], B[name], rtol=0, atol=1e-9, err_msg=name)
