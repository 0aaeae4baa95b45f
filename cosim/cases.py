"""The paper's simulation cases, each defined by parameter values alone."""
import math
from typing import Dict, NamedTuple


class Case(NamedTuple):
    title: str
    stop_time: float
    parameters: Dict[str, Dict[str, float]]
    system: str = "planar"  # a key of cosim.system.SYSTEMS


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
    "case3": Case(
        title="Case 3: hover, payload released at theta_l = 20 deg, phi_l = 30 deg (3D plant and controller)",
        stop_time=30.0,
        parameters={"plant": {"theta_l_0": math.radians(20.0), "phi_l_0": math.radians(30.0)}},
        system="spatial",
    ),
}


def get_case(name):
    try:
        return CASES[name]
    except KeyError:
        raise KeyError(f"unknown case {name!r}; known cases: {', '.join(CASES)}") from None
