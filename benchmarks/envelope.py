"""Case 5's envelope from two sweeps over the mean headwind: ``python benchmarks/envelope.py ON OFF``.

``ON`` and ``OFF`` are the ``runs.csv`` of

    python cosim/sweep.py case5 --vary wind.mean_speed=grid:0:10:11 --runs 10 --out results/envelope-on
    python cosim/sweep.py case5 --vary wind.mean_speed=grid:0:10:11 --runs 10 --out results/envelope-off \\
        --set controller.tau_d=0 --set controller.tau_trail=0

Prints per wind speed and sweep: the runs that meet every bound, the worst
final position error, peak altitude error and swing about the trailing
angle (90-100 s), and the runs whose tilt command reached its 30 deg limit
(the thrust never nears its 30 N); writes ``envelope.png`` beside ``ON``,
and stores the figures per wind speed, with each sweep's definition (its
sweep.json), in ``benchmarks/cases.json`` under ``envelope``, from which
``python benchmarks/cases_report.py`` generates docs/cases.md's table.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import csv
import json
import math
from collections import defaultdict
from pathlib import Path

from cases_results import store  # noqa: E402

TILT_LIMIT = math.degrees(math.radians(30.0))  # the controller's default theta_max, deg
COLUMNS = {"x": "|x_Q - 150 m| at end", "z": "peak |z_Q|", "swing": "RMS swing about trail, 90-100 s",
           "swing_cruise": "RMS swing about trail, 30-50 s", "tilt": "peak |theta_d| (tilt limit 30 deg)",
           "u1": "peak u1 (thrust limit 30 N)"}


def by_speed(path):
    """wind speed -> list of rows (dicts of floats, 'all ok' as bool)."""
    out = defaultdict(list)
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            values = {key: float(row[name]) for key, name in COLUMNS.items()}
            values["ok"] = row["all ok"].lower() == "true"
            out[float(row["wind.mean_speed"])].append(values)
    return dict(sorted(out.items()))


def summary(runs):
    return {"ok": sum(r["ok"] for r in runs), "n": len(runs),
            **{k: max(r[k] for r in runs) for k in COLUMNS},
            "tilt_limited": sum(r["tilt"] >= TILT_LIMIT - 1e-9 for r in runs)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("on", type=Path)
    parser.add_argument("off", type=Path)
    parser.add_argument("--no-store", action="store_true", help="print only: leave benchmarks/cases.json as it is")
    args = parser.parse_args(argv)
    sweeps = {"tau_d on": by_speed(args.on), "tau_d off": by_speed(args.off)}
    print(f"{'wind':>5}  " + "  ".join(f"{label:^58}" for label in sweeps))
    print(f"{'m/s':>5}  " + "  ".join(f"{'all ok':>6} {'x end':>7} {'peak z':>7} {'swing':>6} {'swing':>6} "
                                       f"{'tilt':>5} {'at lim':>6} {'u1':>5}" for _ in sweeps))
    table = {label: {v: summary(runs) for v, runs in s.items()} for label, s in sweeps.items()}
    for v in table["tau_d on"]:
        cells = []
        for label in sweeps:
            m = table[label][v]
            cells.append(f"{m['ok']:>3}/{m['n']:<2} {m['x']:7.3f} {m['z']:7.3f} {m['swing_cruise']:6.2f} "
                         f"{m['swing']:6.2f} {m['tilt']:5.1f} {m['tilt_limited']:>6} {m['u1']:5.1f}")
        print(f"{v:5.1f}  " + "  ".join(cells))
    print("(worst of each wind speed's runs: x end, peak z in m; swing about the trailing angle 30-50 s and "
          "90-100 s, peak tilt command in deg; runs with the tilt command at 30 deg; peak u1 in N)")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(4, 1, figsize=(7, 10), sharex=True)
    for i, (label, t) in enumerate(table.items()):
        v = list(t)
        axes[0].plot(v, [t[s]["ok"] / t[s]["n"] for s in v], "o-", color=f"C{i}", label=label)
        axes[1].semilogy(v, [t[s]["x"] for s in v], "o-", color=f"C{i}", label=label)
        axes[2].plot(v, [t[s]["swing"] for s in v], "o-", color=f"C{i}", label=label + ", 90-100 s")
        axes[2].plot(v, [t[s]["swing_cruise"] for s in v], "s--", color=f"C{i}", label=label + ", 30-50 s")
        axes[3].plot(v, [t[s]["tilt_limited"] / t[s]["n"] for s in v], "o-", color=f"C{i}", label=label)
    axes[1].axhline(0.2, color="k", lw=0.8, ls=":")
    axes[2].axhline(2.5, color="k", lw=0.8, ls=":")
    axes[2].axhline(5.4, color="k", lw=0.8, ls=":")
    for ax, ylabel in zip(axes, ("share meeting every bound", "worst |x_Q - 150 m| at end (m)",
                                 "worst RMS swing about trail (deg)", "share at the tilt limit")):
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("mean headwind (m/s), moderate turbulence")
    axes[0].set_title("Case 5's envelope: 10 runs per wind speed")
    fig.tight_layout()
    out = args.on.parent / "envelope.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    if not args.no_store:
        definitions = {label: json.loads((path.parent / "sweep.json").read_text())
                       for label, path in (("tau_d on", args.on), ("tau_d off", args.off))}
        stored = {label: [dict(speed=v, **m) for v, m in t.items()] for label, t in table.items()}
        print(f"wrote {store('envelope', dict(sweeps=stored, definitions=definitions))}")


if __name__ == "__main__":
    raise SystemExit(_entry.run(main))
