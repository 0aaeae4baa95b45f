"""Parameter declarations and input checks shared by the pure models.

A component declares each parameter once, as a :class:`Parameter` (name,
default, unit, bound, meaning).  The pure model checks its arguments against
those declarations with :func:`check_parameters`, and the FMU adapter turns the
same declarations into FMI variables (``fmus.fmi_slave.parameter_ports``), so a
bound is written in one place only.

The models raise :class:`ModelInputError` with a message that names the
offending quantity and its value; the FMI adapters turn it into an fmi2Error
with that message in the log, and the master shows it to the user.
"""
import math
from typing import NamedTuple, Optional, Tuple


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


#: bound -> (check, FMI ``min``).  FMI 2.0's ``min`` is inclusive, so "> 0"
#: and ">= 0" both declare min = 0; the strict half of "> 0" is the model's.
_BOUNDS = {
    "finite": (require_finite, None),
    "> 0": (require_positive, 0.0),
    ">= 0": (require_nonnegative, 0.0),
}


class Parameter(NamedTuple):
    """One parameter of a component, declared once for the model and its FMU."""
    name: str
    default: object
    unit: Optional[str]
    description: str
    bound: str = "finite"  # a key of _BOUNDS
    type: str = "Real"  # "Real" | "Integer" | "Boolean"
    #: an exclusive upper bound, if any (e.g. a tilt limit below pi/2)
    below: Optional[float] = None
    #: ``(low, high)``, inclusive: where the model is valid (a physical
    #: quantity's defensible range, each component's README says why),
    #: declared as ``min``/``max`` in the modelDescription as well
    range: Optional[Tuple[float, float]] = None

    @property
    def min(self):
        bound = _BOUNDS[self.bound][1]
        if self.range is None:
            return bound
        return self.range[0] if bound is None else max(bound, self.range[0])

    @property
    def max(self):
        return None if self.range is None else self.range[1]

    def check(self, value):
        if self.type != "Boolean":
            _BOUNDS[self.bound][0](self.name, float(value))
        if self.below is not None and not value < self.below:
            raise ModelInputError(f"{self.name} must be < {self.below!r}, got {value!r}")
        check_range(self.name, value, self.range, self.unit)


def check_range(name, value, valid, unit=None):
    """``value`` within the inclusive range ``valid`` (None: any), or
    ModelInputError with the name, the value as given and the range."""
    if valid is None:
        return
    low, high = valid
    if not low <= value <= high:
        unit = f" {unit}" if unit and unit != "1" else ""
        raise ModelInputError(f"{name} = {value!r}{unit} is outside the range the model is valid in, "
                              f"[{low!r}, {high!r}]{unit}")


def check_parameters(declarations, values, what="parameter"):
    """Every declared parameter's value (``values`` over the defaults), each
    checked against its bound; unknown names are refused."""
    known = {p.name: p for p in declarations}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ModelInputError(f"unknown {what}(s): {', '.join(unknown)}; known: {', '.join(known)}")
    checked = {}
    for name, declaration in known.items():
        value = values.get(name, declaration.default)
        declaration.check(value)
        checked[name] = value
    return checked


def defaults(declarations):
    """``{name: default}`` of a declaration table."""
    return {p.name: p.default for p in declarations}
