"""Monte Carlo and parameter sweeps over a case, on Dask distributed:
``python cosim/sweep.py case1 --runs 1000 --vary plant.m_l=uniform:0.3:0.7``.

The script of the ``cosim.sweeps`` package, whose cli.py describes the
command (``--help``); it stays here, by the other commands, for the path the
README gives.  It is a script only: the sweep from Python is the function
``cosim.sweep(case, vary=...)`` (cosim/sweeps/api.py), and importing this
file as the module ``cosim.sweep`` is refused, because the import would bind
the package's attribute ``sweep`` to the module in place of that function.
"""
# the command's start (quadpayload_util/entry.py); the sweep's worker processes,
# spawned, run this script's top as __mp_main__: there SIGINT is ignored from
# the first line (the client closes them; cosim/sweeps/execution.py, start_client)
if __name__ in ("__main__", "__mp_main__"):
    import _entry

    _entry.start(__file__, ignore_sigint=__name__ == "__mp_main__")
else:
    raise ImportError("cosim/sweep.py is the sweep's command (python cosim/sweep.py, quadpayload sweep), not a "
                      "module: from Python call cosim.sweep(case, vary=...)")

import sys  # noqa: E402

#: what cosim/sweeps/execution.py reads of the main script: its workers ignore SIGINT from their first line
IGNORES_SIGINT_IN_WORKERS = True

from cosim.sweeps.cli import main  # noqa: E402

if __name__ == "__main__":
    # a Ctrl-C before the sweep's folder holds its definition: nothing ran, status 130
    sys.exit(_entry.run(main, message="interrupted before the sweep started"))
