"""A component's interface as data: its FMI variables (:class:`Port`) and their SI units.

Plain Python (no FMI): the component models declare their ports here, the
generic adapter (``fmus/fmi_slave.py``) registers them with pythonfmu, and the
runner over the pure models (``cosim/runner.py``) wires them.
"""
from typing import NamedTuple, Optional, Tuple

#: SI units used by the components, as FMI 2.0 BaseUnit exponents.
UNITS = {
    "m": dict(m="1"), "m/s": dict(m="1", s="-1"), "m/s2": dict(m="1", s="-2"),
    "rad": dict(rad="1"), "rad/s": dict(rad="1", s="-1"), "rad/s2": dict(rad="1", s="-2"),
    "rad2": dict(rad="2"), "rad2/s2": dict(rad="2", s="-2"), "rad2/s3": dict(rad="2", s="-3"),
    "N": dict(kg="1", m="1", s="-2"), "N.m": dict(kg="1", m="2", s="-2"),
    "kg": dict(kg="1"), "kg.m2": dict(kg="1", m="2"), "s": dict(s="1"), "J": dict(kg="1", m="2", s="-2"),
    "1/s": dict(s="-1"), "1/s2": dict(s="-2"), "1": dict(), "m2": dict(m="2"), "kg/m3": dict(kg="1", m="-3"),
}


class Port(NamedTuple):
    """One FMI variable: its name, causality, default, unit and meaning."""
    name: str
    causality: str  # "parameter" | "input" | "output"
    start: object
    unit: Optional[str]
    description: str
    type: str = "Real"  # "Real" | "Integer" | "Boolean"
    min: Optional[float] = None
    #: outputs: the inputs they depend on directly.  Ours change only in a
    #: step or at initialization, never when an input is set: ``()``.
    depends_on: Optional[Tuple[str, ...]] = None
    #: the largest value the model is valid for (FMI's inclusive ``max``)
    max: Optional[float] = None

    @property
    def variability(self):
        """As the generic adapter declares it: parameters fixed, Reals continuous, the rest discrete."""
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"


def parameter_ports(declarations):
    """The FMI parameters of a component's :class:`~fmus.checks.Parameter`
    table: the same names, defaults, units, bounds and meanings the model checks."""
    return tuple(Port(p.name, "parameter", float(p.default) if p.type == "Real" else p.default, p.unit,
                      p.description, type=p.type, min=p.min, max=p.max) for p in declarations)


