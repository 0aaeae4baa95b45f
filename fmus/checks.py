"""Parameter and input checks shared by the pure models.

The models raise :class:`ModelInputError` with a message that names the
offending quantity and its value; the FMI adapters turn it into an fmi2Error
with that message in the log, and the master shows it to the user.
"""
import math


class ModelInputError(ValueError):
    """A parameter, initial value or input that the model cannot accept."""


def require_finite(name, value):
    if not math.isfinite(value):
        raise ModelInputError(f"{name} must be finite, got {value!r}")


def require_positive(name, value):
    require_finite(name, value)
    if not value > 0.0:
        raise ModelInputError(f"{name} must be > 0, got {value!r}")


def require_nonnegative(name, value):
    require_finite(name, value)
    if not value >= 0.0:
        raise ModelInputError(f"{name} must be >= 0, got {value!r}")
