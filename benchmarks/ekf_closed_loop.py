"""The EKF's closed-loop figures: ``python benchmarks/ekf_closed_loop.py``.

Cases 1 and 2 over noise seeds (default 1-20) with the CDKF and with the EKF
in the loop, then the EKF on plants whose cable length and payload mass
differ from the estimator's and controller's (the controller with its mass
estimate, ``tau_M``), and prints per configuration: the RMS swing-rate
estimation error and the residual swing (case 1: last 10 s; case 2: the worse
of 30-50 s and 90-100 s), mean and worst over the seeds, and whether every
bound of the case held in every seed.  In-process (benchmarks/pure_models.py, the
same numbers as the FMUs to 1e-12): some 440 runs, ~10 minutes.  Figures,
not a test (``tests/cosim/test_ekf_closed_loop.py`` asserts a subset).  The
figures are stored in ``benchmarks/cases.json`` (``ekf_closed_loop``, with
``--q-kappa`` ``ekf_closed_loop_q_kappa_<value>``, with ``--case3``
``ekf_closed_loop_case3``), from which ``cases_report.py`` writes
docs/master.md's table.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import math
import sys

from quadpayload_util.files import write_text  # noqa: E402,F401

import numpy as np  # noqa: E402

from cosim.cases import get_case  # noqa: E402
from pure_models import run_planar, run_spatial  # noqa: E402
from cosim.results import metrics  # noqa: E402
from cases_results import store  # noqa: E402

SWING = {"case1": ("RMS swing, last 10 s",), "case2": ("RMS swing, 30-50 s", "RMS swing, 90-100 s")}
RATE = "RMS swing-rate estimation error"


def evaluate(case_name, estimator, seed, plant=None, controller=None, filter_settings=None):
    """``(rate error, residual swing, every bound held, rows)`` of one run."""
    case = get_case(case_name)
    parameters = {k: dict(v) for k, v in case.parameters.items()}
    parameters.setdefault("plant", {}).update(dict(plant or {}, noise_seed=seed))
    parameters.setdefault("controller", {}).update(controller or {})
    if filter_settings:
        parameters["estimator"] = dict(filter_settings)
    columns, data = run_planar(case.stop_time, parameters, estimator=estimator)
    rows = metrics(case, columns, data)
    value = {label: v for label, v, _, _, _ in rows}
    return value[RATE], max(value[s] for s in SWING[case_name]), all(ok is not False for *_, ok in rows), rows


def summary(case_name, estimator, seeds, plant=None, controller=None, filter_settings=None):
    results = [evaluate(case_name, estimator, s, plant, controller, filter_settings) for s in seeds]
    rate, swing = np.array([r[0] for r in results]), np.array([r[1] for r in results])
    failed = [(s, [label for label, _, _, _, ok in r[3] if ok is False]) for s, r in zip(seeds, results) if not r[2]]
    return rate.mean(), rate.max(), swing.mean(), swing.max(), failed


def case3_summary(estimator, seeds):
    """Case 3 (spatial): mean / worst over seeds of the residual swings and rate errors, and the bounds."""
    case = get_case("case3")
    rows_by_seed = []
    for seed in seeds:
        parameters = {k: dict(v) for k, v in case.parameters.items()}
        parameters["plant"]["noise_seed"] = seed
        columns, data = run_spatial(case.stop_time, parameters, estimator=estimator)
        rows_by_seed.append(metrics(case, columns, data))
    labels = ("RMS phi_l, last 10 s", "RMS theta_l, last 10 s", "RMS phi_l_dot estimation error",
              "RMS theta_l_dot estimation error")
    table = {label: np.array([{r[0]: r[1] for r in rows}[label] for rows in rows_by_seed]) for label in labels}
    held = all(ok is not False for rows in rows_by_seed for *_, ok in rows)
    return table, held


def _figures(r_mean, r_max, s_mean, s_max, failed):
    return dict(rate_mean=float(r_mean), rate_worst=float(r_max), swing_mean=float(s_mean), swing_worst=float(s_max),
                failed=[[seed, labels] for seed, labels in failed])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="noise seeds 1..N (default 20)")
    parser.add_argument("--robust-seeds", type=int, default=20, help="seeds 1..N on the other plants (default 20)")
    parser.add_argument("--tau-M", type=float, default=0.1, help="the controller's mass estimate on the other plants")
    parser.add_argument("--q-kappa", type=float, default=0.0,
                        help="the EKF's q_kappa (> 0: the swing gain estimated; default 0, the FMU's default)")
    parser.add_argument("--case3", type=int, default=0, help="only case 3 (spatial), seeds 1..N, CDKFs and 3D EKF")
    parser.add_argument("--no-store", action="store_true", help="print only: leave benchmarks/cases.json as it is")
    args = parser.parse_args(argv)
    for option, value in (("--seeds", args.seeds), ("--robust-seeds", args.robust_seeds)):
        if value < 1:
            parser.error(f"{option} must be at least 1, got {value}")
    if args.case3 < 0:
        parser.error(f"--case3 must be at least 0 (0: cases 1 and 2), got {args.case3}")
    for option, value in (("--tau-M", args.tau_M), ("--q-kappa", args.q_kappa)):
        if not (math.isfinite(value) and value >= 0):
            parser.error(f"{option} must be a finite number >= 0, got {value!r}")
    if args.case3:
        print(f"case 3, seeds 1-{args.case3}: mean / worst")
        stored = {}
        for estimator in ("cdkf", "ekf"):
            table, held = case3_summary(estimator, range(1, args.case3 + 1))
            print(f"{estimator}: " + "; ".join(f"{label} {v.mean():.3f} / {v.max():.3f}" for label, v in table.items())
                  + f"; bounds {'all held' if held else 'NOT all held'}", flush=True)
            stored[estimator] = dict(held=held, **{label: dict(mean=float(v.mean()), worst=float(v.max()))
                                                   for label, v in table.items()})
        if not args.no_store:
            print(f"wrote {store('ekf_closed_loop_case3', dict(seeds=args.case3, estimators=stored))}")
        return
    seeds = range(1, args.seeds + 1)
    ekf_settings = {"q_kappa": args.q_kappa} if args.q_kappa else None
    header = f"{'configuration':<44} {'rate err mean/worst (rad/s)':>28} {'swing mean/worst (deg)':>24}  bounds"
    print(f"seeds 1-{args.seeds}, measurement noise 0.1 rad std, EKF q_kappa = {args.q_kappa:g}")
    print(header)
    nominal, plants = {}, []
    for case_name in ("case1", "case2"):
        for estimator in ("cdkf", "ekf"):
            r_mean, r_max, s_mean, s_max, failed = summary(case_name, estimator, seeds,
                                                           filter_settings=ekf_settings if estimator == "ekf" else None)
            nominal.setdefault(case_name, {})[estimator] = _figures(r_mean, r_max, s_mean, s_max, failed)
            print(f"{case_name + ', ' + estimator:<44} {r_mean:13.4f} / {r_max:.4f}   {s_mean:11.3f} / {s_max:.3f}  "
                  f"{'all held' if not failed else failed}", flush=True)
    print(f"\nthe EKF on other plants (estimator and controller nominal, controller tau_M = {args.tau_M:g} s), "
          f"seeds 1-{args.robust_seeds}")
    print(header)
    worst = 0.0
    for l in (0.5, 0.75, 1.0):
        for m_l in (0.25, 0.5, 0.8):
            for case_name in ("case1", "case2"):
                r_mean, r_max, s_mean, s_max, failed = summary(
                    case_name, "ekf", range(1, args.robust_seeds + 1), dict(l=l, m_l=m_l), dict(tau_M=args.tau_M),
                    ekf_settings)
                worst = max(worst, s_max)
                plants.append(dict(case=case_name, l=l, m_l=m_l, **_figures(r_mean, r_max, s_mean, s_max, failed)))
                label = f"{case_name}, plant l = {l:g} m, m_l = {m_l:g} kg"
                print(f"{label:<44} {r_mean:13.4f} / {r_max:.4f}   {s_mean:11.3f} / {s_max:.3f}  "
                      f"{'all held' if not failed else failed}", flush=True)
    print(f"worst residual swing on the other plants: {worst:.3f} deg")
    if not args.no_store:
        key = "ekf_closed_loop" if not args.q_kappa else f"ekf_closed_loop_q_kappa_{args.q_kappa:g}"
        entry = dict(seeds=args.seeds, robust_seeds=args.robust_seeds, tau_M=args.tau_M, q_kappa=args.q_kappa,
                     nominal=nominal, plants=plants)
        print(f"wrote {store(key, entry)}")


if __name__ == "__main__":
    sys.exit(_entry.run(main))
