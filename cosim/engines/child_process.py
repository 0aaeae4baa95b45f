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


def _ignore_sigint():
    # In the child before it runs Python: until its runner takes SIGINT
    # (quadpayload_util/interrupt.py), a Ctrl-C passed on must not end it with a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_in_child(engine, kwargs, timeout):
    """Run one engine in a fresh interpreter; return (columns, data) or raise
    the engine's error, whatever the child died of.

    Ctrl-C reaches the child through this process only (the child has a
    session of its own): this process passes SIGINT on, again every 0.2 s
    until the child ends (it ignores SIGINT until its runner is ready), and
    the child stops at its next step with the rows it completed, which come
    back as an error whose ``interrupted`` is true."""
    from quadpayload_util import interrupt

    error = _ERRORS[engine]
    with tempfile.TemporaryDirectory(prefix=f"cosim_{engine}_") as workdir:
        out = Path(workdir) / "result.npz"
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
        # ecos unpacks the SSP into a folder of the temporary folder that it
        # never removes (ecos_ssp_*): give the child this folder, removed below.
        env["TMPDIR"] = workdir
        command = [sys.executable, "-m", "cosim.engines", engine, json.dumps(kwargs), str(out)]
        with interrupt.deferred() as sigint:
            child = subprocess.Popen(command, cwd=workdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, start_new_session=True, preexec_fn=_ignore_sigint)
            waited, stdout, stderr = 0.0, "", ""
            try:
                while True:
                    try:
                        stdout, stderr = child.communicate(timeout=0.2)
                        break
                    except subprocess.TimeoutExpired:
                        waited += 0.2
                        if sigint.pending:
                            child.send_signal(signal.SIGINT)
                        if timeout is not None and waited >= timeout:
                            child.kill()
                            child.communicate()
                            raise error(f"{engine}: no result after {timeout} s; the run was stopped") from None
            finally:
                if child.poll() is None:  # an exception in this process: do not leave the engine running
                    child.kill()
                    child.wait()
        # Pass the engine's log on (libcosim writes it, FMU warnings included,
        # to stdout), as an in-process run would show it.
        sys.stdout.write(stdout)
        sys.stderr.write(stderr)
        if not out.exists():
            raise error(_crash_message(engine, child.returncode, stdout + "\n" + stderr))
        with np.load(out, allow_pickle=False) as result:
            columns = [str(c) for c in result["columns"]]
            data = result["data"]
            message = str(result["error"]) if "error" in result.files else None
            interrupted = bool(result["interrupted"]) if "interrupted" in result.files else False
    if message is not None:
        raise error(message, columns or None, data if columns else None, interrupted)
    return columns, data


def _main(argv):
    """The child: ``python -m cosim.engines ENGINE JSON_KWARGS OUT.npz``."""
    from quadpayload_util import interrupt

    engine, kwargs, out = argv[0], json.loads(argv[1]), argv[2]
    from .ecos import _run_ecos_here
    from .libcosim import _run_libcosim_here

    run = {"libcosim": _run_libcosim_here, "ecos": _run_ecos_here}[engine]
    # SIGINT only sets a flag from here on: the engine loops look at it between steps.
    with interrupt.deferred():
        try:
            columns, data = run(**kwargs)
            np.savez(out, columns=np.array(columns), data=data)
        except EngineError as exc:
            columns = exc.columns or []
            data = exc.data if exc.data is not None else np.empty((0, len(columns)))
            np.savez(out, columns=np.array(columns, dtype=str), data=data, error=np.array(str(exc)),
                     interrupted=np.array(exc.interrupted))
    return 0
