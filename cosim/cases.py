"""The paper's simulation cases, each defined by parameter values alone."""
import math
from typing import Dict, NamedTuple


class Case(NamedTuple):
    title: str
    stop_time: float
    parameters: Dict[str, Dict[str, float]]


CASES = {
    "case1": Case(
        title="Case 1: hover at the origin, payload released at phi_l = 30 deg",
        stop_time=30.0,
        parameters={"plant": {"phi_l_0": math.radians(30.0)}},
    ),
    "case2": Case(
        title="Case 2: cruise at 3 m/s along x from hover, commanded to hover at t = 50 s",
        stop_time=100.0,
        parameters={"controller": {"vx_cruise": 3.0, "t_hover": 50.0}},
    ),
}


def get_case(name):
    try:
        return CASES[name]
    except KeyError:
        raise KeyError(f"unknown case {name!r}; known cases: {', '.join(CASES)}") from None
