"""Commands and calls that ended in a traceback, a hang or silent garbage:
the python master's memory check, the animation's frame count, options that
do nothing or are unknown, the API's argument types, values inside the
declared ranges that the plant cannot integrate, the generic metrics of a
payload that falls, a non-finite value blamed on the component that made
it, a truncated archive, and a Ctrl-C while a run's metrics print."""
import math
import os
import signal
import subprocess
import zipfile

import numpy as np
import pytest

import cosim
from cosim.animate import MAX_FRAMES
from cosim.cases import GENERIC_POSITION_BOUND
from quadpayload_util.errors import ConfigurationError
from cosim.validate import available_memory
from helpers import CHECKOUT_ENV, RUN


def run(fmu_dir, tmp_path, *args, timeout=300):
    return subprocess.run([*RUN, *map(str, args), "--fmus", str(fmu_dir), "--out", str(tmp_path)],
                          capture_output=True, text=True, env=CHECKOUT_ENV, timeout=timeout)


def one_error_line(done):
    """The command's stderr is one ``error:`` line, without a traceback."""
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    errors = [line for line in done.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1, done.stderr[-3000:]
    return errors[0]


# -- refused before the run ------------------------------------------------------------

def test_the_python_master_checks_the_memory_before_allocating(fmu_dir, tmp_path):
    """10^11 communication points: the size in the message, exit 2, nothing run."""
    stop = 1e9
    rows = int(round(stop / 0.01)) + 1
    assert available_memory() is None or 8 * rows * 2 > available_memory()  # more than there is, whatever the machine
    done = run(fmu_dir, tmp_path, "case1", "--master", "python", "--stop-time", stop, "--no-plot", timeout=120)
    assert done.returncode == 2, done.stderr[-3000:]
    assert f"the results of {rows} communication points x" in one_error_line(done)
    assert "GiB of memory" in done.stderr and "shorten --stop-time" in done.stderr
    with pytest.raises(ConfigurationError, match=f"the results of {rows} communication points"):
        cosim.simulate("case1", master="python", stop_time=stop)


@pytest.mark.parametrize("options, frames", [
    (["--speed", "1e-9"], 30.0 * 25.0 / 1e-9 + 1),
    (["--fps", "1e9"], 30.0 * 1e9 + 1),
    (["--stop-time", "1000", "--speed", "2"], 1000.0 * 25.0 / 2.0 + 1),
])
def test_an_animation_of_too_many_frames_is_refused_before_the_run(fmu_dir, tmp_path, options, frames):
    assert frames > MAX_FRAMES
    done = run(fmu_dir, tmp_path, "case1", "--animate", *options, timeout=120)
    assert done.returncode == 2, done.stderr[-3000:]
    line = one_error_line(done)
    assert f"make {frames:.4g} frames; at most {MAX_FRAMES} are written" in line, line
    assert not any(tmp_path.iterdir())  # refused before the run: nothing written


def test_the_most_frames_is_still_animated_to_the_frame_count():
    from cosim.animate import frame_rows

    t = 0.01 * np.arange(int(round((MAX_FRAMES - 1) / 25.0 / 0.01)) + 1)  # (MAX_FRAMES - 1) / 25 s of flight
    assert len(frame_rows(t, 25.0, 1.0)) == MAX_FRAMES
    with pytest.raises(ConfigurationError, match="frames; at most"):
        frame_rows(t, 25.0 * 1.001, 1.0)


@pytest.mark.parametrize("option", [["--speed", "2"], ["--fps", "10"], ["--fps", "25"]])
def test_speed_and_fps_without_animate_are_refused(fmu_dir, tmp_path, option):
    done = run(fmu_dir, tmp_path, "case1", "--stop-time", "0.1", "--no-plot", *option, timeout=120)
    assert done.returncode == 2
    assert "--speed and --fps set the animation's playback: use them with --animate" in done.stderr
    assert "Traceback" not in done.stderr and not any(tmp_path.iterdir())


@pytest.mark.parametrize("command", [["run"], ["run", "case1"], ["sweep"], ["sweep", "case1"]])
def test_an_unknown_option_is_named_before_a_missing_case(command):
    done = subprocess.run([*RUN[:1], "-m", "cosim.cli", *command, "--zzz"], capture_output=True, text=True,
                          env=CHECKOUT_ENV, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == f"quadpayload {command[0]}: error: unrecognized arguments: --zzz"


def test_an_abbreviated_option_and_a_negative_value_are_not_unknown(fmu_dir, tmp_path):
    done = run(fmu_dir, tmp_path, "case1", "--stop", "-1", "--no-plot", timeout=120)
    assert done.returncode == 2
    assert "stop time -1.0 must be after the start time" in one_error_line(done)


@pytest.mark.parametrize("call, words", [
    (lambda: cosim.simulate(["case1"]), "case must be the name of a case, such as 'case1', got ['case1']"),
    (lambda: cosim.simulate("case1", stop_time=True), "stop_time must be a number of seconds or None, got True"),
    (lambda: cosim.simulate("case1", stop_time="1"), "stop_time must be a number of seconds or None, got '1'"),
])
def test_simulate_refuses_arguments_of_the_wrong_type(call, words):
    with pytest.raises(TypeError) as error:
        call()
    assert words in str(error.value)


def test_a_stop_time_that_is_a_boolean_is_no_number_of_steps():
    from cosim.validate import number_of_steps

    with pytest.raises(ValueError, match="stop time must be a finite number, got True"):
        number_of_steps(0.0, True, 0.01)
    assert number_of_steps(0.0, 1, 0.01) == 100


def test_animate_to_a_folder_or_an_empty_path_is_refused(fmu_dir, tmp_path):
    run_ = cosim.simulate("case1", stop_time=0.1, fmus=fmu_dir)
    folder = tmp_path / "existing"
    folder.mkdir()
    with pytest.raises(ConfigurationError, match=f"animate: {folder} is a folder; give the file to write, "
                                                 f"such as {folder / 'case1.mp4'}"):
        run_.animate(folder)
    with pytest.raises(ConfigurationError, match="animate: expected the path of the file to write"):
        run_.animate("")
    assert list(tmp_path.iterdir()) == [folder] and not any(folder.iterdir())


def test_a_truncated_archive_is_said_to_be_no_zip_without_the_rule_about_entries(fmu_dir, tmp_path):
    data = (fmu_dir / "CableAngleCDKF.fmu").read_bytes()
    truncated = tmp_path / "truncated.fmu"
    truncated.write_bytes(data[:len(data) // 2])
    with pytest.raises(zipfile.BadZipFile):
        zipfile.ZipFile(truncated)
    done = run(fmu_dir, tmp_path / "out", "case1", "--swap", f"estimator={truncated}", "--no-plot", timeout=120)
    assert done.returncode == 2
    line = one_error_line(done)
    assert line.startswith(f"error: refused to unpack --swap estimator={truncated}: not a zip archive"), line
    assert "entry" not in line, line


def test_an_archive_entry_that_climbs_out_still_gets_the_rule(tmp_path):
    from quadpayload_util.archives import ArchiveError, check_archive

    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(bad, "w") as archive:
        archive.writestr("../evil.txt", "x")
    with pytest.raises(ArchiveError, match=r"entry '\.\./evil\.txt' climbs out .*: an archive entry must stay "
                                           "inside the archive's folder"):
        check_archive(bad)


def test_a_wind_direction_beyond_a_turn_is_refused(fmu_dir, tmp_path):
    done = run(fmu_dir, tmp_path, "case5", "--stop-time", "0.1", "--no-plot", "--set", "wind.mean_direction=1e300",
               timeout=120)
    assert done.returncode == 1
    assert (f"mean_direction = 1e+300 rad is outside the range the model is valid in, "
            f"[{-2 * math.pi!r}, {2 * math.pi!r}] rad") in one_error_line(done)


# -- values inside the declared ranges that the plant cannot integrate --------------------

@pytest.mark.parametrize("master", ["fmpy", "python"])
def test_a_state_that_overflows_inside_a_step_is_named(fmu_dir, tmp_path, master):
    """A 1e-6 kg m^2 pitch inertia (inside its declared range) under case 1's
    gains: the pitch loop diverges until the integration's math fails inside
    a step; the run stops with the plant's message naming the state, not an
    internal error with a traceback from inside the FMU."""
    done = run(fmu_dir, tmp_path, "case1", "--set", "plant.I_yy=1e-6", "--no-plot", "--master", master,
               timeout=300)
    assert done.returncode == 1, done.stderr[-3000:]
    line = one_error_line(done)
    assert "plant failed at t = " in line and "the state left the model's validity: omega_y = " in line, line
    assert "rad/s at t = " in line and "internal error" not in done.stderr and "File \"" not in done.stderr
    columns = (tmp_path / "case1.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(tmp_path / "case1.csv", delimiter=",", skiprows=1, ndmin=2)
    omega = data[:, columns.index("plant.omega_y")]
    assert np.isfinite(data).all() and abs(omega[-1]) > 100.0  # the last row already far past any rate


@pytest.mark.parametrize("setting, name, valid, unit", [
    ("plant.rho_air=1e6", "rho_air", (0.0, 100.0), "kg/m3"),
    ("plant.cd_area_Q=1e300", "cd_area_Q", (0.0, 10.0), "m2"),
    ("plant.cd_area_l=11", "cd_area_l", (0.0, 10.0), "m2"),
])
def test_the_drag_parameters_declare_what_the_model_can_do(fmu_dir, tmp_path, setting, name, valid, unit):
    done = run(fmu_dir, tmp_path, "case5", "--stop-time", "0.1", "--no-plot", "--set", setting, timeout=120)
    assert done.returncode == 1, done.stderr[-3000:]
    value = float(setting.partition("=")[2])
    assert (f"plant failed during initialization: invalid parameter or initial value: {name} = {value!r} {unit} "
            f"is outside the range the model is valid in, [{valid[0]!r}, {valid[1]!r}] {unit}") in one_error_line(done)


def test_the_drag_ranges_are_in_the_modeldescription(fmu_dir):
    from fmpy import read_model_description

    for fmu in ("QuadPayloadPlant.fmu", "QuadPayloadPlant3D.fmu"):
        variables = {v.name: v for v in read_model_description(str(fmu_dir / fmu)).modelVariables}
        assert (float(variables["rho_air"].min), float(variables["rho_air"].max)) == (0.0, 100.0)
        assert (float(variables["cd_area_Q"].min), float(variables["cd_area_Q"].max)) == (0.0, 10.0)


# -- silent garbage ------------------------------------------------------------------------

def test_the_generic_metrics_see_a_payload_that_falls(fmu_dir, tmp_path):
    """A 1000 kg payload under case 1's thrust: the quad falls (about 4.4 km
    in 30 s); the generic metrics' position error is the quad's distance from
    its reference, the vertical included, computed here from the CSV."""
    done = run(fmu_dir, tmp_path, "case1", "--stop-time", "30", "--set", "plant.m_l=1000", "--no-plot")
    assert done.returncode == 0, done.stderr[-3000:]
    columns = (tmp_path / "case1.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(tmp_path / "case1.csv", delimiter=",", skiprows=1, ndmin=2)
    c = {name: data[:, i] for i, name in enumerate(columns)}
    distance = np.hypot(c["plant.x_Q"] - c["trajectory.x_d"], c["plant.z_Q"] - c["trajectory.z_d"]).max()
    assert distance > 1000.0  # it fell
    line = next(line for line in done.stdout.splitlines() if line.startswith("peak |p_Q - p_d|"))
    assert line.split()[4] == f"{distance:.4g}" and line.split()[-1] == "NO", line
    assert f"<= {GENERIC_POSITION_BOUND:g}" in line


def test_the_generic_position_error_is_the_distance_in_3d():
    from cosim.cases import GENERIC_METRICS, evaluate

    columns = ["time", "plant.x_Q", "plant.y_Q", "plant.z_Q", "trajectory.x_d", "trajectory.y_d", "trajectory.z_d"]
    data = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.01, 1.0, 2.0, -2.0, 0.0, 0.0, 0.0]])
    rows = {metric.label: (value, ok) for metric, value, ok in evaluate(GENERIC_METRICS[:1], columns, data)}
    assert rows["peak |p_Q - p_d|"] == (3.0, True)
    data[1, 3] = -11.0  # 11 m below, nothing else
    rows = {metric.label: (value, ok) for metric, value, ok in evaluate(GENERIC_METRICS[:1], columns, data)}
    assert rows["peak |p_Q - p_d|"] == (pytest.approx(math.sqrt(1 + 4 + 121)), False)


@pytest.mark.parametrize("master", ["fmpy", "python"])
def test_a_non_finite_value_is_blamed_on_the_component_that_made_it(fmu_dir, tmp_path, master):
    """A swing sensor noise of 1e300 rad: the plant's measurement is huge but
    finite, the estimator's estimates too, and the controller's thrust is the
    first value that is not finite (read back from the CSV): the controller
    is named as the one that failed, with the plant's refusal after it."""
    done = run(fmu_dir, tmp_path, "case1", "--set", "plant.phi_l_noise_std=1e300", "--no-plot", "--master", master,
               timeout=120)
    assert done.returncode == 1, done.stderr[-3000:]
    columns = (tmp_path / "case1.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(tmp_path / "case1.csv", delimiter=",", skiprows=1, ndmin=2)
    first_bad = [name for i, name in enumerate(columns) if not np.isfinite(data[:, i]).all()]
    assert first_bad == ["controller.u1"]
    line = one_error_line(done)
    assert line.startswith("error: controller failed at t = 0.01 s: its output u1 = nan is not finite; "
                           "plant refused it: input u1 must be finite, got nan"), line


# -- Ctrl-C after a run ----------------------------------------------------------------------

def test_ctrl_c_while_the_metrics_print_still_writes_the_figure(fmu_dir, tmp_path, monkeypatch, capsys):
    import cosim.run as run_py

    real = run_py.format_metrics

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the metrics are formatted and printed
        return real(*args, **kwargs)

    monkeypatch.setattr(run_py, "format_metrics", interrupted)
    monkeypatch.setattr(run_py.interrupt, "_STATE", run_py.interrupt._State())
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        status = run_py.main(["case1", "--stop-time", "0.5", "--fmus", str(fmu_dir), "--out", str(tmp_path)])
    finally:
        signal.signal(signal.SIGINT, previous)
    captured = capsys.readouterr()
    assert status == 130, captured.err
    assert "interrupted at t = 0.5 s" in captured.err and "Traceback" not in captured.err
    assert (tmp_path / "case1.png").stat().st_size > 0 and f"wrote {tmp_path / 'case1.png'}" in captured.out
    assert len((tmp_path / "case1.csv").read_text().splitlines()) == 1 + 51  # the header and every row
