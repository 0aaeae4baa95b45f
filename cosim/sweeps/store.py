"""The sweep's folder: runs.csv and journal.jsonl (Table), series.h5
(Series), the folder's lock and what it may hold against --resume and
--overwrite (SweepLock, check_folder), and reading the table back."""
import csv
import io
import json
import math
import os
from pathlib import Path

import numpy as np

from quadpayload_util.files import WriteError, append_line, atomic_path, copy_file, write_text
from quadpayload_util.errors import ConfigurationError
from cosim.options import value_text
from cosim.spec import API

#: a cell of runs.csv: integers and booleans as such, reals exactly (repr)
cell_text = value_text


class Table:
    """runs.csv in index order (a reorder buffer holds runs that arrive
    early) and journal.jsonl, every result as it arrives (for --resume).

    Both grow by whole lines, each one ``write`` (quadpayload_util/files.py,
    ``append_line``): a reader finds complete rows, and a crash leaves at
    most the last line cut short, which --resume drops and does again.
    ``done``: the runs already in the journal (--resume), ``valid(index,
    cells)`` tells which of them still count."""

    def __init__(self, out, header, metrics, resume, size, valid=None):
        self.csv_path, self.journal_path = out / "runs.csv", out / "journal.jsonl"
        self.header, self.metrics = header, metrics
        self.pending, self.next = {}, 0
        self.done = set()
        records = read_journal(self.journal_path, size, len(header)) if resume else []
        for index, cells in records:
            if valid is None or valid(index, cells):
                self.pending[index] = cells
                self.done.add(index)
        # The journal is rewritten with what is kept (a truncated last line
        # dropped), whole, then appended to; runs.csv is rebuilt from it.
        write_text(self.journal_path, "".join(json.dumps(dict(index=i, cells=self.pending[i])) + "\n"
                                              for i in sorted(self.pending)))
        write_text(self.csv_path, self._line(header))
        self.csv = os.open(self.csv_path, os.O_WRONLY | os.O_APPEND)
        self.journal = os.open(self.journal_path, os.O_WRONLY | os.O_APPEND)
        self._flush_in_order()

    @staticmethod
    def _line(cells):
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(cells)
        return buffer.getvalue()

    def add(self, index, cells):
        append_line(self.journal, json.dumps(dict(index=index, cells=cells)), self.journal_path, sync=False)
        self.done.add(index)
        self.pending[index] = cells
        self._flush_in_order()

    def _flush_in_order(self):
        while self.next in self.pending:
            append_line(self.csv, self._line(self.pending.pop(self.next))[:-1], self.csv_path, sync=False)
            self.next += 1

    def close(self):
        """Write every completed run, in index order (with gaps if the sweep
        was interrupted), so that runs.csv holds all of them."""
        try:
            for index in sorted(self.pending):
                append_line(self.csv, self._line(self.pending[index])[:-1], self.csv_path, sync=False)
            self.pending.clear()
            for fd in (self.csv, self.journal):
                os.fsync(fd)
        finally:
            os.close(self.csv)
            os.close(self.journal)


class JournalError(ConfigurationError):
    """journal.jsonl holds a line --resume cannot trust."""


def read_journal(path, size, width):
    """The ``(index, cells)`` of each line of the journal; a last line
    without its newline (what a crash in the middle of a write leaves) is
    dropped, to be done again; any other bad line is refused with its
    number, since it was not written by a sweep of this definition."""
    if not os.path.lexists(path):
        return []
    data = read_regular(path, "--resume")
    lines = data.split(b"\n")
    if lines[-1] != b"":
        lines = lines[:-1]  # cut short by a crash: done again
    else:
        lines = lines[:-1]
    records = []
    for number, line in enumerate(lines, start=1):
        where = f"{path}, line {number}"
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise JournalError(f"{where}: not a JSON record ({error.msg if hasattr(error, 'msg') else error}); "
                               "the journal is not this sweep's: start again with --overwrite") from None
        except RecursionError:
            raise JournalError(f"{where}: not a JSON record (nested too deeply); the journal is not this "
                               "sweep's: start again with --overwrite") from None
        index = record.get("index") if isinstance(record, dict) else None
        cells = record.get("cells") if isinstance(record, dict) else None
        if type(index) is not int:
            raise JournalError(f"{where}: the index {index!r} is not a whole number; start again with --overwrite")
        if not 0 <= index < size:
            raise JournalError(f"{where}: run {index} is not a run of this sweep (0 to {size - 1}); "
                               "start again with --overwrite")
        if not (isinstance(cells, list) and len(cells) == width and all(isinstance(c, str) for c in cells)):
            raise JournalError(f"{where}: run {index}'s row is not {width} text cells; start again with --overwrite")
        if cells[0] != str(index):
            raise JournalError(f"{where}: run {index}'s row says it is run {cells[0]!r}")
        records.append((index, cells))
    return records


def row_cells(sweep, metrics, row):
    """The cells of a Row in runs.csv: the run's values, metrics, bounds held, wall time and error."""
    values = sweep.values(row.index)
    cells = [str(row.index)] + [cell_text(values[c]) for c in sweep.columns]
    bounded = [m for m in metrics if m.bound is not None]
    if row.metrics is None:
        cells += ["nan"] * len(metrics) + [""] * len(bounded) + ["false"]
    else:
        by_metric = dict(zip(metrics, row.metrics))
        cells += [cell_text(v) for v in row.metrics]
        oks = [bool(not math.isnan(by_metric[m]) and m.holds(by_metric[m])) for m in bounded]
        cells += [cell_text(ok) for ok in oks] + [cell_text(not row.error and all(oks))]
    return cells + [f"{row.wall:.6f}", row.error]


def header_of(sweep, metrics):
    return (["index"] + sweep.columns + [m.label for m in metrics]
            + [f"ok: {m.label}" for m in metrics if m.bound is not None] + ["all ok", "wall time s", "error"])


class SweepLock:
    """``<out>/.sweep.lock``: one sweep at a time per folder.  An advisory
    lock (flock) that the kernel releases when its process ends, however it
    ends, so a dead sweep's lock never blocks the next; the file holds the
    holder's PID and host for the message."""

    def __init__(self, folder):
        import fcntl

        import stat

        self.path = Path(folder) / ".sweep.lock"
        try:
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NONBLOCK, 0o644)
        except OSError as error:
            kind = "a folder" if self.path.is_dir() else f"not a file it can open ({error.strerror or error})"
            raise ConfigurationError(f"--out {folder}: {self.path} is {kind}: remove it, or choose another "
                                     "--out") from None
        if not stat.S_ISREG(os.fstat(self.fd).st_mode):
            os.close(self.fd)
            raise ConfigurationError(f"--out {folder}: {self.path} is not a regular file: remove it, or choose "
                                     "another --out")
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(self.fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(self.fd)
            raise ConfigurationError(f"--out {folder}: another sweep is writing into it ({holder}); wait for it "
                                     "to end, or choose another --out") from None
        import socket

        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"PID {os.getpid()} on {socket.gethostname()}\n".encode(), 0)

    def release(self):
        if self.fd is not None:
            os.close(self.fd)  # closing releases the flock; the file may stay
            self.fd = None


SWEEP_FILES = ("sweep.json", "journal.jsonl", "runs.csv", "series.h5")


def definition_difference(stored, definition, voice=API):
    """What differs between a stored sweep definition and this sweep's, in words."""
    names = dict(case="the case", vary=voice("vary"), seed=voice("seed"), runs=voice("runs"),
                 parameters=voice("parameters"), stop_time="the stop time", estimator="the estimator",
                 plant=voice("plant"), algorithm=voice("algorithm"), fmi=voice("fmi"), fmus="the FMUs (SHA-256)",
                 record="the recorded outputs")
    differences = []

    def compare(old, new):
        for key in list(new) + [k for k in old if k not in new]:
            if key == "run" and isinstance(old.get(key), dict) and isinstance(new.get(key), dict):
                compare(old[key], new[key])  # the run's fields, each by its own name
            elif old.get(key) != new.get(key):
                differences.append(f"{names.get(key, key)}: {json.dumps(old.get(key))} in the folder, "
                                   f"{json.dumps(new.get(key))} in this sweep")

    compare(stored, definition)
    return "; ".join(differences)


def read_regular(path, what, voice=API):
    """The bytes of ``path``, a regular file, or ConfigurationError naming
    what it is instead: a folder, or a FIFO (which a read would wait on for
    ever) or a device; opened without following a FIFO's open."""
    import stat

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as error:
        raise ConfigurationError(f"{what}: {path} cannot be read ({error.strerror or error})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                    else "a socket" if stat.S_ISSOCK(mode) else "a device")
            raise ConfigurationError(f"{what}: {path} is {kind}, not a file the sweep wrote: remove it, or "
                                     f"choose another {voice('out')}")
        with os.fdopen(os.dup(fd), "rb") as f:
            return f.read()
    except OSError as error:
        raise ConfigurationError(f"{what}: {path} cannot be read ({error.strerror or error})") from None
    finally:
        os.close(fd)


def check_folder(spec, out, definition, voice=API):
    """What the folder holds against ``spec``'s resume and overwrite
    (``definition``: this sweep's, as sweep.json holds it); touches nothing."""
    resume, overwrite, where = voice("resume"), voice("overwrite"), f"{voice('out')} {out}"
    for name in SWEEP_FILES + (".sweep.lock",):
        path = out / name
        if os.path.lexists(path) and not path.is_file():
            read_regular(path, resume if spec.resume else where, voice)  # says what it is
    held = [name for name in SWEEP_FILES if (out / name).exists()]
    spec_path = out / "sweep.json"
    if spec.resume and spec.overwrite:
        raise ConfigurationError(f"{resume} continues the sweep in {voice('out')}, {overwrite} starts it again: "
                                 "not both")
    if spec.resume:
        if not spec_path.exists():
            raise ConfigurationError(f"{resume}: {out} holds no sweep.json, the definition to check this sweep "
                                     "against" + (f" (it holds {', '.join(held)})" if held else "")
                                     + f"; without {resume} (and with {overwrite}) the sweep starts again")
        data = read_regular(spec_path, resume, voice)
        try:
            stored = json.loads(data)
        except ValueError as error:
            raise ConfigurationError(f"{resume}: {spec_path} cannot be read ({error})") from None
        except RecursionError:
            raise ConfigurationError(f"{resume}: {spec_path} cannot be read (nested too deeply): "
                                     "not a sweep's definition") from None
        if not isinstance(stored, dict):
            raise ConfigurationError(f"{resume}: {spec_path} holds a JSON {type(stored).__name__}, not a sweep's "
                                     "definition (an object)")
        if stored != definition:
            raise ConfigurationError(f"{resume}: {spec_path} describes another sweep: "
                                     f"{definition_difference(stored, definition, voice)}")
    elif held and not spec.overwrite:
        raise ConfigurationError(f"{where} holds a sweep ({', '.join(held)}): {resume} to complete it, "
                                 f"{overwrite} to start it again, or choose another {voice('out')}")


class Series:
    """series.h5: one dataset per run, ``/runs/<index>``; the columns as an attribute.

    HDF5 cannot be appended in complete records a reader can trust (a crash
    in the middle of a write can spoil the whole file), so the sweep writes
    a copy beside it (the old file's runs copied first with --resume) and
    renames it over series.h5 when the sweep ends, Ctrl-C included: a
    killed client leaves the previous series.h5, and --resume does again the
    runs of the journal that it lacks.  Each run's data is checked against
    the free space first: HDF5 hitting a full disk can abort the process."""

    def __init__(self, path, columns, resume):
        import h5py

        self.path, self.broken = Path(path), False
        self._context = atomic_path(self.path)
        self.tmp = self._context.__enter__()
        if resume and self.path.exists():
            copy_file(self.path, self.tmp)
        self.file = h5py.File(self.tmp, "a" if resume else "w")
        self.file.attrs["columns"] = ",".join(["time"] + list(columns))
        self.runs = self.file.require_group("runs")

    def has(self, index):
        return f"{index:07d}" in self.runs

    def keep(self, indices):
        """Drop the runs not in ``indices`` (a run whose row did not reach the journal)."""
        for name in [n for n in self.runs if int(n) not in indices]:
            del self.runs[name]

    def add(self, index, data):
        from quadpayload_util.files import free_bytes

        needed = data.nbytes + 64 * 1024  # the dataset and HDF5's bookkeeping, generously
        free = free_bytes(self.path.parent)
        if free is not None and free < needed:
            self.broken = True
            raise WriteError(f"cannot write {self.path}: no space left on device (run {index}'s series needs "
                             f"about {needed} bytes, {free} bytes free in {self.path.parent})")
        name = f"{index:07d}"
        if name in self.runs:
            del self.runs[name]
        self.runs.create_dataset(name, data=data)
        self.file.flush()

    def close(self):
        self.file.close()
        if self.broken:
            self._context.__exit__(WriteError, WriteError("disk full"), None)  # removes the copy
        else:
            self._context.__exit__(None, None, None)  # renames the copy over series.h5


def read_table(path):
    """runs.csv: its header and its rows, as text."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]

