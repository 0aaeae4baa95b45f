"""Writing and judging results: CSV files and the cases' metrics."""
from pathlib import Path
from typing import List, NamedTuple, Optional

import numpy as np


class Result(NamedTuple):
    columns: List[str]
    data: np.ndarray  # one row per completed communication point
    error: Optional[str]
    wall_time: float
    messages: List[str]  # everything the FMUs logged, as "instance: status: text"

    @property
    def warnings(self):
        """The logged warnings (the errors are summed up in ``error``)."""
        return [m for m in self.messages if m.split(": ", 2)[1] == "warning"]

    def column(self, name):
        return self.data[:, self.columns.index(name)]


def write_csv(path, columns, data):
    """Write ``data`` with a header of ``columns``.

    ``%.17g`` keeps every double exactly, so equal runs give equal files.
    The file is written whole or not at all (:mod:`quadpayload_util.files`): a full
    disk raises :class:`quadpayload_util.files.WriteError` and leaves no truncated CSV.
    """
    import io

    from quadpayload_util.files import write_text

    # Formatted in memory first: the message of a full disk can then say how
    # much was needed, and the file is one write.
    text = io.StringIO()
    np.savetxt(text, data, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
    return write_text(path, text.getvalue())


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
        reason = getattr(value, "reason", None)  # cosim.cases.NotAvailable: not computable from this run
        if reason is not None:
            lines.append(f"{label:<34} {'n/a':>12}  {unit:<6} {bound:<8} {mark:<3}  ({reason})")
            continue
        lines.append(f"{label:<34} {value:>12.4g}  {unit:<6} {bound:<8} {mark}")
    return "\n".join(lines)
