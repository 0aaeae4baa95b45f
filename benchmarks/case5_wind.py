"""Cases 5 and 7 over wind seeds: ``python benchmarks/case5_wind.py [--case7]``.

Case 5 (case 2 in a 5 m/s headwind with moderate Dryden turbulence) over
wind seeds 0-19 (``--seeds``) and in the steady wind (turbulence off), per
configuration: the controller as case 5 runs it (``tau_d``, ``tau_trail``,
EKF), the same with the CDKF, the paper's law (``tau_d = 0``), the
integral-action prototype, and the reference that sets the trailing-angle
bounds: the same loop with the true drag force in place of the estimate and
the true swing fed back (``--reference``).  Prints each metric's median
(range) and how many seeds fail its bound.  ``--case7``: case 7 (case 3's
hover in a 5 m/s crosswind) over wind seeds 0-9, with the 3D EKF, the CDKFs,
the estimate off and the same reference.  In-process (benchmarks/pure_models.py,
the FMUs' numbers to 1e-12), ~1 s a run.  Figures, not a test
(``tests/models/test_disturbance.py`` asserts a few seeds).

Every metric row of every run is stored in ``benchmarks/cases.json``
(under ``case5`` or ``case7``, written whole), from which
``python benchmarks/cases_report.py`` generates docs/cases.md's tables.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import sys

import numpy as np  # noqa: E402

from cases_results import store  # noqa: E402
from cosim.cases import get_case  # noqa: E402
from pure_models import COLUMNS, run_inprocess, run_spatial  # noqa: E402
from cosim.results import metrics  # noqa: E402
from fmus.controller.model import PayloadController  # noqa: E402

class IntegralAction(PayloadController):
    """The prototype the force estimate was chosen over: integral action on
    the position errors, ``d_hat = M (ki_x int e_x dt, ki_z int e_z dt)`` in
    place of the estimate (the same feed-forward path, so ``u_x`` gains
    ``-ki_x int e_x``), with conditional integration as its anti-windup: the
    integral stops while the command is saturated.  The gains are ``ki``
    below (``tau_d > 0`` only switches the feed-forward path on)."""

    #: the integral gains (1/s3) the prototype is run with; stable below kp kd (2 along x, 16 along z)
    ki = (0.3, 1.2)

    def _update_disturbance(self, dt, meas):
        if self._saturated:
            return
        reference = self.reference_now  # the reference the last command was computed with
        e_x, e_z = meas[0] - reference[0], meas[1] - reference[3]
        d = self.disturbance.d_hat
        d[0] += self._M * self.ki[0] * e_x * dt
        d[1] += self._M * self.ki[1] * e_z * dt


#: name -> (estimator, controller changes, true force, controller class)
CONFIGURATIONS = {
    "case 5 (EKF, tau_d = 0.05 s, tau_trail = 10 s)": ("ekf", {}, False, PayloadController),
    "CDKF": ("cdkf", {}, False, PayloadController),
    "tau_trail = 0": ("ekf", {"tau_trail": 0.0}, False, PayloadController),
    "tau_d = 0, tau_trail = 0 (the paper's law)": ("ekf", {"tau_d": 0.0, "tau_trail": 0.0}, False, PayloadController),
    "integral action (prototype), ki = 0.3, 1.2 1/s3": ("ekf", {}, False, IntegralAction),
    "reference: true force, true swing": ("truth", {}, True, PayloadController),
}
COLUMN_NAMES = list(COLUMNS) + [f"wind.{n}" for n in ("wind_x", "wind_y", "wind_z")]


def run(seed, estimator="ekf", controller=None, true_force=False, controller_class=PayloadController,
        turbulence=True, wind=None):
    """Case 5's metric rows of one run."""
    case = get_case("case5")
    parameters = {k: dict(v) for k, v in case.parameters.items()}
    parameters["wind"]["noise_seed"] = seed
    parameters["wind"].update(wind or {})
    if not turbulence:
        parameters["wind"]["turbulence_level"] = 0
    parameters["controller"].update(controller or {})
    data = run_inprocess(case.stop_time, parameters, estimator=estimator, wind=True, true_force=true_force,
                         controller_class=controller_class)
    return metrics(case, COLUMN_NAMES, data)


#: case 7's: name -> (estimator, controller changes, true force)
CASE7_CONFIGURATIONS = {
    "case 7 (3D EKF, tau_d = 0.05 s, tau_trail = 10 s)": ("ekf", {}, False),
    "CDKFs": ("cdkf", {}, False),
    "tau_d = 0, tau_trail = 0": ("ekf", {"tau_d": 0.0, "tau_trail": 0.0}, False),
    "reference: true force, true swing": ("truth", {}, True),
}


def run7(seed, estimator="ekf", controller=None, true_force=False, turbulence=True):
    """Case 7's metric rows of one run."""
    case = get_case("case7")
    parameters = {k: dict(v) for k, v in case.parameters.items()}
    parameters["wind"]["noise_seed"] = seed
    if not turbulence:
        parameters["wind"]["turbulence_level"] = 0
    parameters["controller"].update(controller or {})
    columns, data = run_spatial(case.stop_time, parameters, estimator=estimator, wind=True, true_force=true_force)
    return metrics(case, columns, data)


def rows_json(rows):
    """Metric rows as JSON: ``[label, value (None for nan), unit, bound, ok]``."""
    return [[label, None if value != value else float(value), unit, bound, ok] for label, value, unit, bound, ok in rows]


def table(label, runs):
    """Print one configuration: per metric, the median (range) over the runs and the failures."""
    print(f"\n{label} ({len(runs)} run{'s' if len(runs) > 1 else ''})")
    for i, (name, _, unit, bound, _) in enumerate(runs[0]):
        values = np.array([r[i][1] for r in runs])
        fails = sum(r[i][4] is False for r in runs)
        spread = f"{np.median(values):.4g} ({values.min():.4g}-{values.max():.4g})" if len(runs) > 1 \
            else f"{values[0]:.4g}"
        print(f"  {name:<34} {spread:>30} {unit:<6} {bound:<8} {'' if not bound else f'{fails} fail'}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="wind seeds 0..N-1 (default 20)")
    parser.add_argument("--only", choices=list(CONFIGURATIONS), action="append", metavar="CONFIGURATION",
                        help="only these configurations (repeatable)")
    parser.add_argument("--case7", action="store_true", help="case 7 instead, wind seeds 0..N-1 (default 10)")
    parser.add_argument("--no-store", action="store_true", help="print only: leave benchmarks/cases.json as it is")
    args = parser.parse_args(argv)
    stored = {}
    if args.case7:
        seeds = args.seeds if "--seeds" in (sys.argv if argv is None else argv) else 10
        chosen, one = CASE7_CONFIGURATIONS, run7
    else:
        seeds = args.seeds
        chosen = {label: CONFIGURATIONS[label] for label in (args.only or CONFIGURATIONS)}
        one = run
    for label, configuration in chosen.items():
        steady = one(0, *configuration, turbulence=False)
        turbulent = [one(s, *configuration) for s in range(seeds)]
        table(f"{label}, steady wind", [steady])
        table(f"{label}, seeds 0-{seeds - 1}", turbulent)
        sys.stdout.flush()
        stored[label] = dict(steady=rows_json(steady), seeds=[rows_json(r) for r in turbulent])
    if not args.no_store:
        key = "case7" if args.case7 else "case5"
        print(f"wrote {store(key, dict(seeds=seeds, configurations=stored), merge=bool(args.only))}")


if __name__ == "__main__":
    sys.exit(_entry.run(main))
