"""The systems assembled from the built FMUs: each system's SSP, one SSP per
case, and the planar closed loop as one FMU; with the FMUs' build
(``fmus/build.py``) before them, the whole build of ``python build_fmus.py``
and of ``cosim.simulate``'s first run.

The FMUs' build knows the components and nothing of the systems; the SSPs
need the systems and the cases (``cosim/system.py``, ``cosim/cases.py``), so
they are built here, on the co-simulation's floor, over the FMUs.
"""
import sys
from pathlib import Path

from cosim import container
from fmus.build import COMPONENTS, Contract, build_components, build_components3, have_compiler, install_contract, shown
from quadpayload_util.errors import ConfigurationError
from quadpayload_util.locations import build_dir

#: The planar system with its FMI 3.0 FMUs (SSP 1.0: an FMI 3.0 Float64 connector is an ssc:Real).
FMI3_SSP = "QuadPayload3.ssp"


#: The closed loop's container (cosim/container.py) is C, returns its own
#: statuses and cannot save its state.  It steps its FMUs at 0.01 s, any
#: number of those steps per call up to cosim.container.MAX_STEP, and holds its outputs between them like a
#: sampled system: a call shorter than 0.01 s, or ending between two of its
#: steps, returns the outputs of its last step (fmuCheck steps at 1/500 of the
#: stop time, 0.002 s by default, and must be able to run it).  Its layer sets
#: the default case's parameters after fmi2Instantiate and fmi2Reset
#: (cosim.container.DEFAULT_CASE).
CONTAINER_CONTRACT = Contract(inner_suffix="_container.so", runs_python=False, errors_from_log=False,
                              can_save_state=False, max_step=container.MAX_STEP,
                              start_values=tuple(container.default_start_values().items()))


def build_all(out=None, components=tuple(COMPONENTS), quiet=False, readmes=True):
    """Build the FMI 2.0 FMUs, then what is assembled from them.

    Parameters
    ----------
    out : path-like, optional
        The build folder (default: :func:`quadpayload_util.locations.build_dir`):
        the FMUs go to ``<out>/fmus``, the SSPs to ``<out>``.
    components : sequence of str, optional
        Folders of ``fmus/`` named in ``fmus.build.COMPONENTS`` (default: all).
    quiet : bool, optional
        Print no ``built ...`` or ``wrote ...`` line.
    readmes : bool, optional
        Refresh the variable tables of the components' README.md.

    Returns
    -------
    dict
        Component -> path of its FMU.
    """
    out = Path(build_dir() if out is None else out)
    built = build_components(out, components, quiet, readmes)
    for ssp in write_system_ssps(out / "fmus", out):
        if not quiet:
            print(f"wrote {shown(ssp)}")
    closed_loop = write_closed_loop(out / "fmus")
    if closed_loop is not None and not quiet:
        print(f"built {shown(closed_loop)}")
    return built


def build_all3(out=None, components=tuple(COMPONENTS), quiet=False):
    """Build the FMI 3.0 FMUs into ``<out>/fmus3``, then ``<out>/QuadPayload3.ssp``
    over them (:func:`build_all`'s parameters, without ``readmes``)."""
    out = Path(build_dir() if out is None else out)
    built = build_components3(out, components, quiet)
    ssp = write_fmi3_ssp(out / "fmus3", out)
    if ssp is not None and not quiet:
        print(f"wrote {shown(ssp)}")
    return built


def write_closed_loop(fmu_dir):
    """The planar system's three FMUs as one FMU (cosim/container.py), if they are built."""
    from cosim.system import PLANAR

    if not all((Path(fmu_dir) / file).exists() for file in PLANAR.fmus.values()):
        return None
    try:
        from cosim.container import build_closed_loop
        fmu = build_closed_loop(fmu_dir)
    except ImportError as error:
        print(f"warning: no closed-loop FMU: {error} (pip install fmu-manipulation-toolbox)", file=sys.stderr)
        return None
    if have_compiler():
        install_contract(fmu, fmu.stem, CONTAINER_CONTRACT)
    return fmu


def write_system_ssps(fmu_dir, where):
    """For each system whose FMUs are built: its SSP with every one of its
    cases as a named parameter set, and one archive per case, because
    libcosim applies the first set it finds and cannot choose one by name."""
    from cosim.cases import CASES
    from cosim.ssp import write_ssp
    from cosim.system import SYSTEMS

    written = []
    for system_name, system in SYSTEMS.items():
        fmus = {name: Path(fmu_dir) / file for name, file in system.fmus.items()}
        if not all(path.exists() for path in fmus.values()):
            continue
        cases = {name: case for name, case in CASES.items() if case.system == system_name}
        written.append(write_ssp(Path(where) / system.ssp, fmus, system.connections, cases,
                                 description=system.description))
        for case in cases:
            written.append(write_ssp(Path(where) / f"{case}.ssp", fmus, system.connections, cases,
                                     case_names=[case], description=system.description))
    return [Path(p) for p in written]


def write_fmi3_ssp(fmu3_dir, where):
    """``<where>/QuadPayload3.ssp``: the planar system and its cases over the FMI 3.0 FMUs, if they are built."""
    from cosim.cases import CASES
    from cosim.ssp import write_ssp
    from cosim.system import PLANAR

    fmus = {name: Path(fmu3_dir) / file for name, file in PLANAR.fmus.items()}
    if not all(path.exists() for path in fmus.values()):
        return None
    cases = {name: case for name, case in CASES.items() if case.system == PLANAR.name}
    return Path(write_ssp(Path(where) / FMI3_SSP, fmus, PLANAR.connections, cases,
                          description=PLANAR.description + " (FMI 3.0 FMUs)"))


def ensure_fmus(fmu_dir, system, files):
    """Build the FMUs and the SSPs if they are missing from the default build
    folder, or if the system's SSP no longer matches the system description
    in cosim/system.py; in any other folder, refuse with a message."""
    import sys

    from quadpayload_util.locations import build_command
    from cosim.ssp import stale
    from cosim.system import FMU3_DIR, FMU_DIR

    needed = [fmu_dir / name for name in files] + [fmu_dir.parent / system.ssp]
    missing = sorted({path.name for path in needed if not path.exists()})
    outdated = None if missing else stale(fmu_dir.parent / system.ssp, system)
    if (missing or outdated) and fmu_dir in (FMU_DIR, FMU3_DIR):
        why = f"{', '.join(missing)} missing" if missing else outdated
        print(f"building the FMUs into {fmu_dir.parent} ({why}): {build_command()}", file=sys.stderr)
        from cosim.assembly import build_all, build_all3

        build_all(fmu_dir.parent, quiet=True)
        if fmu_dir == FMU3_DIR:
            build_all3(fmu_dir.parent, quiet=True)
    elif missing:
        raise ConfigurationError(
            f"{fmu_dir} (or its parent) lacks {', '.join(missing)}: run {build_command()} --out {fmu_dir.parent}")
    elif outdated:
        raise ConfigurationError(f"{outdated}: run {build_command()} --out {fmu_dir.parent}")


def system_connections(fmu_dir, system, estimator=None, plant=None):
    """The wiring, read from the system's SSD (the one source of the
    connections), which build_fmus.py writes into the build folder, with the
    chosen variants applied."""
    from quadpayload_util.archives import check_archive
    from cosim.ssp import read_connections

    check_archive(fmu_dir.parent / system.ssp)  # and the FMUs among its resources
    connections, _ = read_connections(fmu_dir.parent / system.ssp)
    return system.wiring(connections, estimator, plant)
