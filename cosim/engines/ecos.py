"""ecos (PyPI ecospy) running an SSP in this process."""
import ctypes
from pathlib import Path

import numpy as np

from cosim.ssp import fmu_model_descriptions
from cosim.validate import value_type

from .common import EcosError, _check_finite, _steps, _stop_if_interrupted


def load_tbb():
    """Load the ``libtbb.so.12`` of PyPI's ``tbb`` wheel (installed into the
    environment's ``lib/``, which the loader does not search) with global
    symbols, so that ecospy's native library finds it without Debian's
    libtbb12.  Does nothing when the wheel is not installed (a system
    libtbb then serves); returns the path loaded, or None."""
    from importlib import metadata

    try:
        files = metadata.distribution("tbb").files or []
    except metadata.PackageNotFoundError:
        return None
    for file in files:
        if file.name == "libtbb.so.12":
            path = Path(file.locate()).resolve()
            if path.is_file():
                ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
                return path
    return None


def import_ecospy():
    """ecospy's ``EcosLib`` and ``EcosSimulation``, libtbb loaded first
    (:func:`load_tbb`); import ecospy only through this."""
    load_tbb()
    try:
        from ecospy import EcosLib, EcosSimulation
    except ImportError as error:
        raise EcosError(f"ecos is not available: {error} (pip install ecospy tbb)") from None
    except OSError as error:  # libecosc.so links libtbb.so.12
        raise EcosError(f"ecos cannot load its library: {error} (pip install tbb)") from None
    return EcosLib, EcosSimulation


def _run_ecos_here(ssp_path, stop_time, parameter_set, step_size):
    """run_ecos in this process (see there; it checks the arguments)."""
    EcosLib, EcosSimulation = import_ecospy()
    path = Path(ssp_path)
    n = _steps(stop_time, step_size, EcosError)
    # ecospy lists no variables: take the outputs from the modelDescriptions in the archive.
    columns, readers = ["time"], []
    for instance, md in fmu_model_descriptions(path).items():
        for v in md.modelVariables:
            if v.causality != "output":
                continue
            columns.append(f"{instance}.{v.name}")
            kind = value_type(v)  # an FMI 3.0 Float64 is read as a Real (ecos runs FMI 3.0 FMUs too)
            if kind not in ("Real", "Integer", "Boolean"):
                raise EcosError(f"{columns[-1]}: cannot record a {v.type} output")
            readers.append((kind, f"{instance}::{v.name}"))  # ecos names a variable instance::variable

    EcosLib.set_log_level("warn")
    try:
        simulation = EcosSimulation(step_size=float(step_size), ssp_path=str(path))
    except Exception as error:  # ecospy raises a bare Exception with ecos's message
        raise EcosError(f"ecos cannot load {path}: {error}") from None
    data = np.full((n + 1, len(columns)), np.nan)
    getters = {"Real": simulation.get_real, "Integer": simulation.get_integer, "Boolean": simulation.get_bool}
    rows = 0

    def record(row):
        data[row, 0] = simulation.get_time()
        for i, (kind, identifier) in enumerate(readers, start=1):
            data[row, i] = float(getters[kind](identifier))
        _check_finite("ecos", EcosError, columns, data, row)

    try:
        if not simulation.init(start_time=0.0, parameter_set=parameter_set):
            raise EcosError(f"ecos failed to initialize {path}: {EcosLib.get_last_error()}")
        record(0)
        rows = 1
        for k in range(n):
            _stop_if_interrupted(EcosError, k * step_size)
            t = simulation.step(1)
            expected = (k + 1) * step_size
            if not abs(t - expected) <= 1e-9 * max(1.0, expected):
                raise EcosError(f"ecos: the step from t = {k * step_size:.6g} s ended at t = {t!r}")
            record(k + 1)
            rows = k + 2
        simulation.terminate()
    except Exception as error:
        # ecospy raises bare Exceptions carrying ecos's last error message.
        message = str(error) if isinstance(error, EcosError) else f"ecos: {error}"
        raise EcosError(message, columns, data[:rows].copy(), getattr(error, "interrupted", False)) from None
    finally:
        simulation.free()
    return columns, data
