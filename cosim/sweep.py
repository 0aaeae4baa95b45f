"""Monte Carlo and parameter sweeps over a case, on Dask distributed:
``python cosim/sweep.py case1 --runs 1000 --vary plant.m_l=uniform:0.3:0.7``.

The script of the ``cosim.sweeps`` package, whose cli.py describes the
command (``--help``); it stays here, by the other commands, for the path the
README gives.  The sweep itself is ``cosim.sweep(case, vary=...)``
(cosim/api.py), and this module, once imported, is that function too:
importing ``cosim.sweep`` binds the package's attribute ``sweep`` to this
module, so the module is callable and calls it.
"""
import signal as _signal

# the sweep's worker processes, spawned, run this script's top as
# __mp_main__, with SIGINT blocked (cosim/sweeps/execution.py, start_client:
# the client closes them); ignored too, should anything unblock it
if __name__ == "__mp_main__":
    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)

if __name__ == "__main__":  # hold Ctrl-C from the first line on, as run.py does (cosim/interrupt.py)

    _EARLY_SIGINT = []
    _signal.signal(_signal.SIGINT, lambda signum, frame: _EARLY_SIGINT.append(signum))

import sys  # noqa: E402

if __package__ in (None, ""):  # run as a script (cosim/ first on sys.path): the installed project is this checkout's
    import checkout

    checkout.guard(__file__)

if __name__ == "__main__":
    from cosim import interrupt

    interrupt.install(_EARLY_SIGINT)

from cosim.sweeps.cli import main  # noqa: E402

if __name__ == "__main__":
    # a Ctrl-C before the sweep's folder holds its definition: nothing ran, status 130
    sys.exit(interrupt.run_main(main, message="interrupted before the sweep started"))
else:
    import types

    class _Sweep(types.ModuleType):
        def __call__(self, *args, **kwargs):
            from cosim.sweeps.api import sweep

            return sweep(*args, **kwargs)

    sys.modules[__name__].__class__ = _Sweep
