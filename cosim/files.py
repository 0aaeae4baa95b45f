"""Files written whole: into a temporary file beside the target, then
renamed over it, so that a reader (or a run stopped half-way) never sees a
part of one."""
import os
import tempfile
from pathlib import Path


def written_whole(path, write):
    """Call ``write(temporary_path)``, then rename the temporary file to
    ``path`` (its folder is created); returns ``path``.  On any failure the
    temporary file is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the suffix stays the target's: writers that pick the format by the name (ffmpeg) see it
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        # mkstemp makes the file private (0600); the result gets the mode any new file would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
