"""The cable that goes slack against the rigid rod, cases 4 and 6:
``python benchmarks/cable.py``.

Runs each case through the FMUs (``cosim.simulate``; ``--master python``:
the pure models, the same numbers to the bit) with its overlay, the rigid
rod, and takes from each run's outputs: the slack intervals (the rows whose
``plant.cable_slack`` is set: each flags the step that ends there) and the
quad-payload distance in them, the rod's lowest tension (below 0: it
pushes), the jerks (the steps in which ``plant.cable_energy_lost`` grows,
and by how much), the peak tension, the peak swing and pitch, the case's
metrics and the final position error.  Prints them and stores them in ``benchmarks/cases.json``
under ``cable``, from which ``python benchmarks/cases_report.py`` writes
docs/cable.md's table.  A few seconds.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import sys

import numpy as np  # noqa: E402

import cosim  # noqa: E402
from cases_results import store  # noqa: E402
from common import case_figures_parser  # noqa: E402

CASES = ("case4", "case6")


def intervals(flags):
    """``[(first, last), ...]``: the row indices of each run of true flags."""
    out, start = [], None
    for i, flag in enumerate(flags):
        if flag and start is None:
            start = i
        if not flag and start is not None:
            out.append((start, i - 1))
            start = None
    if start is not None:
        out.append((start, len(flags) - 1))
    return out


def figures(sim):
    """What docs/cable.md's table shows of one run."""
    t = sim.column("time")
    slack = sim.column("plant.cable_slack") > 0.5
    distance, tension = sim.column("plant.cable_distance"), sim.column("plant.cable_tension")
    lost = sim.column("plant.cable_energy_lost")
    slack_intervals = [dict(start_s=float(t[max(a - 1, 0)]), end_s=float(t[b]),
                            min_distance_m=float(distance[max(a - 1, 0):b + 1].min()))
                       for a, b in intervals(slack)]
    jumps = np.flatnonzero(np.diff(lost) > 0) + 1
    jerks = [dict(start_s=float(t[i - 1]), end_s=float(t[i]), energy_j=float(lost[i] - lost[i - 1])) for i in jumps]
    x_ref = sim.case.parameters.get("trajectory", {}).get("x_ref", 0.0)
    lowest = int(np.argmin(tension))
    return dict(slack=slack_intervals, jerks=jerks, peak_tension_n=float(tension.max()),
                peak_swing_deg=float(np.degrees(np.abs(sim.column("plant.phi_l")).max())),
                peak_pitch_deg=float(np.degrees(np.abs(sim.column("plant.theta")).max())),
                min_tension_n=float(tension[lowest]), min_tension_at_s=float(t[lowest]),
                final_x_error_m=float(abs(sim.column("plant.x_Q")[-1] - x_ref)),
                final_z_error_m=float(abs(sim.column("plant.z_Q")[-1])),
                metrics=[[r.label, float(r.value), r.unit, r.bound, r.ok] for r in sim.metrics()])


def main(argv=None):
    parser = case_figures_parser(__doc__.splitlines()[0])
    args = parser.parse_args(argv)
    runs = {}
    for case in CASES:
        sim = cosim.simulate(case, master=args.master)
        for model, run in (("cable", sim), ("rod", sim.overlays()["rigid"])):
            if run.error:
                raise SystemExit(f"{case} with the {model}: {run.error}")
            runs.setdefault(case, {})[model] = figures(run)
            print(case, model, {k: v for k, v in runs[case][model].items() if k != "metrics"})
    if not args.no_store:
        print(f"wrote {store('cable', dict(master=args.master, runs=runs))}")
    return 0


if __name__ == "__main__":
    sys.exit(_entry.run(main))
