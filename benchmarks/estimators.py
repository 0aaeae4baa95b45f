"""Each estimator in the loop of cases 1 and 2, default seed:
``python benchmarks/estimators.py``.

Runs ``cosim.simulate(case, estimator=...)`` for the CDKF, the ESO and the
EKF through the FMUs (``--master``, default ``fmpy``; ``python``: the pure
models, the FMUs' numbers to the bit, as ``tests/cosim/test_runner.py`` shows), prints
each run's metrics and stores them in ``benchmarks/cases.json`` under
``estimators``, from which ``python benchmarks/cases_report.py`` writes
docs/master.md's table (``python cosim/run.py case1 --compare-estimators``
prints the same figures).  A few seconds.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import sys

import cosim  # noqa: E402
from cases_results import store  # noqa: E402
from common import case_figures_parser  # noqa: E402

CASES = ("case1", "case2")
ESTIMATORS = ("cdkf", "eso", "ekf")


def main(argv=None):
    parser = case_figures_parser(__doc__.splitlines()[0])
    args = parser.parse_args(argv)
    runs = {}
    for case in CASES:
        for estimator in ESTIMATORS:
            sim = cosim.simulate(case, estimator=estimator, master=args.master)
            if sim.error:
                raise SystemExit(f"{case} with the {estimator}: {sim.error}")
            rows = [[row.label, float(row.value), row.unit, row.bound, row.ok] for row in sim.metrics()]
            runs.setdefault(case, {})[estimator] = rows
            print(f"{case} {estimator}: " + ", ".join(f"{label} {value:.4g} {unit}" for label, value, unit, _, _ in rows))
    if not args.no_store:
        print(f"wrote {store('estimators', dict(master=args.master, order=list(ESTIMATORS), runs=runs))}")
    return 0


if __name__ == "__main__":
    sys.exit(_entry.run(main))
