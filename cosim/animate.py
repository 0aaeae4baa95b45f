"""An animation of a run: ``python cosim/run.py case4 --animate``.

The quad is a bar of its arm length, tilted by its attitude, with an arrow along
its thrust (the body z axis); the cable runs from the quad to the payload,
solid while taut and dashed while slack (``plant.cable_slack``); the payload
leaves a trace; a time stamp; the wind at the quad as an arrow in a corner of
each view, drawn from the wind's components in that view's plane (``wind_x``
and ``wind_z`` in the x-z view, ``wind_y`` and ``wind_z`` in the y-z view),
labelled with the speed of the whole wind vector the plant flies through
(a planar plant: its plane's x and z).  Planar runs are drawn in
the x-z plane, spatial runs (case 3) as two side views, x-z and y-z.  Every
length is to scale (equal axes, metres); angles never appear.  The columns
are read as the figures read them (:class:`cosim.plots.Columns`): the
plant's positions and attitude are needed, the slack flag and the wind are
drawn where the run recorded them.

The frames are taken from the recorded rows themselves (the last row at or
before each frame's time, no interpolation), so what is drawn is what the CSV
holds.  Playback is real time by default: frame ``i`` shows the flight at
``t0 + i * speed / fps``.

Encoders, both from PyPI: H.264 MP4 through imageio-ffmpeg's pipe to the
ffmpeg binary it ships (the ``animate`` extra; the frames go in as the
canvas's bytes, where matplotlib's FFMpegWriter would redraw the whole figure
for each); without it, Pillow's GIF writer (Pillow comes with matplotlib).
No system binary is used.  A progress bar (tqdm, where installed) counts
the frames on a terminal.
"""
import math
from pathlib import Path

import numpy as np

from cosim import progress
from quadpayload_util.errors import ConfigurationError
from quadpayload_util.files import written_whole
from fmus.plant3d.component import ROTOR_PARAMETERS

#: The planar plant has no geometry of its own: the quad is drawn with the
#: arm length of the spatial plant's rotor mode (its parameter L).
ARM_LENGTH = next(p.default for p in ROTOR_PARAMETERS if p.name == "L")
#: The thrust arrow's length; it shows the direction, not the magnitude.
THRUST_ARROW = 0.3
#: The wind arrow: its length in axes fractions per m/s.
WIND_SCALE = 0.02
#: where the wind arrow starts, in axes fractions
WIND_ORIGIN = (0.84, 0.86)
DEFAULT_FPS = 25.0
#: The most frames an animation is made of: 400 s of video at 25 fps.  Each
#: frame is rendered (about 10 ms) and a GIF holds every frame in memory
#: (256 KiB each at 512 x 512 pixels), so a frame count far above this is a
#: mistyped ``--speed`` or ``--fps``, refused before the run.
MAX_FRAMES = 10_000
#: pixels per inch of the frames (a 6.4 x 6.4 in view is 512 x 512 pixels)
DPI = 80

_NEEDED = ("time", "plant.x_Q", "plant.z_Q", "plant.theta", "plant.x_l", "plant.z_l")
_NEEDED_3D = ("plant.y_Q", "plant.y_l", "plant.phi", "plant.psi")


def encoder(path=None):
    """``(suffix, description)`` of the encoder :func:`animate` uses for
    ``path`` (None: the best available): MP4 where imageio-ffmpeg is
    installed, else GIF."""
    suffix = None if path is None else Path(path).suffix.lower()
    if suffix not in (None, ".mp4", ".gif"):
        raise ConfigurationError(f"animation {path}: write a .mp4 or a .gif")
    if suffix != ".gif":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            if suffix == ".mp4":
                raise ConfigurationError(f"animation {path}: an MP4 needs imageio-ffmpeg "
                                         "(pip install -e '.[animate]'); or write a .gif") from None
        else:
            return ".mp4", "H.264 MP4, ffmpeg from imageio-ffmpeg"
    return ".gif", "GIF, Pillow's writer" + ("" if suffix == ".gif" else " (imageio-ffmpeg is not installed)")


def frame_rows(t, fps=DEFAULT_FPS, speed=1.0):
    """The row shown by each frame: the last row at or before ``t[0] + i * speed / fps``."""
    check_playback(fps, speed)
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        raise ConfigurationError("nothing to animate: the run has no rows")
    check_frames(t[-1] - t[0], fps, speed)
    dt = speed / fps
    count = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    targets = t[0] + np.arange(count) * dt
    # the tolerance keeps a frame time that is a whole number of steps on its
    # row although i * dt rounds a little below it
    rows = np.searchsorted(t, targets + 1e-9 * np.maximum(1.0, np.abs(targets)), side="right") - 1
    return np.clip(rows, 0, len(t) - 1)


def check_options(args, duration=None):
    """run.py's ``--animate`` with the options it cannot go with (before any
    run); ``duration``: the flight's seconds, whose frames are counted."""
    if args.record is not None or args.compare_estimators:
        raise ConfigurationError("--animate draws one run from every output: not with --record or "
                                 "--compare-estimators")
    check_playback(args.fps, args.speed)
    if isinstance(args.animate, str):
        if Path(args.animate).suffix.lower() not in (".gif", ".mp4"):
            raise ConfigurationError(f"--animate {args.animate}: the file's name must end in .gif or .mp4 "
                                     "(or give --animate alone for <case>.mp4)")
        encoder(args.animate)  # an MP4 without imageio-ffmpeg: said now, not after the run
    if duration is not None:
        check_frames(duration, args.fps, args.speed)


def animation_path(out, stem, choice):
    """The file run.py's ``--animate`` writes: ``<out>/<stem>`` with the best
    encoder's suffix for a bare ``--animate`` (``choice`` True), else
    ``choice`` (a relative path is in ``out``)."""
    if choice is True or choice is None:
        return Path(out) / stem
    return Path(out) / choice


def check_frames(duration, fps, speed):
    """Refuse an animation of ``duration`` flight seconds that would take
    more than :data:`MAX_FRAMES` frames at ``fps`` and ``speed``."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration >= 0):
        return  # the stop time's own check says what is wrong with it
    intervals = duration * fps / speed  # may overflow to inf: compared before it is rounded
    frames = math.floor(intervals + 1e-9) + 1 if intervals < MAX_FRAMES else intervals + 1  # as frame_rows counts
    if not frames <= MAX_FRAMES:
        raise ConfigurationError(
            f"--animate: {duration:g} s of flight at --fps {fps:g} and --speed {speed:g} make {frames:.4g} frames; "
            f"at most {MAX_FRAMES} are written: use --speed {duration * fps / (MAX_FRAMES - 1):.3g} or more, "
            "or a lower --fps")


def check_playback(fps, speed):
    for name, value in (("--fps", fps), ("--speed", speed)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigurationError(f"{name} must be a positive number, got {value!r}")


class Scene:
    """The figure of one run and the artists :meth:`draw` moves to a row.

    The artists are attributes per view (``views[i]``: a dict with ``ax``,
    ``quad``, ``thrust``, ``taut``, ``slack``, ``payload``, ``trace``, and
    ``wind``, ``wind_text`` in a run with a wind), so that a test reads back
    what a frame shows.  They are animated artists
    (blitting): :meth:`render` redraws the axes, ticks and legend only when
    the camera moves, about seven times faster per frame than a full draw."""

    def __init__(self, columns, data, title="", dpi=DPI):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        columns = list(columns)
        self.spatial = "plant.y_Q" in columns
        missing = [n for n in _NEEDED + (_NEEDED_3D if self.spatial else ()) if n not in columns]
        if missing:
            raise ConfigurationError(f"cannot animate a run without {', '.join(missing)} "
                                     "(record every output: no --record)")
        data = np.asarray(data, dtype=float)
        if len(data) == 0:
            raise ConfigurationError("nothing to animate: the run has no rows")
        from cosim.plots import Columns

        self.columns = c = Columns(columns, data)
        self.t = c.t
        n = len(self.t)
        zeros = np.zeros(n)
        slack = c.get("plant.cable_slack")
        self.slack_flag = slack > 0.5 if slack is not None else np.zeros(n, dtype=bool)
        # the wind vector the plant flies through, where the run has a wind: a
        # planar plant feels only its plane's x and z (a missing component is zero)
        self.wind = None
        if any(f"wind.wind_{a}" in c for a in "xyz"):
            self.wind = np.stack([c.get(f"wind.wind_{a}") if f"wind.wind_{a}" in c and (a != "y" or self.spatial)
                                  else zeros for a in "xyz"])
        c = {name: c.get(name) for name in columns}
        phi = c["plant.phi"] if self.spatial else zeros
        theta = c["plant.theta"]
        psi = c["plant.psi"] if self.spatial else zeros
        # R = R_z(psi) R_y(theta) R_x(phi), the plants' convention; its columns
        # are the body axes in the world frame.
        cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
        body_x = np.stack([ct * cp, ct * sp, -st])
        body_y = np.stack([cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf])
        self.body_z = np.stack([cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf])
        self.quad = np.stack([c["plant.x_Q"], c["plant.y_Q"] if self.spatial else zeros, c["plant.z_Q"]])
        self.load = np.stack([c["plant.x_l"], c["plant.y_l"] if self.spatial else zeros, c["plant.z_l"]])
        reach = float(np.nanmax(np.linalg.norm(self.quad - self.load, axis=0)))
        # half the side of the window: the whole cable and the quad with room to swing
        self.half = max(1.75 * reach + ARM_LENGTH, 0.75)
        self.reach = reach

        # a view: (horizontal axis index, the body axis that shows as the bar, label)
        views = [(0, body_x, "x")] + ([(1, body_y, "y")] if self.spatial else [])
        size = 6.4
        self.fig, axes = plt.subplots(1, len(views), figsize=(size * len(views), size), dpi=dpi,
                                      squeeze=False)
        self.views, self.animated = [], []
        for ax, (h, bar_axis, name) in zip(axes[0], views):
            view = dict(ax=ax, h=h, bar_axis=bar_axis)
            view["trace"], = ax.plot([], [], "-", color="C1", lw=0.8, alpha=0.6, label="payload trace")
            view["taut"], = ax.plot([], [], "-", color="0.25", lw=1.2, label="cable, taut")
            view["slack"], = ax.plot([], [], "--", color="C3", lw=1.2, label="cable, slack")
            view["quad"], = ax.plot([], [], "-", color="C0", lw=4, solid_capstyle="round", label="quad")
            view["payload"], = ax.plot([], [], "o", color="C1", ms=9, label="payload")
            view["thrust"] = ax.quiver([0.0], [0.0], [0.0], [0.0], angles="xy", scale_units="xy", scale=1.0,
                                       color="C2", width=0.006, label="thrust direction")
            view["centres"] = np.stack([self._camera(h), self._camera(2)])
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel(f"{name} (m)")
            ax.set_ylabel("z (m)")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="lower left", fontsize=7)
            self.animated += [view[a] for a in ("trace", "taut", "slack", "quad", "payload", "thrust")]
            self.views.append(view)
        first = self.views[0]["ax"]
        self.stamp = first.text(0.02, 0.97, "", transform=first.transAxes, va="top", family="monospace")
        self.animated.append(self.stamp)
        if self.wind is not None:
            from matplotlib.patches import FancyArrowPatch

            for view in self.views:
                ax = view["ax"]
                # in the axes' fractions: a velocity has no place on the metres' scale
                view["wind"] = ax.add_patch(FancyArrowPatch(WIND_ORIGIN, WIND_ORIGIN, transform=ax.transAxes,
                                                            arrowstyle="-|>", mutation_scale=12, color="C9", lw=2,
                                                            label="wind"))
                view["wind_text"] = ax.text(WIND_ORIGIN[0], WIND_ORIGIN[1] - 0.16, "", transform=ax.transAxes,
                                            ha="center", va="top", fontsize=8)
                self.animated += [view["wind"], view["wind_text"]]
        # the first view's, by their former names
        self.wind_arrow = self.views[0].get("wind")
        self.wind_text = self.views[0].get("wind_text")
        for artist in self.animated:
            artist.set_animated(True)
        self.fig.suptitle(title, fontsize=9)
        self.fig.tight_layout()
        self._background = self._limits = None

    def _camera(self, axis):
        """The window's centre along ``axis`` at every row: fixed where the
        whole flight fits, else a page that jumps ahead of the quad when it
        nears the edge (a camera that moved every frame would redraw the
        axes every frame)."""
        positions = np.concatenate([self.quad[axis], self.load[axis]])
        lo, hi = float(np.nanmin(positions)), float(np.nanmax(positions))
        if hi - lo + 2 * ARM_LENGTH <= 2 * self.half:
            return np.full(len(self.t), (lo + hi) / 2)
        centres = np.empty(len(self.t))
        centre = float(self.quad[axis, 0])
        # the quad this far from the centre keeps the whole cable, the payload and the bar in view
        keep = self.half - self.reach - ARM_LENGTH
        for k, x in enumerate(self.quad[axis]):
            if abs(x - centre) > keep:
                centre = float(x + math.copysign(keep, x - centre))  # the quad at the trailing edge
            centres[k] = centre
        return centres

    def draw(self, k):
        """Move every artist to row ``k``."""
        quad, load = self.quad[:, k], self.load[:, k]
        slack = bool(self.slack_flag[k])
        for view in self.views:
            h, ax = view["h"], view["ax"]
            bar = ARM_LENGTH * view["bar_axis"][[h, 2], k]
            view["quad"].set_data([quad[h] - bar[0], quad[h] + bar[0]], [quad[2] - bar[1], quad[2] + bar[1]])
            view["thrust"].set_offsets([[quad[h], quad[2]]])
            view["thrust"].set_UVC([THRUST_ARROW * self.body_z[h, k]], [THRUST_ARROW * self.body_z[2, k]])
            cable = ([quad[h], load[h]], [quad[2], load[2]])
            view["taut"].set_data(*(cable if not slack else ([], [])))
            view["slack"].set_data(*(cable if slack else ([], [])))
            view["payload"].set_data([load[h]], [load[2]])
            view["trace"].set_data(self.load[h, :k + 1], self.load[2, :k + 1])
            cx, cz = view["centres"][:, k]
            ax.set_xlim(cx - self.half, cx + self.half)
            ax.set_ylim(cz - self.half, cz + self.half)
        self.stamp.set_text(f"t = {self.t[k]:6.2f} s" + ("  cable slack" if slack else ""))
        if self.wind is not None:
            wind = self.wind[:, k]
            x0, z0 = WIND_ORIGIN
            for view in self.views:
                # the components in the view's plane; the speed of the whole vector
                wh, wz = wind[view["h"]], wind[2]
                view["wind"].set_positions(WIND_ORIGIN, (x0 + WIND_SCALE * wh, z0 + WIND_SCALE * wz))
                speed = f"wind {float(np.linalg.norm(wind)):.1f} m/s"
                view["wind_text"].set_text(speed + (f"\n{math.hypot(wh, wz):.1f} m/s in this view"
                                                    if self.spatial else ""))

    def render(self, k):
        """Row ``k`` as an RGBA image (height x width x 4, uint8)."""
        self.draw(k)
        canvas = self.fig.canvas
        limits = tuple(view["centres"][:, k].tobytes() for view in self.views)
        if limits != self._limits:  # the camera moved: the axes, ticks and grid anew
            canvas.draw()
            self._background, self._limits = canvas.copy_from_bbox(self.fig.bbox), limits
        else:
            canvas.restore_region(self._background)
        for artist in self.animated:
            artist.axes.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba()).copy()

    def close(self):
        import matplotlib.pyplot as plt

        plt.close(self.fig)


def animate(columns, data, path, title="", fps=DEFAULT_FPS, speed=1.0, dpi=DPI):
    """Write the animation of a run to a file.

    Parameters
    ----------
    columns, data
        The run, as in its CSV.
    path : path-like
        The file: its suffix, .mp4 or .gif, picks the encoder; a path with
        neither gets the best available encoder's (MP4, else GIF).
    title : str
    fps, speed : float
        Frames per video second; flight seconds per video second.
    dpi : float
        Pixels per inch of the frames (a view is 6.4 in square).

    Returns
    -------
    (pathlib.Path, str)
        The file written and the encoder's description.  The file is written
        whole: into a temporary file beside it, then renamed.
    """
    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".gif"):
        suffix, how = encoder()
        path = path.with_name(path.name + suffix)
    else:
        suffix, how = encoder(path)
    columns = list(columns)
    if "time" not in columns:
        raise ConfigurationError("cannot animate a run without a time column")
    rows = frame_rows(np.asarray(data)[:, columns.index("time")], fps, speed)
    if "plant.x_Q_1" in columns:  # a cooperative run, its quads numbered (cosim/coop_animate.py)
        from cosim.coop_animate import CoopScene

        scene = CoopScene(columns, data, title)
    else:
        scene = Scene(columns, data, title, dpi)
    try:
        # the frames take about a minute for a 100 s case: a bar on a terminal counts them
        with progress.bar(total=len(rows), desc=f"animating {path.name}", unit="frame", delay=1.0) as frames:
            written_whole(path, lambda tmp: (_write_mp4 if suffix == ".mp4" else _write_gif)(
                scene, rows, tmp, fps, frames))
    finally:
        scene.close()
    return path, how


def _write_mp4(scene, rows, target, fps, frames_done):
    import imageio_ffmpeg

    # H.264 in yuv420p needs an even width and height: an odd last pixel row or column is left out
    even = lambda image: np.ascontiguousarray(image[:image.shape[0] // 2 * 2, :image.shape[1] // 2 * 2])  # noqa: E731
    first = even(scene.render(int(rows[0])))
    height, width = first.shape[:2]
    # imageio-ffmpeg's own pipe to the ffmpeg it ships: the frames go in as
    # the canvas's bytes (matplotlib's FFMpegWriter would redraw the whole
    # figure for each); yuv420p, the pixel format every player decodes
    frames = imageio_ffmpeg.write_frames(target, (width, height), pix_fmt_in="rgba", fps=fps, codec="libx264",
                                         macro_block_size=1, output_params=["-preset", "veryfast"])
    frames.send(None)
    try:
        frames.send(first)
        frames_done.update()
        for k in rows[1:]:
            frames.send(even(scene.render(int(k))))
            frames_done.update()
    finally:
        frames.close()


def _write_gif(scene, rows, target, fps, frames_done):
    from PIL import Image

    # a GIF holds a palette of 256 colours per frame: the fast octree finds
    # one in a third of the time of Pillow's default median cut, and the
    # frames (flat colours, antialiased edges) need no dithering
    images = []
    for k in rows:
        images.append(Image.fromarray(scene.render(int(k))[:, :, :3]).quantize(
            colors=64, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))
        frames_done.update()
    images[0].save(target, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000.0 / fps), loop=0)


def animate_case(stem, result, title, fps=DEFAULT_FPS, speed=1.0):
    """run.py's ``--animate``: the run to ``stem`` (a path ending in .mp4 or
    .gif), or to ``<stem>.mp4`` (``.gif`` without imageio-ffmpeg); returns
    the line run.py prints."""
    Path(stem).parent.mkdir(parents=True, exist_ok=True)  # --animate movies/case1.gif: in <out>/movies
    path, how = animate(result.columns, result.data, Path(stem), title, fps, speed)
    return f"wrote {path} ({how}; {len(frame_rows(result.data[:, 0], fps, speed))} frames at {fps:g} fps, " \
           f"{speed:g}x real time)"
