"""Monte Carlo and parameter sweeps over a case, on Dask distributed:
``python cosim/sweep.py case1 --runs 1000 --vary plant.m_l=uniform:0.3:0.7``.

Each run is the case through the project's master with some parameters
varied: ``--vary INSTANCE.NAME=SPEC`` with SPEC one of ``uniform:a:b``,
``normal:mean:std``, ``choice:v1,v2,...`` (random, drawn per run) and
``grid:a:b:n`` (grids combine as a full factorial; each grid point gets
``--runs`` random runs, default 1 with grids).  Unless varied explicitly,
every Integer parameter named ``noise_seed`` gets its own value per run,
derived from ``--seed`` and the run's index, so that the sweep is one
reproducible object.  ``--set``, ``--swap``, ``--estimator``, ``--plant``,
``--algorithm``, ``--stop-time`` and ``--fmus`` mean what they mean in run.py.

Writes into ``--out`` (default ``results/sweep-<case>/``): ``runs.csv`` (one
row per run, in index order: the varied values, the seeds, every metric of
the case, whether each bound holds, the wall time and the error of a failed
run), ``sweep.png``, ``sweep.json`` (the sweep's definition, for
``--resume``), ``journal.jsonl`` (each result as it arrived) and, with
``--save-series``, ``series.h5`` (each run's recorded outputs).  Prints the
share of runs that meet every bound and each bound, and the worst run of
each metric with the ``python cosim/run.py`` command that reproduces it.

Runs go to a local cluster of ``--workers`` processes (default: the CPUs) or
to an existing cluster (``--scheduler tcp://host:8786``).  The FMU files reach
the workers as bytes through the cluster, cached per worker process by their
SHA-256; each worker process loads each FMU once and resets its instances
between runs (the master's ``reuse_instances``).  Exit status: 0 when every
run was done (failed runs included, unless all of them failed), 1 when every
run failed, when interrupted after the sweep wrote its sweep.json, when the
cluster lost every worker or when a file could not be written (runs.csv and
the journal then hold whole rows of the runs done), 2 for a bad sweep
specification or a folder this command may not use (another sweep's, a
sweep without --resume or --overwrite, a --resume that is not the sweep's,
a file of the sweep's that is a folder or a FIFO), before anything in the
folder is touched, 130 when interrupted before the sweep started (nothing
ran).  See docs/errors.md, "Exit statuses".
"""
import argparse
import sys

from quadpayload_util import interrupt
from quadpayload_util.files import WriteError
from quadpayload_util.errors import ConfigurationError
from cosim.options import check_known_options
from cosim.run import add_run_options, reproduce_command, spec_of
from cosim.spec import COMMAND_LINE, SweepSpec
from cosim.sweeps.draws import parse_vary
from cosim.sweeps.execution import CONNECT_TIMEOUT, ClusterError


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case", help="a case of cosim/cases.py")
    parser.add_argument("--runs", type=int, default=None,
                        help="random runs (per grid point, with grids); default 1 with grids")
    parser.add_argument("--vary", action="append", default=[], metavar="INSTANCE.NAME=SPEC",
                        help="uniform:a:b, normal:mean:std, choice:v1,v2,... or grid:a:b:n (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws and of the runs' noise seeds (default 0)")
    add_run_options(parser)
    parser.add_argument("--out", default=None, help="output folder (default: results/sweep-<case>)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes of the local cluster (default: the CPUs)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="use an existing Dask cluster, e.g. tcp://head-node:8786")
    parser.add_argument("--save-series", action="store_true", help="keep each run's recorded outputs in series.h5")
    parser.add_argument("--record", metavar="INSTANCE.VARIABLE,...",
                        help="with --save-series: the outputs to keep (default: every output)")
    parser.add_argument("--resume", action="store_true",
                        help="do only the runs missing from --out (the same command: checked against its sweep.json)")
    parser.add_argument("--overwrite", action="store_true",
                        help="start again in an --out that holds a sweep (otherwise refused)")
    parser.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT, metavar="SECONDS",
                        help=f"how long to wait for --scheduler to answer (default {CONNECT_TIMEOUT:g} s)")
    parser.add_argument("--master", choices=("fmpy", "python"), default="fmpy",
                        help="run each run through the FMUs (fmpy, the default) or the pure Python models of the same "
                             "components (python: the same rows, to the bit)")
    parser.add_argument("--no-plot", action="store_true", help="no sweep.png")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    check_known_options(parser, sys.argv[1:] if argv is None else argv)
    return parser.parse_args(argv)


def sweep_spec_of(args):
    """The :class:`cosim.spec.SweepSpec` of the parsed options (the one place
    the sweep's text becomes values): ConfigurationError naming the flag."""
    vary = {}
    for item in args.vary:
        target, distribution = parse_vary(item)
        if target in vary:
            raise ConfigurationError(f"--vary {target}: varied twice")
        vary[target] = distribution
    return SweepSpec(spec_of(args), vary=vary, runs=args.runs, seed=args.seed, workers=args.workers,
                     scheduler=args.scheduler, out=args.out, save_series=args.save_series, resume=args.resume,
                     overwrite=args.overwrite, connect_timeout=args.connect_timeout, progress=not args.no_progress)


def main(argv=None):
    """The command: its exit status (0, 1 or 2, as the module's docstring says).
    The sweep is :func:`cosim.sweep` (cosim/api.py); here are the options,
    the messages and the exit statuses."""
    from cosim.sweeps.api import run_sweep

    args = parse_args(argv)
    try:
        result = run_sweep(sweep_spec_of(args), COMMAND_LINE, reproduce_command)
    except ConfigurationError as error:
        print(f"error: {error.args[0] if error.args else error}", file=sys.stderr)
        return 2
    except WriteError as error:  # a full disk: runs.csv and the journal hold whole rows of the runs done
        if getattr(error, "folder", None) is None:  # not the sweep's own files (building the FMUs)
            raise
        print(f"error: {error}; {error.folder / 'runs.csv'} holds the runs completed before it, and the same "
              "command with --resume does the rest once there is room", file=sys.stderr)
        return 1
    except ClusterError as error:  # the cluster lost every worker: what is done is kept
        print(f"error: {error}; {error.folder / 'runs.csv'} holds the runs completed before it, and the same "
              "command with --resume does the rest", file=sys.stderr)
        return 1
    except KeyboardInterrupt as error:
        if getattr(error, "folder", None) is None:  # before the sweep started
            raise
        print(f"\ninterrupted: {error.folder / 'runs.csv'} holds the completed runs; the same command with --resume "
              "does the rest", file=sys.stderr)
        return 1
    # A Ctrl-C while the summary prints or sweep.png is drawn takes effect
    # once both are done: every run is in runs.csv, and the figure is whole.
    with interrupt.deferred():
        print(result.summary)
        print(f"wall time {result.wall_time:.1f} s")
        if not args.no_plot:
            try:
                print(f"wrote {result.plot()}")
            except WriteError as error:
                print(f"error: {error}", file=sys.stderr)
                return 1
    if interrupt.take():
        print(f"interrupted: {result.folder / 'runs.csv'} holds {len(result.rows)} of {result.size} runs",
              file=sys.stderr)
        return 1
    if result.rows and len(result.failures) == len(result.rows):
        index, why = result.failures[0]
        print(f"error: every run failed (run {index}: {why})", file=sys.stderr)
        return 1
    return 0 if result.complete else 1
