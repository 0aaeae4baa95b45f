"""Checking an FMU or SSP archive before anything unpacks it.

An FMU is code, and running it is the user's decision; but unpacking it is
ours, and happens before the user's command runs anything: fmpy, libcosim
and ecos each extract the archive into a folder, and a zip entry named
``../../somewhere`` or ``/etc/something``, or a symlink entry (which a later
entry can write through), puts a file outside that folder.  So every archive
the project is given (``--swap``, the FMUs of ``--fmus``, an SSP and the
FMUs among its resources) is checked here first, and refused with the
offending entry's name.
"""
import io
import stat
import zipfile
from pathlib import Path, PurePosixPath

from quadpayload_util.errors import ConfigurationError


class ArchiveError(ConfigurationError):
    """An archive that is not a zip, or holds an entry that would land outside its folder."""


def entry_problem(info):
    """Why a zip entry could land outside the folder it is extracted into, or None."""
    name = info.filename
    if "\x00" in name:
        return "has a NUL character in its name"
    posix = name.replace("\\", "/")  # extractors on Windows read a backslash as a separator
    if posix.startswith("/") or (len(posix) > 1 and posix[1] == ":"):
        return "is an absolute path"
    if ".." in PurePosixPath(posix).parts:
        return "climbs out of the archive's folder ('..')"
    mode = info.external_attr >> 16
    if info.create_system == 3 and stat.S_ISLNK(mode):  # made on Unix: the mode says what it is
        return "is a symbolic link"
    return None


def archive_problems(source, label, nested=(".fmu",)):
    """Problems of the archive ``source`` (a path or bytes), each naming the
    entry; archives inside it whose name ends in ``nested`` are checked too."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(source) if isinstance(source, bytes) else source)
    except (zipfile.BadZipFile, OSError) as error:
        return [f"{label}: not a zip archive ({error})"]
    problems = []
    with archive:
        for info in archive.infolist():
            problem = entry_problem(info)
            if problem:
                problems.append(f"{label}: entry {info.filename!r} {problem}")
            elif info.filename.lower().endswith(nested) and not info.is_dir():
                problems += archive_problems(archive.read(info), f"{label}: {info.filename}", nested)
    return problems


def check_archive(path, what=None):
    """Raise ArchiveError (a configuration error: exit status 2) unless the
    FMU or SSP at ``path`` is safe to unpack; ``what``: how the message
    names it (default: the path)."""
    label = what or str(path)
    problems = archive_problems(str(path), label)
    if problems:
        # the rule about entries explains an entry's problem only, not an archive that is no zip
        entries = any(": entry " in problem for problem in problems)
        raise ArchiveError("refused to unpack " + "; ".join(problems)
                           + (": an archive entry must stay inside the archive's folder" if entries else ""))
    return Path(path)
