"""Monte Carlo and parameter sweeps over a case, on Dask distributed; the
command is ``python cosim/sweep.py`` (``cli.main``), described in cli.py.

One module per concern, each importing only those before it:

- ``spec``: what each ``--vary`` means and what every run is, from its index;
- ``worker``: one run on a worker (what Dask imports there by reference);
- ``store``: the sweep's folder (runs.csv, the journal, series.h5, its lock);
- ``plan``: the command line checked before any worker starts, and sweep.json;
- ``execution``: the Dask client, the batches, the worker deaths and Ctrl-C;
- ``report``: the summary printed at the end and sweep.png;
- ``api``: ``cosim.sweep()``, what the command line runs;
- ``cli``: the command line and its exit statuses.

Nothing is re-exported here: import a name from the module that defines it
(and the package's import loads nothing, so a worker that unpickles a task
loads only ``worker`` and what it needs).
"""
