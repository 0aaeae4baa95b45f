"""Co-simulation of the quad-payload components: the systems, the cases, the masters.

A run is a :class:`RunSpec` and a sweep a :class:`SweepSpec` (values: the
distributions :class:`Uniform`, :class:`Normal`, :class:`Choice`,
:class:`Grid`); ``simulate(spec)`` and ``sweep(spec)`` run them.

``import cosim`` loads neither numpy nor an FMI library: the pure parts (cases, systems,
metrics, the runner over the pure models) work without fmpy; ``Master``
(fmpy), ``simulate`` (:mod:`cosim.api`) and ``sweep`` (:mod:`cosim.sweeps.api`) are loaded when first
asked for.  ``cosim.sweep`` is the function; ``cosim/sweep.py`` is the
sweep's command, not a module (importing it is refused: see it).
"""
from quadpayload_util.errors import ConfigurationError, CosimError
from .spec import Choice, Grid, Normal, RunSpec, SweepSpec, Uniform

__all__ = ["CASES", "get_case", "ConfigurationError", "CosimError", "Master", "Result", "Runner", "RunSpec",
           "SweepSpec", "Uniform", "Normal", "Choice", "Grid", "simulate", "Simulation", "sweep", "SweepResult"]


def __getattr__(name):
    # The cases and results load numpy: not before a command's entry
    # (cosim/cli.py) holds Ctrl-C, which it does once this package is
    # imported; from a user's script, the imports below hold it themselves.
    from quadpayload_util.interrupt import held

    with held():
        return _load(name)


def _load(name):
    if name in ("CASES", "get_case"):
        from . import cases
        return getattr(cases, name)
    if name == "Result":
        from .results import Result
        return Result
    if name == "Master":
        from .master import Master
        return Master
    if name in ("simulate", "Simulation"):  # the API loads fmpy when it runs
        from . import api
        return getattr(api, name)
    if name in ("sweep", "SweepResult"):
        from .sweeps import api as sweeps_api
        return getattr(sweeps_api, name)
    if name == "Runner":
        from .runner import Runner
        return Runner
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
