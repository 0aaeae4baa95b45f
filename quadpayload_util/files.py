"""Every file the project writes is written whole or not at all.

A reader (a user, a plotting script, ``--resume``) must never find half a
CSV, a truncated FMU or SSP, or a figure cut off under the file's final name,
whatever stopped the writer: a full disk, Ctrl-C, a killed process.  So each
file is written to a temporary file in the same folder (the same file
system, so that the rename cannot fail half-way), flushed to the disk
(``fsync``) and renamed over the final name with ``os.replace``, which POSIX
makes atomic; on any error, or an interruption, the temporary file is
removed and the final name keeps what it held before.  The journal of a
sweep, which grows, is appended in complete lines instead (:func:`append_line`).

An ``OSError`` while writing becomes a :class:`WriteError` whose message
names the file and the problem (and, for a full disk, how much was needed
where that is known and how much was free), which the command-line tools
print as one line before exiting with status 1.
"""
import errno
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from quadpayload_util.errors import CosimError


class WriteError(CosimError):
    """A file could not be written; nothing was left under its final name."""


def _umask():
    # mkstemp creates 0600; the final file gets what open() would have given it.
    mask = os.umask(0)
    os.umask(mask)
    return mask


def free_bytes(folder):
    try:
        stat = os.statvfs(folder)
    except OSError:
        return None
    return stat.f_bavail * stat.f_frsize


def describe(error, path, needed=None):
    """One line: the file, what went wrong, and for a full disk the sizes."""
    reason = (error.strerror or str(error)).lower() if isinstance(error, OSError) else str(error)
    text = f"cannot write {path}: {reason}"
    if isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT):
        free = free_bytes(Path(path).parent)
        sizes = []
        if needed is not None:
            sizes.append(f"{needed} bytes needed")
        if free is not None:
            sizes.append(f"{free} bytes free in {Path(path).parent}")
        if sizes:
            text += f" ({', '.join(sizes)})"
    return text


def _temporary(path):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=f".tmp{path.suffix}")
    return fd, Path(tmp)


def _commit(tmp, path):
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)
    # The rename is durable once the folder's entry is on the disk too.
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path, needed=None):
    """Yield a temporary path beside ``path`` for a writer that wants a file
    name (h5py, matplotlib, zipfile); on success it becomes ``path``.
    ``needed``: the expected size, for the message if the disk is full."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = _temporary(path)
        os.close(fd)
    except OSError as error:
        raise WriteError(describe(error, path, needed)) from None
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        _commit(tmp, path)
    except OSError as error:
        _remove(tmp)
        raise WriteError(describe(error, path, needed)) from None
    except BaseException:
        _remove(tmp)
        raise


@contextmanager
def atomic_open(path, mode="w", needed=None, **kwargs):
    """``open(path, mode)`` that becomes ``path`` only when the block ends well."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes a new file: mode 'w' or 'wb', not {mode!r}")
    with atomic_path(path, needed) as tmp:
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()


def write_bytes(path, data):
    with atomic_open(path, "wb", needed=len(data)) as f:
        f.write(data)
    return Path(path)


def write_text(path, text, encoding="utf-8"):
    return write_bytes(path, text.encode(encoding))


def copy_file(source, path):
    """Copy ``source`` to ``path`` whole or not at all."""
    with atomic_path(path, needed=os.path.getsize(source)) as tmp:
        shutil.copyfile(source, tmp)
    return Path(path)


def append_line(fd_or_file, line, path=None, sync=True):
    """Append one complete line (``line`` without its newline) with a single
    ``write`` on a file opened for appending, flushed to the disk unless
    ``sync`` is false: a reader finds whole lines, and at most the last one
    cut short (a crash in the middle of the write), which it can recognise
    by its missing newline.  (Without ``sync`` a power cut may lose the last
    lines, never leave a line in the middle.)"""
    data = (line + "\n").encode()
    fd = fd_or_file if isinstance(fd_or_file, int) else fd_or_file.fileno()
    end = os.lseek(fd, 0, os.SEEK_END)
    try:
        written = os.write(fd, data)
        while written < len(data):  # a short write: the rest follows at once
            written += os.write(fd, data[written:])
        if sync:
            os.fsync(fd)
    except OSError as error:
        # Cut off what part of the line got in, so that the next line, after
        # the disk has room again, does not continue it.
        try:
            os.ftruncate(fd, end)
        except OSError:
            pass
        raise WriteError(describe(error, path or "the journal", len(data))) from None


def _remove(tmp):
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def written_whole(path, write):
    """Call ``write(temporary_path)`` for a writer that opens the file itself
    (ffmpeg, Pillow, savefig), then make it ``path``; returns ``path``.  The
    temporary name keeps the target's suffix, by which such writers choose
    the format."""
    with atomic_path(path) as tmp:
        write(str(tmp))
    return Path(path)


# -- output folders and files, checked before any work ------------------------------

class OutputError(ValueError):
    """An output folder or file that cannot be created or written."""


def _folder_problem(folder):
    """Why ``folder`` cannot be created or take a new file, or None.  Nothing
    is created: a probe file goes into the nearest folder that exists and is
    removed at once (a refused run leaves no empty folder behind)."""
    try:
        return _probe_folder(folder)
    except OSError as error:  # a name too long for the file system, say: stat() itself fails
        return f"cannot be used ({(error.strerror or str(error)).lower()})"


def _probe_folder(folder):
    if folder.exists() and not folder.is_dir():
        return "not a folder"
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        return f"cannot be created ({existing} is not a folder)"
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        return f"cannot be {'written' if existing == folder else 'created'} ({error.strerror or error})"
    return None


def output_folder(path, option="--out"):
    """``path`` as a folder that exists and takes a new file, or can be
    created.  The command-line tools call it before any work, so that a bad
    output option is one message (and exit status 2) instead of a traceback
    after the run; raises :class:`OutputError` naming ``option`` and ``path``."""
    path = Path(path)
    problem = _folder_problem(path)
    if problem:
        raise OutputError(f"{option} {path}: {problem}")
    return path


def output_file(path, option="--out"):
    """``path`` as a file that can be written: its folder as in
    :func:`output_folder`, and an existing file must be a file that opens for
    appending (which changes nothing); raises :class:`OutputError`."""
    path = Path(path)
    problem = _folder_problem(path.parent)
    if problem:
        raise OutputError(f"{option} {path}: its folder {path.parent} {problem}")
    if path.is_dir():
        raise OutputError(f"{option} {path}: a folder, not a file")
    if path.exists():
        try:
            with open(path, "a"):
                pass
        except OSError as error:
            raise OutputError(f"{option} {path}: cannot be written ({error.strerror or error})") from None
    return path
