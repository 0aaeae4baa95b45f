"""Running the sweep on Dask distributed: the client (a local cluster or
--scheduler, probed first), the runs sent out in batches, the runs that take
their worker down, and Ctrl-C."""
import collections
import hashlib
import itertools
import json
import logging
import os
import signal
import sys
import threading
from pathlib import Path

from quadpayload_util.files import write_text
from quadpayload_util.errors import CosimError
from quadpayload_util.errors import ConfigurationError
from cosim.spec import API
from cosim.options import merge
from cosim.sweeps.plan import Plan, definition
from cosim.sweeps.draws import nested
from cosim.sweeps.store import (SWEEP_FILES, Series, SweepLock, Table, cell_text, check_folder, header_of,
                                row_cells)
from cosim.sweeps.worker import RunConfig, Row

#: seconds to wait for a --scheduler to answer (--connect-timeout)
CONNECT_TIMEOUT = 30.0
#: how many times a run may take its worker process down before it is a failed row
WORKER_DEATHS = 3


def _probe_scheduler(address, timeout, voice=API):
    """A Dask scheduler sends its handshake as soon as a client connects;
    a server that says nothing (an HTTP server, say) would keep Dask's
    client waiting for ever, whatever its timeout.  Raise ConfigurationError
    unless ``address`` (tcp://host:port) answers within ``timeout`` s."""
    import socket

    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
    except (ValueError, TypeError) as error:
        raise ConfigurationError(f"{voice('scheduler')} {address}: not an address ({error}); give the address the "
                                 "scheduler printed, e.g. tcp://head-node:8786") from None
    if scheme != "tcp":
        return
    try:
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as error:
        raise ConfigurationError(f"{voice('scheduler')} {address}: cannot connect ({error}); give the address the "
                                 "scheduler printed, e.g. tcp://head-node:8786") from None
    try:
        with socket.create_connection((host, port), timeout=timeout) as connection:
            connection.settimeout(timeout)
            first = connection.recv(1)
    except socket.timeout:
        raise ConfigurationError(f"{voice('scheduler')} {address}: something listens there but sent nothing in "
                                 f"{timeout:g} s: not a Dask scheduler ({voice('connect_timeout')} to wait longer)") from None
    except OSError as error:
        raise ConfigurationError(f"{voice('scheduler')} {address}: cannot connect ({error.strerror or error}); give the "
                                 "address the scheduler printed, e.g. tcp://head-node:8786") from None
    if not first:
        raise ConfigurationError(f"{voice('scheduler')} {address}: the server there closed the connection: not a Dask scheduler")


def start_client(spec, voice=API):
    import dask
    from distributed import Client, LocalCluster

    timeout = spec.connect_timeout
    if spec.scheduler:
        _probe_scheduler(spec.scheduler, timeout, voice)
        try:
            return Client(spec.scheduler, timeout=f"{timeout}s"), None
        except (ValueError, OSError, TimeoutError) as error:  # a malformed address, or nobody listening there
            raise ConfigurationError(f"{voice('scheduler')} {spec.scheduler}: cannot connect ({error}); give the "
                                     "address the scheduler printed, e.g. tcp://head-node:8786") from None
    # Ctrl-C is the client's to handle: the worker processes must not see
    # SIGINT (the client closes them), and the client must not lose one
    # that comes while the cluster starts.  Ignoring SIGINT here while the
    # workers are spawned would do the first (they inherit the disposition)
    # at the cost of the second.  Blocking it does both: a spawned process
    # inherits the signal mask of the thread that starts it (fork and exec
    # keep it), and that thread is the cluster's event loop, created here
    # while the main thread blocks SIGINT, so it blocks it too, for every
    # worker it starts then or restarts later; the workers keep it blocked
    # from their first instruction, whatever their main module.  The
    # client's own SIGINT stays pending meanwhile and reaches ``held`` the
    # moment the main thread unblocks it.  multiprocessing's resource
    # tracker unblocks SIGINT in the thread that first starts it (after
    # spawning itself with it blocked), which would be the event loop's: it
    # is started first, from here.
    held = []
    # (signals reach the main thread only; pthread_sigmask is POSIX's)
    holds = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
    if holds:
        from multiprocessing import resource_tracker

        resource_tracker.ensure_running()
        handler = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    cluster = None
    try:
        # A run that takes its worker down is tried this many times in all,
        # then given up (KilledWorker): see execute.  The scheduler's HTTP
        # server (its health routes, even without a dashboard) on a free
        # port: on its default 8787 it warns whenever another cluster has it.
        # Dask's own logs stay quiet: what a run's failure means is its row.
        with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_DEATHS - 1}):
            cluster = LocalCluster(n_workers=local_workers(spec.workers, voice), threads_per_worker=1, processes=True,
                                   dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                                   silence_logs=logging.CRITICAL)
        client = Client(cluster)
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    finally:
        if holds:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # runs the handler of a pending SIGINT
            signal.signal(signal.SIGINT, handler)
    if held:
        client.close()
        cluster.close()
        raise KeyboardInterrupt
    return client, cluster


def local_workers(requested, voice=API):
    """The local cluster's worker processes: ``--workers``, at most one per
    CPU (more only share the CPUs, each with an interpreter and the FMUs of
    its own, and a start that takes minutes), with a note when capped;
    default: the CPUs."""
    cpus = os.cpu_count() or 1
    if requested is None:
        return cpus
    if requested > cpus:
        print(f"note: {voice('workers')} {requested}: this machine has {cpus} CPUs; the local cluster starts {cpus} "
              "workers", file=sys.stderr)
        return cpus
    return requested


def execute(p: Plan, voice=API):
    """Run the missing runs; return True if every run of the sweep is in the
    table.  A KeyboardInterrupt leaves with ``started``: whether sweep.json
    was written (before it, nothing in the folder is the sweep's)."""
    state = {"started": False}
    try:
        import dask
        import distributed  # noqa: F401  (its defaults first: leaving the set below would drop them)

        # A local cluster closes for good a worker that has been gone this
        # long when it looks (15 s by default): a run that kills its worker
        # again and again could catch its nanny between two restarts and
        # leave the cluster without workers.  Its nannies restart it instead.
        with dask.config.set({"distributed.deploy.lost-worker-timeout": "1h"}):
            return _execute(p, state, voice)
    except KeyboardInterrupt as error:
        error.started = state["started"]
        raise


def _execute(p, state, voice):
    from concurrent.futures import CancelledError

    from distributed import as_completed

    sweep, metrics = p.sweep, p.metrics
    out = p.out
    out.mkdir(parents=True, exist_ok=True)
    spec, run = p.spec, p.spec.run
    stored = definition(p)
    lock = SweepLock(out)
    progress = table = series = None
    client = cluster = None
    try:
        check_folder(spec, out, stored, voice)
        # The copies a killed sweep left (quadpayload_util/files.py names them .<stem>-*.tmp<suffix>).
        for name in SWEEP_FILES + ("sweep.png",):
            for stale in out.glob(f".{Path(name).stem}-*.tmp{Path(name).suffix}"):
                stale.unlink(missing_ok=True)
        base = merge(p.case.parameters, p.fixed)
        config = RunConfig(key=json.dumps(stored, sort_keys=True), connections=p.connections, order=p.system.order,
                           algorithm=run.algorithm, stop_time=p.stop_time, case=run.case,
                           whole=run.stop_time is None, record=p.record, master=run.master)
        signal.signal(signal.SIGINT, _interrupted)
        client, cluster = start_client(spec, voice)
        # The sweep has started: only now is anything in the folder written.
        write_text(out / "sweep.json", json.dumps(stored, indent=1) + "\n")
        state["started"] = True
        if spec.overwrite:  # what the old sweep wrote and this one will not write again
            for stale in ([] if p.record is not None else ["series.h5"]) + ["sweep.png"]:
                (out / stale).unlink(missing_ok=True)
        series = Series(out / "series.h5", p.record, spec.resume) if p.record is not None else None
        forged = []

        def kept(index, cells):
            """A journal row counts if it holds this sweep's values for its
            run (the values come from the index: a row that contradicts
            them was not written by this sweep) and, with --save-series,
            its series is in series.h5."""
            values = sweep.values(index)
            if cells[1:1 + len(values)] != [cell_text(values[c]) for c in sweep.columns]:
                forged.append(index)
                return False
            return series is None or series.has(index)

        table = Table(out, header_of(sweep, metrics), metrics, spec.resume, sweep.size, valid=kept)
        if forged:
            runs = ", ".join(map(str, forged[:10])) + (f" and {len(forged) - 10} more" if len(forged) > 10 else "")
            print(f"note: {voice('resume')}: {out / 'journal.jsonl'} holds rows of run {runs} whose values are not this "
                  "sweep's for that run: done again", file=sys.stderr)
        if series is not None:
            series.keep(table.done)
        todo = (i for i in range(sweep.size) if i not in table.done)
        files = {}
        for name, path in p.fmus.items():
            data = Path(path).read_bytes()
            files[name] = (Path(path).name, hashlib.sha256(data).hexdigest(), data)

        def ship():
            # To every worker there is; after a worker died there may be none
            # for a moment (the nanny restarts it), and a scatter to none
            # fails: wait for one, and try again if it died meanwhile.
            for attempt in itertools.count(1):
                _wait_for_a_worker(client)
                try:
                    return {name: (file, digest, client.scatter(data, broadcast=True, hash=False))
                            for name, (file, digest, data) in files.items()}
                except (ValueError, OSError, TimeoutError):
                    if attempt == WORKER_DEATHS:
                        raise

        shipped = ship()
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        deaths = _allowed_deaths(client)
        # Runs go out in batches, a few per worker in flight: a task per run
        # would cost the scheduler's round trip on every short run.
        batch = max(1, min(16, (sweep.size - len(table.done)) // (8 * workers)))
        if spec.progress:
            from tqdm import tqdm

            progress = tqdm(total=sweep.size, initial=len(table.done), unit="run", dynamic_ncols=True,
                            file=sys.stderr)

        # By reference (cosim.sweeps.worker.run_batch, never a function of
        # __main__, which a worker cannot import): the workers import it.
        from cosim.sweeps.worker import run_batch as task

        spec_hash = hashlib.sha256(config.key.encode()).hexdigest()[:12]

        tries = collections.Counter()

        def submit(indices, suspect=False):
            runs = [(index, merge(base, nested(sweep.values(index)))) for index in indices]
            tries[indices[0]] += 1  # a key of its own for each try
            future = client.submit(task, config, shipped, runs,
                                   key=f"runs-{spec_hash}-{indices[0]}-{tries[indices[0]]}", pure=False)
            batches[future.key] = (indices, suspect)
            return future

        def next_batch():
            return list(itertools.islice(todo, batch))

        def record(rows):
            for row in rows:
                table.add(row.index, row_cells(sweep, metrics, row))
                if series is not None and row.series is not None:
                    series.add(row.index, row.series)
            if progress is not None:
                progress.update(len(rows))

        # A run whose worker dies (an FMU that aborts the process, say) takes
        # with it the tasks queued on that worker, and the scattered FMU
        # bytes if it held their only copy, so a lost task proves nothing
        # about its own runs.  Its runs become suspects, run one at a time
        # with nothing else in flight: a suspect's death is then its own.
        # WORKER_DEATHS of them and it is a failed row; the others complete.
        batches = {}  # future key -> (indices, suspect)
        suspects = collections.deque()
        died = collections.Counter()
        running = as_completed([])

        def top_up():
            nonlocal shipped
            if suspects:
                if not batches:  # drained: the next suspect, alone
                    if any(f.status != "finished" for _, _, f in shipped.values()):
                        shipped = ship()
                    running.add(submit([suspects.popleft()], suspect=True))
                return
            if any(f.status != "finished" for _, _, f in shipped.values()):
                shipped = ship()
            while len(batches) < 3 * workers:
                indices = next_batch()
                if not indices:
                    return
                running.add(submit(indices))

        top_up()
        for future in running:
            indices, suspect = batches.pop(future.key)
            rows = error = failure = None
            if future.status == "finished":
                try:
                    rows = future.result()
                except CancelledError:  # its worker died before the result was fetched
                    pass
            elif future.status == "error":
                error = future.exception()
                if not _worker_died(error):
                    # Not a death, nor a run's own failure (that is a row
                    # already): the cluster lost what the batch needed, say.
                    # Its runs are tried again alone; alone, a failed row.
                    failure, error = f"{type(error).__name__}: {error}", None
            future.release()
            if rows is not None:
                record(rows)
            elif failure is not None and suspect:
                record([Row(indices[0], 0.0, f"it could not run on a worker: {failure}")])
            elif not suspect:
                suspects.extend(indices)
            else:
                # KilledWorker: the scheduler ran it on a new worker each time it died
                died[indices[0]] += deaths if error is not None and deaths else 1
                if died[indices[0]] < WORKER_DEATHS:
                    suspects.append(indices[0])
                else:
                    record([Row(indices[0], 0.0, f"the worker process died running it, {died[indices[0]]} times")])
            top_up()
    finally:
        if progress is not None:
            progress.close()
        try:
            if table is not None:
                table.close()
        finally:
            try:
                if series is not None:
                    series.close()
            finally:
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()
                lock.release()
    return len(table.done) == sweep.size


class ClusterError(CosimError):
    """The cluster cannot run the sweep's runs any more (no worker left)."""


def _wait_for_a_worker(client, timeout=120.0):
    """Until the scheduler has a worker (the scheduler's own list: a local
    cluster's wait_for_workers reads the cluster's, which lags behind its
    restarted workers)."""
    import time

    deadline = time.monotonic() + timeout
    while not client.scheduler_info().get("workers"):
        if time.monotonic() > deadline:
            raise ClusterError(f"no worker has joined the cluster in {timeout:g} s (a run that takes its worker "
                               "down, and a worker that does not come back)")
        time.sleep(0.1)


def _allowed_deaths(client):
    """How many times the scheduler lets a task take its worker down (its
    allowed-failures + 1), or None if it will not say."""
    try:
        return 1 + int(client.run_on_scheduler(_scheduler_allowed_failures))
    except Exception:  # an older or locked-down scheduler: the message says less
        return None


def _scheduler_allowed_failures(dask_scheduler=None):
    return dask_scheduler.allowed_failures


def _worker_died(error):
    from distributed import KilledWorker

    return isinstance(error, KilledWorker)


def _interrupted(signum, frame):
    """Ctrl-C: closing a cluster in the middle of transfers makes Dask log
    the connections it breaks; the message that matters is the client's."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    raise KeyboardInterrupt

