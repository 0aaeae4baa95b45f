"""The animation (cosim/animate.py, ``run.py --animate``): the frames a file
holds, and that each shows the run's CSV: the artists' data read back, and
the payload found in the decoded MP4's pixels where the CSV puts it."""
import math
import subprocess
import sys

import numpy as np
import pytest

from helpers import RUN

from cosim.cases import get_case
from quadpayload_util.errors import ConfigurationError
from cosim.results import read_csv

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="the MP4 encoder is in the test extra")

STOP, FPS = 3.0, 10.0


def run_animated(tmp_path, fmu_dir, case, *extra):
    out = tmp_path / case
    done = subprocess.run([*RUN, case, "--animate", "--no-plot", "--stop-time", str(STOP), "--fps", str(FPS),
                           "--fmus", str(fmu_dir), "--out", str(out), *extra], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return out, done.stdout


def csv_row_at(columns, data, t):
    """The CSV's row at time ``t`` (a whole number of steps)."""
    rows = np.flatnonzero(np.abs(data[:, columns.index("time")] - t) < 1e-9)
    assert len(rows) == 1, t
    return rows[0]


def expected_frames(speed=1.0):
    return int(round(STOP * FPS / speed)) + 1


def payload_pixels(frame, legend):
    """The centre (column, row) of the payload marker: the saturated orange
    of matplotlib's C1 (the trace is C1 too, but faded by its alpha), outside
    the legend (``legend``: its window extent), which shows the marker too."""
    r, g, b = (frame[:, :, i].astype(int) for i in range(3))
    mask = (r > 200) & (g > 95) & (g < 160) & (b < 80)
    height = frame.shape[0]
    mask[int(height - legend.y1) - 2:int(height - legend.y0) + 2, int(legend.x0) - 2:int(legend.x1) + 2] = False
    rows, cols = np.nonzero(mask)
    assert len(rows) > 20, "no payload marker in the frame"
    return cols.mean(), rows.mean()


def test_case4_mp4_has_a_frame_per_tenth_second_and_shows_the_csvs_payload(tmp_path, fmu_dir):
    from cosim.animate import Scene, frame_rows

    out, stdout = run_animated(tmp_path, fmu_dir, "case4")
    video = out / "case4.mp4"
    assert f"wrote {video} (H.264 MP4" in stdout
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "a temporary file was left behind"
    assert video.stat().st_mode == (out / "case4.csv").stat().st_mode
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == expected_frames() == 31
    assert seconds == pytest.approx(frames / FPS, abs=0.11)  # real time: 3 s of flight in 3 s of video

    columns, data = read_csv(out / "case4.csv")
    col = {name: data[:, j] for j, name in enumerate(columns)}
    scene = Scene(columns, data, get_case("case4").title)  # the title moves the axes: run.py's
    rows = frame_rows(col["time"], FPS)
    assert len(rows) == frames
    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    width, height = meta["size"]
    slack_seen = taut_seen = False
    for i, image in enumerate(reader):
        k = csv_row_at(columns, data, i / FPS)
        assert rows[i] == k
        scene.render(k)  # a full draw fixes the axes' box, which the pixels below depend on
        view = scene.views[0]
        x_l, z_l = view["payload"].get_data()
        assert (x_l[0], z_l[0]) == (col["plant.x_l"][k], col["plant.z_l"][k])
        quad = np.array(view["quad"].get_data())
        np.testing.assert_allclose(quad.mean(axis=1), [col["plant.x_Q"][k], col["plant.z_Q"][k]], atol=1e-12)
        # the bar is tilted by the pitch and as long as the arm span
        dx, dz = quad[:, 1] - quad[:, 0]
        assert math.atan2(-dz, dx) == pytest.approx(col["plant.theta"][k], abs=1e-9)
        # the payload, the quad and the cable in view
        for (lo, hi), x in ((view["ax"].get_xlim(), col["plant.x_l"][k]), (view["ax"].get_ylim(), col["plant.z_l"][k])):
            assert lo < x < hi
        trace = view["trace"].get_data()
        np.testing.assert_array_equal(trace[0], col["plant.x_l"][:k + 1])
        np.testing.assert_array_equal(trace[1], col["plant.z_l"][:k + 1])
        assert scene.stamp.get_text().startswith(f"t = {i / FPS:6.2f} s")
        slack = col["plant.cable_slack"][k] > 0.5
        drawn, empty = (view["slack"], view["taut"]) if slack else (view["taut"], view["slack"])
        np.testing.assert_array_equal(drawn.get_data(), [[col["plant.x_Q"][k], col["plant.x_l"][k]],
                                                         [col["plant.z_Q"][k], col["plant.z_l"][k]]])
        assert len(empty.get_xdata()) == 0
        slack_seen |= slack
        taut_seen |= not slack
        # the pixels of the file: the marker where the CSV's position maps to
        frame = np.frombuffer(image, dtype=np.uint8).reshape(height, width, 3)
        px, py = view["ax"].transData.transform((col["plant.x_l"][k], col["plant.z_l"][k]))
        got = payload_pixels(frame, view["ax"].get_legend().get_window_extent())
        assert abs(got[0] - px) < 2.5 and abs(got[1] - (height - py)) < 2.5, (i, got, (px, height - py))
    assert i + 1 == frames
    assert slack_seen and taut_seen, "case 4's first seconds have both a slack and a taut cable"
    assert view["slack"].get_linestyle() != view["taut"].get_linestyle()
    scene.close()


def test_case3_draws_two_views_and_case5_the_wind(tmp_path, fmu_dir):
    from cosim.animate import WIND_ORIGIN, Scene, frame_rows

    out, _ = run_animated(tmp_path, fmu_dir, "case3", "--speed", "2")
    assert imageio_ffmpeg.count_frames_and_secs(str(out / "case3.mp4"))[0] == expected_frames(2.0) == 16
    columns, data = read_csv(out / "case3.csv")
    col = {name: data[:, j] for j, name in enumerate(columns)}
    scene = Scene(columns, data)
    assert [v["ax"].get_xlabel() for v in scene.views] == ["x (m)", "y (m)"]
    for i, k in enumerate(frame_rows(col["time"], FPS, speed=2.0)):
        assert k == csv_row_at(columns, data, i * 2.0 / FPS)
        scene.draw(k)
        for view, h in zip(scene.views, ("x", "y")):
            got = [a[0] for a in view["payload"].get_data()]
            assert got == [col[f"plant.{h}_l"][k], col["plant.z_l"][k]]
    scene.close()

    out, _ = run_animated(tmp_path, fmu_dir, "case5")
    columns, data = read_csv(out / "case5.csv")
    col = {name: data[:, j] for j, name in enumerate(columns)}
    scene = Scene(columns, data)
    for k in (0, 150, 300):
        scene.draw(k)
        start, end = (np.array(p) for p in scene.wind_arrow._posA_posB)
        assert tuple(start) == WIND_ORIGIN
        wind = np.array([col["wind.wind_x"][k], col["wind.wind_z"][k]])
        arrow = end - start
        # along the wind, its length proportional to the speed
        assert np.dot(arrow, wind) == pytest.approx(np.linalg.norm(arrow) * np.linalg.norm(wind), rel=1e-9)
        assert scene.wind_text.get_text() == f"wind {np.linalg.norm(wind):.1f} m/s"
    assert col["wind.wind_x"][0] < 0, "case 5 is a headwind (toward -x)"
    scene.close()


def test_gif_without_the_mp4_encoder(tmp_path, monkeypatch):
    from PIL import Image

    from cosim import animate

    columns = ["time", "plant.x_Q", "plant.z_Q", "plant.theta", "plant.x_l", "plant.z_l", "plant.cable_slack"]
    t = np.arange(0, 101) * 0.01
    data = np.column_stack([t, 0.1 * t, 0 * t, 0.05 * np.sin(t), 0.1 * t + 0.75 * np.sin(t), -0.75 * np.cos(t),
                            t > 0.5])
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as if not installed
    suffix, how = animate.encoder()
    assert suffix == ".gif" and "imageio-ffmpeg is not installed" in how
    with pytest.raises(ConfigurationError, match="an MP4 needs imageio-ffmpeg"):
        animate.encoder(tmp_path / "a.mp4")
    path, _ = animate.animate(columns, data, tmp_path / "run", fps=20, speed=0.5)
    assert path == tmp_path / "run.gif"
    with Image.open(path) as gif:
        assert gif.n_frames == 41  # 1 s of flight at half speed, 20 frames a second
        assert gif.info["duration"] == 50
    again, _ = animate.animate(columns, data, tmp_path / "again.gif", fps=20, speed=0.5)
    assert again.read_bytes() == path.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again.gif", "run.gif"]


def test_what_the_animation_refuses(tmp_path, fmu_dir):
    from cosim.animate import frame_rows

    for extra, message in ((["--fps", "0"], "--fps must be a positive number, got 0.0"),
                           (["--speed", "nan"], "--speed must be a positive number, got nan"),
                           (["--record", "plant.x_Q", "--no-plot"], "not with --record")):
        done = subprocess.run([*RUN, "case1", "--animate", "--fmus", str(fmu_dir), "--out", str(tmp_path / "x"),
                               *extra], capture_output=True, text=True)
        assert done.returncode == 2 and message in done.stderr, done.stderr
        assert not (tmp_path / "x").exists()
    with pytest.raises(ConfigurationError, match="no rows"):
        frame_rows([])
    with pytest.raises(ConfigurationError, match="without plant.x_l"):
        from cosim.animate import Scene

        Scene(["time", "plant.x_Q", "plant.z_Q", "plant.theta", "plant.z_l"], np.zeros((3, 5)))
