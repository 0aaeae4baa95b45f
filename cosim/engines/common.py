"""What both engines' runners share: the errors and the argument checks."""
from pathlib import Path

import numpy as np

from cosim import validate


class EngineError(RuntimeError):
    """An engine could not load or run the SSP; ``data`` holds the rows it completed."""

    def __init__(self, message, columns=None, data=None, interrupted=False):
        super().__init__(message)
        self.columns = columns
        self.data = data
        #: Ctrl-C stopped the run between two steps (not a failure of the engine)
        self.interrupted = interrupted


class LibcosimError(EngineError):
    pass


class EcosError(EngineError):
    pass


_ERRORS = {"libcosim": LibcosimError, "ecos": EcosError}


def _stop_if_interrupted(error, t, columns=None, data=None):
    """Between two steps: end the run if Ctrl-C arrived (quadpayload_util/interrupt.py)."""
    from quadpayload_util import interrupt

    if interrupt.pending():
        raise error(f"interrupted at t = {t:g} s", columns, data, interrupted=True)


def _steps(stop_time, step_size, error):
    try:
        return validate.number_of_steps(0.0, stop_time, step_size)
    except ValueError as failure:
        raise error(str(failure)) from None


def _nanoseconds(step_size):
    """libcosim's clock counts integer nanoseconds."""
    step_ns = int(round(step_size * 1e9))
    if step_ns <= 0 or abs(step_ns - step_size * 1e9) > 1e-3:
        raise LibcosimError(f"step size {step_size!r} s is not a whole number of nanoseconds (libcosim's clock)")
    return step_ns


def _existing(ssp_path, error):
    path = Path(ssp_path)
    if not path.is_file():
        raise error(f"no such SSP file: {path}")
    return path.resolve()


def _check_finite(engine, error, columns, data, row, unrecorded=()):
    """Raise if an output of ``row`` is not finite, except the columns
    ``unrecorded`` (libcosim's booleans at t = 0, which are NaN by design)."""
    bad = ~np.isfinite(data[row, 1:])
    for column in unrecorded:
        bad[column - 1] = False
    if bad.any():
        names = [columns[1 + i] for i in np.flatnonzero(bad)]
        raise error(f"{engine}: non-finite output at t = {data[row, 0]:.6g} s: {', '.join(names[:6])}"
                    + (" ..." if len(names) > 6 else ""), columns, data[:row + 1].copy())
