"""Co-simulation of the quad-payload components: the systems, the cases, the masters.

``import cosim`` loads no FMI library: the pure parts (cases, systems,
metrics, the runner over the pure models) work without fmpy; ``Master``
(fmpy) and ``simulate`` (:mod:`cosim.api`) are loaded when first asked for.
"""
from .cases import CASES, get_case
from .errors import ConfigurationError, CosimError
from .results import Result

__all__ = ["CASES", "get_case", "ConfigurationError", "CosimError", "Master", "Result", "Runner", "simulate",
           "Simulation"]


def __getattr__(name):
    if name == "Master":
        from .master import Master
        return Master
    if name in ("simulate", "Simulation"):  # the API runs run.py's functions, which load fmpy
        from . import api
        return getattr(api, name)
    if name == "Runner":
        from .runner import Runner
        return Runner
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
