"""Writing and judging results: output folders, CSV files and the cases' metrics."""
import tempfile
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


class OutputError(ValueError):
    """An output folder or file that cannot be created or written."""


def _folder_problem(folder):
    """Why ``folder`` cannot be created or take a new file, or None.  Nothing
    is created: a probe file goes into the nearest folder that exists and is
    removed at once (a refused run leaves no empty folder behind)."""
    try:
        return _probe_folder(folder)
    except OSError as error:  # a name too long for the file system, say: stat() itself fails
        return f"cannot be used ({(error.strerror or str(error)).lower()})"


def _probe_folder(folder):
    if folder.exists() and not folder.is_dir():
        return "not a folder"
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        return f"cannot be created ({existing} is not a folder)"
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        return f"cannot be {'written' if existing == folder else 'created'} ({error.strerror or error})"
    return None


def output_folder(path, option="--out"):
    """``path`` as a folder that exists and takes a new file, or can be
    created.  The command-line tools call it before any work, so that a bad
    output option is one message (and exit status 2) instead of a traceback
    after the run; raises :class:`OutputError` naming ``option`` and ``path``."""
    path = Path(path)
    problem = _folder_problem(path)
    if problem:
        raise OutputError(f"{option} {path}: {problem}")
    return path


def output_file(path, option="--out"):
    """``path`` as a file that can be written: its folder as in
    :func:`output_folder`, and an existing file must be a file that opens for
    appending (which changes nothing); raises :class:`OutputError`."""
    path = Path(path)
    problem = _folder_problem(path.parent)
    if problem:
        raise OutputError(f"{option} {path}: its folder {path.parent} {problem}")
    if path.is_dir():
        raise OutputError(f"{option} {path}: a folder, not a file")
    if path.exists():
        try:
            with open(path, "a"):
                pass
        except OSError as error:
            raise OutputError(f"{option} {path}: cannot be written ({error.strerror or error})") from None
    return path


def write_csv(path, columns, data):
    """Write ``data`` with a header of ``columns``.

    ``%.17g`` keeps every double exactly, so equal runs give equal files.
    The file is written whole or not at all (:mod:`cosim.files`): a full
    disk raises :class:`cosim.files.WriteError` and leaves no truncated CSV.
    """
    import io

    from cosim.files import write_text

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
