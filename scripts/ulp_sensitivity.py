"""How far each case's metrics and trajectories move when one input moves by
one ulp: the measurement behind the stored tier's 1e-9 (docs/tests.md,
tests/stored.py).

    python scripts/ulp_sensitivity.py [case ...]      # default: every case, ~15 s

For each case: the run over the pure models (``master="python"``), and the
same with its initial swing (case 1) or the payload's mass (the others)
moved to the next float up; prints each metric's relative move and the
largest move of any trajectory relative to its column's largest value.
"""
import math
import sys

import numpy as np

import cosim
from cosim.cases import CASES, get_case

#: the input moved by one ulp: case 1 releases the swing, the others carry the payload
INPUTS = {"case1": ("plant.phi_l_0", None)}
DEFAULT_INPUT = ("plant.m_l", 0.5)  # the plants' default payload (fmus/plant/README.md)


def moved(case):
    """``(largest relative move of a metric, of a trajectory)`` and the per-metric lines."""
    key, default = INPUTS.get(case, DEFAULT_INPUT)
    instance, name = key.split(".")
    value = float(get_case(case).parameters.get(instance, {}).get(name, default))
    a = cosim.simulate(case, master="python", set={key: value})
    b = cosim.simulate(case, master="python", set={key: math.nextafter(value, math.inf)})
    lines, worst = [], 0.0
    for ra, rb in zip(a.metrics(), b.metrics()):
        if isinstance(ra.value, float) and ra.value:
            rel = abs(ra.value - rb.value) / abs(ra.value)
            worst = max(worst, rel)
            lines.append(f"  {ra.label:<40} {ra.value:<24.17g} moved {rel:.2e}")
    trajectory = 0.0
    for column in a.columns[1:]:
        x, y = np.asarray(a.column(column), float), np.asarray(b.column(column), float)
        trajectory = max(trajectory, float(np.max(np.abs(x - y))) / (float(np.max(np.abs(x))) or 1.0))
    return worst, trajectory, lines


def main(argv=None):
    cases = list(sys.argv[1:] if argv is None else argv) or list(CASES)
    for case in cases:
        worst, trajectory, lines = moved(case)
        print("\n".join(lines))
        print(f"{case}: largest metric move {worst:.2e}, largest trajectory move {trajectory:.2e} of its scale")
    return 0


if __name__ == "__main__":
    sys.exit(main())
