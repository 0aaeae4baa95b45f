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
from pathlib import Path

from cosim.files import write_text
from cosim.master import ConfigurationError
from cosim.options import merge
from cosim.sweeps.plan import Plan, definition
from cosim.sweeps.spec import nested
from cosim.sweeps.store import SWEEP_FILES, Series, SweepLock, Table, check_folder, header_of, row_cells
from cosim.sweeps.worker import RunConfig, Row

#: seconds to wait for a --scheduler to answer (--connect-timeout)
CONNECT_TIMEOUT = 30.0
#: how many times a run may take its worker process down before it is a failed row
WORKER_DEATHS = 3


def _probe_scheduler(address, timeout):
    """A Dask scheduler sends its handshake as soon as a client connects;
    a server that says nothing (an HTTP server, say) would keep Dask's
    client waiting for ever, whatever its timeout.  Raise ConfigurationError
    unless ``address`` (tcp://host:port) answers within ``timeout`` s."""
    import socket

    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
    except (ValueError, TypeError) as error:
        raise ConfigurationError(f"--scheduler {address}: not an address ({error}); give the address the "
                                 "scheduler printed, e.g. tcp://head-node:8786") from None
    if scheme != "tcp":
        return
    try:
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as error:
        raise ConfigurationError(f"--scheduler {address}: cannot connect ({error}); give the address the "
                                 "scheduler printed, e.g. tcp://head-node:8786") from None
    try:
        with socket.create_connection((host, port), timeout=timeout) as connection:
            connection.settimeout(timeout)
            first = connection.recv(1)
    except socket.timeout:
        raise ConfigurationError(f"--scheduler {address}: something listens there but sent nothing in "
                                 f"{timeout:g} s: not a Dask scheduler (--connect-timeout to wait longer)") from None
    except OSError as error:
        raise ConfigurationError(f"--scheduler {address}: cannot connect ({error.strerror or error}); give the "
                                 "address the scheduler printed, e.g. tcp://head-node:8786") from None
    if not first:
        raise ConfigurationError(f"--scheduler {address}: the server there closed the connection: not a Dask scheduler")


def start_client(args):
    import dask
    from distributed import Client, LocalCluster

    timeout = args.connect_timeout
    if args.scheduler:
        _probe_scheduler(args.scheduler, timeout)
        try:
            return Client(args.scheduler, timeout=f"{timeout}s"), None
        except (ValueError, OSError, TimeoutError) as error:  # a malformed address, or nobody listening there
            raise ConfigurationError(f"--scheduler {args.scheduler}: cannot connect ({error}); give the "
                                     "address the scheduler printed, e.g. tcp://head-node:8786") from None
    # Ctrl-C is the client's to handle: the worker processes, started while
    # SIGINT is ignored, keep ignoring it and are closed by the client.
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        # A run that takes its worker down is tried this many times in all,
        # then given up (KilledWorker): see execute.
        with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_DEATHS - 1}):
            cluster = LocalCluster(n_workers=args.workers or os.cpu_count(), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
    finally:
        signal.signal(signal.SIGINT, handler)
    return Client(cluster), cluster


def execute(args, p: Plan):
    """Run the missing runs; return True if every run of the sweep is in the table."""
    from concurrent.futures import CancelledError

    from distributed import as_completed

    sweep, metrics = p.sweep, p.metrics
    out = p.out
    out.mkdir(parents=True, exist_ok=True)
    spec = definition(args, p)
    lock = SweepLock(out)
    progress = table = series = None
    client = cluster = None
    try:
        check_folder(args, out, spec)
        # The copies a killed sweep left (cosim/files.py names them .<stem>-*.tmp<suffix>).
        for name in SWEEP_FILES + ("sweep.png",):
            for stale in out.glob(f".{Path(name).stem}-*.tmp{Path(name).suffix}"):
                stale.unlink(missing_ok=True)
        base = merge(p.case.parameters, p.fixed)
        config = RunConfig(key=json.dumps(spec, sort_keys=True), connections=p.connections, order=p.system.order,
                           algorithm=args.algorithm, stop_time=p.stop_time, case=args.case,
                           whole=args.stop_time is None, record=p.record)
        signal.signal(signal.SIGINT, _interrupted)
        client, cluster = start_client(args)
        # The sweep has started: only now is anything in the folder written.
        write_text(out / "sweep.json", json.dumps(spec, indent=1) + "\n")
        if args.overwrite:  # what the old sweep wrote and this one will not write again
            for stale in ([] if p.record is not None else ["series.h5"]) + ["sweep.png"]:
                (out / stale).unlink(missing_ok=True)
        series = Series(out / "series.h5", p.record, args.resume) if p.record is not None else None
        table = Table(out, header_of(sweep, metrics), metrics, args.resume, sweep.size,
                      valid=None if series is None else (lambda index, cells: series.has(index)))
        if series is not None:
            series.keep(table.done)
        todo = (i for i in range(sweep.size) if i not in table.done)
        files = {}
        for name, path in p.fmus.items():
            data = Path(path).read_bytes()
            files[name] = (Path(path).name, hashlib.sha256(data).hexdigest(), data)

        def ship():
            return {name: (file, digest, client.scatter(data, broadcast=True, hash=False))
                    for name, (file, digest, data) in files.items()}

        shipped = ship()
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        deaths = _allowed_deaths(client)
        # Runs go out in batches, a few per worker in flight: a task per run
        # would cost the scheduler's round trip on every short run.
        batch = max(1, min(16, (sweep.size - len(table.done)) // (8 * workers)))
        if not args.no_progress:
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
            rows = error = None
            if future.status == "finished":
                try:
                    rows = future.result()
                except CancelledError:  # its worker died before the result was fetched
                    pass
            elif future.status == "error":
                error = future.exception()
                if not _worker_died(error):
                    raise error
            future.release()
            if rows is not None:
                record(rows)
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

