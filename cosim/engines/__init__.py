"""Run an SSP archive (see :mod:`cosim.ssp`) in libcosim or in ecos.

Usage::

    columns, data = run_libcosim("case1.ssp", stop_time=30.0)
    columns, data = run_ecos("all.ssp", stop_time=30.0, parameter_set="case1")

Both return what our master records: ``columns`` is "time" followed by
"instance.variable" for every output of every FMU (instances in the SSD's
order, outputs in modelDescription order: the naming of our CSVs) and
``data`` a float array with one row per communication point t_0 = 0, t_1 =
h, ..., t_N = stop_time, the t = 0 row included (booleans as 0.0/1.0).  A
row holds the outputs the FMUs report after the step that ends at its time
point, i.e. before the engine feeds them to the inputs of the next step;
the t = 0 row holds the outputs after ``fmi2ExitInitializationMode``.

How both engines step (read from the sources of libcosim 0.11.2 and ecos
0.7.2, and confirmed by running them): every FMU steps from t_k on the
outputs of t_k, like our master's Jacobi mode.  They initialize differently
from our master, though: each enters initialization mode in every FMU,
applies the parameter set, copies outputs to inputs N times (N = number of
FMUs) while all FMUs are still *in* initialization mode, and only then exits
initialization mode in all of them, and copies the outputs once more before
the first step.  Our FMUs compute their outputs in
``fmi2ExitInitializationMode``, so what the copies made in initialization
mode carry are the outputs' start values (the plant's states as 0, not its
initial state), not the other FMUs' initial outputs: the estimator's first
update sees phi_l_meas = 0 and the controller's first command is computed
from a plant at rest.

Where the recorded values come from:

* libcosim: a time-series observer records every Real and Integer output
  at ``simulation_initialized`` (t = 0, after exit initialization mode and
  the transfer that follows it) and after each step.  It cannot observe
  booleans, so those are read from a last-value observer after each step;
  at t = 0, where no observer can be read before libcosim's first step
  (libcosimc initializes inside it), they are NaN.  The time column is
  libcosim's integer-nanosecond time point / 1e9.  libcosim passes t_k =
  (k h_ns)/1e9 and the step size t_{k+1} - t_k (in doubles) to fmi2DoStep.
* ecos: every output is read with ``get_real``/``get_integer``/``get_bool``
  after ``init()`` (t = 0) and after each ``step()``; the time column is
  ``get_time()`` (ecos adds the step size in floating point, so t_k can
  differ from k h in the last bits).

Why each run is in a child process by default (``isolated=True``): neither
engine survives an FMU that fails in initialization.  libcosim throws from a
worker thread, which calls std::terminate (SIGABRT), and ecos ignores every
fmi2Status, so it steps the failed FMU and crashes (SIGSEGV).  In a child
the crash becomes an :class:`EngineError` with the FMU's message where the
engine logged one.  ``isolated=False`` runs in this process (faster to
start, nothing to pickle; a failing FMU then takes the process with it).

Errors raise :class:`EngineError` (:class:`LibcosimError`,
:class:`EcosError`) with a message naming the engine, the time and the
cause; the rows completed before a failure are on the exception
(``columns``, ``data``).
"""
from cosim.ssp import parameter_set_names
from cosim.system import STEP_SIZE

from .common import EcosError, EngineError, LibcosimError, _existing, _nanoseconds, _steps
from .ecos import _run_ecos_here, import_ecospy, load_tbb
from .libcosim import _run_libcosim_here
from .child_process import _run_in_child

__all__ = ["EngineError", "LibcosimError", "EcosError", "run_libcosim", "run_ecos", "import_ecospy", "load_tbb"]


# -- the public functions: check the arguments here, run in a child -----------------------

def run_libcosim(ssp_path, stop_time, step_size=STEP_SIZE, *, isolated=True, timeout=None):
    """Run the SSP in libcosim's fixed-step algorithm from t = 0 to ``stop_time``.

    libcosim applies the *first* parameter set of each component (libcosimc
    has no way to choose one by name): write an archive with the case alone
    (``write_ssp(..., case_names=[name])``).  See the module doc for what is
    recorded when, and for ``isolated``; ``timeout`` (s) bounds an isolated run.
    """
    path = _existing(ssp_path, LibcosimError)
    _steps(stop_time, step_size, LibcosimError)
    _nanoseconds(step_size)
    if not isolated:
        return _run_libcosim_here(path, stop_time, step_size)
    return _run_in_child("libcosim", dict(ssp_path=str(path), stop_time=stop_time, step_size=step_size), timeout)


def run_ecos(ssp_path, stop_time, parameter_set, step_size=STEP_SIZE, *, isolated=True, timeout=None):
    """Run the SSP in ecos's fixed-step algorithm with the named parameter
    set (``None``: no set, the FMUs' start values) from t = 0 to ``stop_time``.

    ecos 0.7.2 ignores the fmi2Status of every FMI call (a failed
    ``fmi2DoStep`` goes unnoticed) and treats an unknown parameter-set name
    as no set at all, so both are checked here: the name must be a set of
    the SSD, and every output must stay finite.  See the module doc for
    what is recorded when, and for ``isolated``.
    """
    path = _existing(ssp_path, EcosError)
    _steps(stop_time, step_size, EcosError)
    if parameter_set is not None:
        known = sorted({name for names in parameter_set_names(path).values() for name in names})
        if parameter_set not in known:
            raise EcosError(f"{path} has no parameter set named {parameter_set!r}; "
                            f"it has {', '.join(known) if known else 'none'}")
    if not isolated:
        return _run_ecos_here(path, stop_time, parameter_set, step_size)
    return _run_in_child("ecos", dict(ssp_path=str(path), stop_time=stop_time,
                                      parameter_set=parameter_set, step_size=step_size), timeout)
