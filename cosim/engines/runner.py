"""Running an engine in a child process, so that a crash becomes an error (see :mod:`cosim.engines`)."""
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from cosim.system import ROOT

from .common import _ERRORS, EngineError


# libcosim logs an FMU's messages as "[error]   [FMI status=error, category=...] text".
_LOGGED_ERROR = re.compile(r"\[(?:error|fatal)\]\s+(?:\[FMI status=\w+, category=[^\]]*\]\s*)?(.*)")


def _crash_message(engine, returncode, log):
    try:
        how = f"signal {signal.Signals(-returncode).name}" if returncode < 0 else f"exit status {returncode}"
    except ValueError:
        how = f"signal {-returncode}"
    logged = [m.group(1).strip() for m in map(_LOGGED_ERROR.search, log.splitlines()) if m]
    # pythonfmu adds a generic line after the model's own message; the model's explains.
    own = [m for m in logged if m and not m.startswith("Fatal py exception")]
    message = f"{engine} crashed the process running it ({how})"
    if own:
        return f"{message}; the FMU logged: {'; '.join(own[:3])}"
    if engine == "ecos":
        return (f"{message}.  ecos 0.7.2 does not check fmi2Status and does not pass the FMUs' log on, so an FMU "
                "that failed (a bad parameter in fmi2ExitInitializationMode, for one) is stepped anyway; run the "
                "SSP with run_libcosim or cosim.master to see the FMU's own message")
    tail = [line for line in log.splitlines() if line.strip()][-3:]
    return f"{message}: {' | '.join(tail) if tail else 'nothing logged'}"


def _run_in_child(engine, kwargs, timeout):
    """Run one engine in a fresh interpreter; return (columns, data) or raise
    the engine's error, whatever the child died of."""
    error = _ERRORS[engine]
    with tempfile.TemporaryDirectory(prefix=f"cosim_{engine}_") as workdir:
        out = Path(workdir) / "result.npz"
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
        command = [sys.executable, "-m", "cosim.engines", engine, json.dumps(kwargs), str(out)]
        try:
            child = subprocess.run(command, cwd=workdir, env=env, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise error(f"{engine}: no result after {timeout} s; the run was stopped") from None
        # Pass the engine's log on (libcosim writes it, FMU warnings included,
        # to stdout), as an in-process run would show it.
        sys.stdout.write(child.stdout)
        sys.stderr.write(child.stderr)
        if not out.exists():
            raise error(_crash_message(engine, child.returncode, child.stdout + "\n" + child.stderr))
        with np.load(out, allow_pickle=False) as result:
            columns = [str(c) for c in result["columns"]]
            data = result["data"]
            message = str(result["error"]) if "error" in result.files else None
    if message is not None:
        raise error(message, columns or None, data if columns else None)
    return columns, data


def _main(argv):
    """The child: ``python -m cosim.engines ENGINE JSON_KWARGS OUT.npz``."""
    engine, kwargs, out = argv[0], json.loads(argv[1]), argv[2]
    from .ecos import _run_ecos_here
    from .libcosim import _run_libcosim_here

    run = {"libcosim": _run_libcosim_here, "ecos": _run_ecos_here}[engine]
    try:
        columns, data = run(**kwargs)
        np.savez(out, columns=np.array(columns), data=data)
    except EngineError as exc:
        columns = exc.columns or []
        data = exc.data if exc.data is not None else np.empty((0, len(columns)))
        np.savez(out, columns=np.array(columns, dtype=str), data=data, error=np.array(str(exc)))
    return 0
