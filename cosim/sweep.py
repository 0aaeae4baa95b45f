"""Monte Carlo and parameter sweeps over a case, on Dask distributed:
``python cosim/sweep.py case1 --runs 1000 --vary plant.m_l=uniform:0.3:0.7``.

The script of the ``cosim.sweeps`` package, whose cli.py describes the
command (``--help``); it stays here, by the other commands, for the path the
README gives.  The sweep itself is ``cosim.sweep(case, vary=...)``
(cosim/api.py), and this module, once imported, is that function too:
importing ``cosim.sweep`` binds the package's attribute ``sweep`` to this
module, so the module is callable and calls it.
"""
import sys

if __package__ in (None, ""):  # run as a script (cosim/ first on sys.path): the installed project is this checkout's
    import checkout

    checkout.guard(__file__)

from cosim.sweeps.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
else:
    import types

    class _Sweep(types.ModuleType):
        def __call__(self, *args, **kwargs):
            from cosim.sweeps.api import sweep

            return sweep(*args, **kwargs)

    sys.modules[__name__].__class__ = _Sweep
