"""The animation of a cooperative-transport run (docs/coop.md): two views,
x-z and y-z, of every quad (its arm along its body axis in that view, its
thrust direction), every cable (solid taut, dashed slack) from the quad to
its attachment point, and the payload as the polygon of its attachment
points with its centre and trace.  :func:`cosim.animate.animate` uses it for
a run whose plant numbers its quads (``plant.x_Q_1``); the frames go out as
that module writes them (:meth:`CoopScene.render`, :meth:`CoopScene.close`)."""
import numpy as np

from quadpayload_util.errors import ConfigurationError
from cosim.cases import vehicle_count

#: RotorTM's snapdragonfly arm (uav_params/snapdragonfly.yaml), drawn each side of the centre (m)
ARM = 0.1075
THRUST_ARROW = 0.15  # m
DPI = 100


class CoopScene:
    """The frames of one run (``columns``, ``data`` as in its CSV)."""

    def __init__(self, columns, data, title=""):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        columns = list(columns)
        n = self.n = vehicle_count(columns)
        needed = ["time", "plant.x_l", "plant.y_l", "plant.z_l"] + [
            f"plant.{name}_{i}" for i in range(1, n + 1) for name in
            ("x_Q", "y_Q", "z_Q", "phi", "theta", "psi", "x_P", "y_P", "z_P", "cable_slack")]
        missing = [name for name in needed if name not in columns]
        if n == 0 or missing:
            raise ConfigurationError(f"cannot animate a cooperative run without {', '.join(missing) or 'plant.x_Q_1'} "
                                     "(record every output: no --record)")
        data = np.asarray(data, dtype=float)
        if len(data) == 0:
            raise ConfigurationError("nothing to animate: the run has no rows")
        c = {name: data[:, j] for j, name in enumerate(columns)}
        self.t = c["time"]
        self.quads = [np.stack([c[f"plant.{a}_Q_{i}"] for a in "xyz"]) for i in range(1, n + 1)]
        self.points = [np.stack([c[f"plant.{a}_P_{i}"] for a in "xyz"]) for i in range(1, n + 1)]
        self.slack = [c[f"plant.cable_slack_{i}"] > 0.5 for i in range(1, n + 1)]
        self.load = np.stack([c[f"plant.{a}_l"] for a in "xyz"])
        self.axes_of = []  # per quad: (body x, body y, body z) in the world frame, each 3 x rows
        for i in range(1, n + 1):
            phi, theta, psi = c[f"plant.phi_{i}"], c[f"plant.theta_{i}"], c[f"plant.psi_{i}"]
            cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
            self.axes_of.append((np.stack([ct * cp, ct * sp, -st]),
                                 np.stack([cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf]),
                                 np.stack([cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf])))
        everything = np.concatenate([self.load] + self.quads + self.points, axis=1)
        lo, hi = np.nanmin(everything, axis=1), np.nanmax(everything, axis=1)
        self.half = float(max(np.max(hi - lo) / 2 + 2 * ARM, 0.75))
        self.centre = (lo + hi) / 2
        self.fig, axes = plt.subplots(1, 2, figsize=(12.8, 6.4), dpi=DPI, squeeze=False)
        self.views, self.animated = [], []
        for ax, (h, name) in zip(axes[0], ((0, "x"), (1, "y"))):
            view = {"ax": ax, "h": h, "bar": 0 if h == 0 else 1}
            view["trace"], = ax.plot([], [], "-", color="0.5", lw=0.8, alpha=0.6, label="payload trace")
            view["payload"], = ax.plot([], [], "-o", color="k", lw=2, ms=4, label="payload")
            view["taut"] = [ax.plot([], [], "-", color="0.25", lw=1.2, label="cable, taut" if i == 0 else None)[0]
                            for i in range(n)]
            view["slack"] = [ax.plot([], [], "--", color="C3", lw=1.2, label="cable, slack" if i == 0 else None)[0]
                             for i in range(n)]
            view["quad"] = [ax.plot([], [], "-", color=f"C{i % 10}", lw=4, solid_capstyle="round",
                                    label=f"quad {i + 1}")[0] for i in range(n)]
            view["thrust"] = ax.quiver(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), angles="xy",
                                       scale_units="xy", scale=1.0, color="C2", width=0.005, label="thrust direction")
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlim(self.centre[h] - self.half, self.centre[h] + self.half)
            ax.set_ylim(self.centre[2] - self.half, self.centre[2] + self.half)
            ax.set_xlabel(f"{name} (m)")
            ax.set_ylabel("z (m)")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="lower left", fontsize=7)
            self.animated += [view["trace"], view["payload"], *view["taut"], *view["slack"], *view["quad"],
                              view["thrust"]]
            self.views.append(view)
        first = self.views[0]["ax"]
        self.stamp = first.text(0.02, 0.97, "", transform=first.transAxes, va="top", family="monospace")
        self.animated.append(self.stamp)
        for artist in self.animated:
            artist.set_animated(True)
        self.fig.suptitle(title, fontsize=9)
        self.fig.tight_layout()
        self._background = None

    def draw(self, k):
        """Move every artist to row ``k``."""
        for view in self.views:
            h = view["h"]
            ring = [p[:, k] for p in self.points] + [self.points[0][:, k]]
            view["payload"].set_data([p[h] for p in ring], [p[2] for p in ring])
            view["trace"].set_data(self.load[h, :k + 1], self.load[2, :k + 1])
            offsets, uv = [], []
            for i in range(self.n):
                quad, point = self.quads[i][:, k], self.points[i][:, k]
                bar = ARM * self.axes_of[i][view["bar"]][[h, 2], k]
                view["quad"][i].set_data([quad[h] - bar[0], quad[h] + bar[0]], [quad[2] - bar[1], quad[2] + bar[1]])
                cable = ([quad[h], point[h]], [quad[2], point[2]])
                slack = bool(self.slack[i][k])
                view["taut"][i].set_data(*(([], []) if slack else cable))
                view["slack"][i].set_data(*(cable if slack else ([], [])))
                offsets.append([quad[h], quad[2]])
                uv.append((THRUST_ARROW * self.axes_of[i][2][h, k], THRUST_ARROW * self.axes_of[i][2][2, k]))
            view["thrust"].set_offsets(offsets)
            view["thrust"].set_UVC([a for a, _ in uv], [b for _, b in uv])
        slack = [str(i + 1) for i in range(self.n) if self.slack[i][k]]
        self.stamp.set_text(f"t = {self.t[k]:6.2f} s" + (f"  slack: cable {', '.join(slack)}" if slack else ""))

    def render(self, k):
        """Row ``k`` as an RGBA image (height x width x 4, uint8); the axes are
        drawn once (the window is fixed: the whole flight fits)."""
        self.draw(k)
        canvas = self.fig.canvas
        if self._background is None:
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        else:
            canvas.restore_region(self._background)
        for artist in self.animated:
            artist.axes.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba()).copy()

    def close(self):
        import matplotlib.pyplot as plt

        plt.close(self.fig)
