"""Writing and judging results: CSV files and the cases' metrics."""
from pathlib import Path

import numpy as np


def write_csv(path, columns, data):
    """Write ``data`` with a header of ``columns``.

    ``%.17g`` keeps every double exactly, so equal runs give equal files.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")


def read_csv(path):
    """Return ``(columns, data)`` of a CSV written by :func:`write_csv`."""
    with open(path) as f:
        columns = f.readline().strip().split(",")
        rest = f.read()
    if not rest.strip():  # a run that failed before its first step
        return columns, np.empty((0, len(columns)))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return columns, data


def metrics(case, columns, data, whole=True):
    """The case's numbers beside the bounds it must meet (see
    :mod:`cosim.cases`): a list of ``(label, value, unit, bound_text, ok)``;
    ``ok`` is None without a bound.  ``whole`` false: the run stopped before
    the case's end, judged by the generic metrics."""
    from cosim.cases import case_metrics

    return [(m.label, value, m.unit, m.bound_text, ok) for m, value, ok in case_metrics(case, columns, data, whole)]


def format_metrics(rows, extra=()):
    lines = [f"{'metric':<34} {'value':>12}  {'unit':<6} {'bound':<8} ok"]
    for label, value, unit, bound, ok in list(rows) + list(extra):
        mark = "" if ok is None else ("yes" if ok else "NO")
        lines.append(f"{label:<34} {value:>12.4g}  {unit:<6} {bound:<8} {mark}")
    return "\n".join(lines)
