"""Roles as contracts: the ports an FMU needs to take an instance's place in a system.

Each instance of a system (:mod:`cosim.system`) is a role: the plant, the
estimator(s), the trajectory, the controller, the wind.  A role's ports are

- **required**: every port the run's wiring connects to the instance (the
  system's connections with the chosen ``--estimator`` and ``--plant``
  variants), with the causality, type and unit of the project's own FMU in
  that role; an FMU that lacks one, or has it with another causality, type
  or unit, cannot take the role;
- **optional**: the ports listed in :data:`OPTIONAL`: outputs that the
  metrics, the figures and the animation read when a run recorded them, and
  wired inputs that a replacement may do without (the trajectory's start
  point, the controller's commanded trajectory).  A replacement that lacks
  one runs: the connections to a missing input are left out, and what reads
  a missing output is skipped (a metric prints ``n/a`` with the reason).

:func:`check_swaps` checks every ``--swap`` against its role from the FMU's
modelDescription alone, before any FMU is instantiated: the fmpy and python
masters, libcosim, ecos and :func:`cosim.simulate` all run through it
(:mod:`cosim.api`).  ``python -m cosim.roles`` writes ``docs/roles.md``, the
ports of every role of every system, from these declarations; ``--check``
says whether the page is up to date.
"""
import argparse
import sys
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Tuple

from cosim.spec import COMMAND_LINE
from quadpayload_util.errors import ConfigurationError

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "roles.md"

_TRAJECTORY_USE = "the commanded trajectory: without it the controller does not follow the case's mission"
_START_USE = "the start point of the commanded step (read at the start only): without it the step starts at 0"

#: instance -> {port: what uses it}: the ports a replacement may lack.  Only
#: those the project's own FMU in the role has count (the planar plant has no
#: ``theta_l``); a wired input listed here is left unconnected when missing.
OPTIONAL: Dict[str, Dict[str, str]] = {
    "plant": {
        "phi_l": "the swing metrics and figures (the true swing angle)",
        "phi_l_dot": "the swing-rate estimation error (metric and figure)",
        "theta_l": "the lateral swing metrics and figures (3D)",
        "theta_l_dot": "the lateral swing-rate estimation error (3D)",
        "phi": "the roll metric and figure, the animation (3D)",
        "psi": "the animation (3D)",
        "x_l": "the animation and the cable figure (payload position)",
        "y_l": "the animation (3D payload position)",
        "z_l": "the animation and the cable figure (payload position)",
        "cable_tension": "the cable metrics and figure (cases 4 and 6)",
        "cable_slack": "the slack-cable metric, the cable figure, the animation",
        "cable_energy_lost": "the jerk metrics (cases 4, 6 and 10)",
        "cable_distance": "the cable figure",
        "phi_l_meas": "the measured swing in the figures",
    },
    "estimator": {
        "phi_l_dot_hat": "the swing-rate estimation error (metric and figure)",
        "theta_l_dot_hat": "the lateral swing-rate estimation error (3D EKF)",
    },
    "estimator_lat": {
        "phi_l_dot_hat": "the lateral swing-rate estimation error (metric and figure)",
    },
    "trajectory": {"x_Q": _START_USE, "y_Q": _START_USE, "z_Q": _START_USE},
    "controller": {
        **{name: _TRAJECTORY_USE for name in ("x_d", "vx_d", "ax_d", "y_d", "vy_d", "ay_d", "z_d", "vz_d", "az_d",
                                              "psi_d")},
        "theta_d": "case 5's tilt-limit metric, the pitch figure",
        "phi_d": "the roll figure (3D)",
    },
    "wind": {
        "wind_x": "the wind metrics, the wind figure, the animation",
        "wind_y": "the lateral wind metrics (case 7)",
        "wind_z": "the wind metrics and figure",
    },
}


#: the cooperative plant's per-cable outputs (cases 8 to 10) that the metrics, figures and animation read
OPTIONAL["plant"].update({
    f"{name}_{i}": use for i in range(1, 7) for name, use in (
        ("cable_tension", "the tension metric and the cable figure (cases 8 to 10)"),
        ("cable_slack", "the slack-cable metrics, the animation (cases 8 to 10)"),
        ("cable_distance", "the cable's distance (cases 8 to 10)"),
        ("x_P", "the animation (the attachment points, cases 8 to 10)"),
        ("y_P", "the animation (the attachment points, cases 8 to 10)"),
        ("z_P", "the animation (the attachment points, cases 8 to 10)"))})
#: the cooperative allocation's commanded payload position: the position-error metrics and the figures
OPTIONAL["allocation"] = {f"{a}_l_ref": "the payload position-error metrics and the figures (cases 8 to 10)"
                          for a in "xyz"}


class RolePort(NamedTuple):
    """One port of a role: as the project's own FMU in the role declares it."""
    name: str
    causality: str  # "input" | "output"
    type: str       # in FMI 2.0's terms: Real, Integer, Boolean
    unit: Optional[str]
    required: bool
    #: what connects or reads it
    use: str


def _own_ports(file):
    """The project's component of an FMU file name: its ports by name."""
    from fmus.registry import component_class

    return {p.name: p for p in component_class(Path(file).stem).PORTS}


def role_ports(system, instance, estimator=None, plant=None):
    """The ports of ``instance``'s role in ``system`` with the chosen
    variants: a tuple of :class:`RolePort`, the required ones first.

    Parameters
    ----------
    system : cosim.system.System
    instance : str
        An instance of the system (``"controller"``).
    estimator, plant : str, optional
        The variants (``--estimator``, ``--plant``); default: the system's first.

    Returns
    -------
    tuple of RolePort
    """
    files = system.fmu_files(estimator, plant)
    if instance not in files:
        raise KeyError(f"{system.name} system: no instance {instance!r} (instances: {', '.join(files)})")
    own = _own_ports(files[instance])
    optional = OPTIONAL.get(instance, {})
    wired: Dict[Tuple[str, str], List[str]] = {}
    for source, target in system.wiring(None, estimator, plant):
        for port, causality, other in ((source, "output", target), (target, "input", source)):
            name_of, _, name = port.partition(".")
            if name_of == instance:
                wired.setdefault((name, causality), []).append(other)
    ports = []
    for (name, causality), others in wired.items():
        p = own[name]
        use = ("to " if causality == "output" else "from ") + ", ".join(others)
        required = name not in optional or causality == "output"
        if not required:
            use = f"{use}: {optional[name]}"
        ports.append(RolePort(name, causality, p.type, p.unit, required, use))
    for name, use in optional.items():
        if name in own and all(name != p.name for p in ports):
            ports.append(RolePort(name, own[name].causality, own[name].type, own[name].unit, False, use))
    return tuple(sorted(ports, key=lambda p: not p.required))


def _mismatch(port, variable):
    """Why ``variable`` (fmpy's) does not fit ``port``, or None."""
    from cosim.validate import value_type

    if variable is None:
        return "missing"
    if variable.causality != port.causality:
        return f"is an {variable.causality}, not an {port.causality}"
    if value_type(variable) != port.type:
        return f"is {value_type(variable)}, not {port.type}"
    if variable.unit and port.unit and variable.unit != port.unit:
        return f"has unit {variable.unit}, not {port.unit}"
    return None


def _problems(instance, port, variable, file, wiring):
    """What is wrong with ``variable`` (fmpy's, or None) as the required
    ``port`` of ``instance``, in the words of the master's connection check
    (:func:`cosim.validate.connection_problems`)."""
    from cosim.validate import value_type

    name = f"{instance}.{port.name}"
    if variable is None:
        unit = f", {port.unit}" if port.unit else ""
        return [f"{name} ({port.causality}, {port.type}{unit}): {file} has no variable {port.name!r}"]
    if variable.causality != port.causality:
        return [f"{name}: causality is {variable.causality}, expected {port.causality}"]
    if value_type(variable) != port.type:
        return [f"{name}: type {value_type(variable)} does not match {port.type}"]
    if variable.unit and port.unit and variable.unit != port.unit:
        if port.causality == "output":
            return [f"{name} -> {t}: unit {variable.unit} does not match {port.unit}" for s, t in wiring if s == name]
        return [f"{s} -> {name}: unit {port.unit} does not match {variable.unit}" for s, t in wiring if t == name]
    return []


class SwapCheck(NamedTuple):
    """What :func:`check_swaps` found: the connections to leave out and what is skipped."""
    #: (source, target) connections to a missing optional input
    dropped: Tuple[Tuple[str, str], ...]
    #: one line per swapped instance that lacks optional ports
    skipped: Tuple[str, ...]


def check_swaps(system, swaps, estimator=None, plant=None):
    """Check every swapped FMU against its role before anything is instantiated.

    Parameters
    ----------
    system : cosim.system.System
    swaps : dict
        instance -> path of the FMU that takes its place.
    estimator, plant : str, optional
        The run's variants.

    Returns
    -------
    SwapCheck
        The connections to leave out (to optional inputs a replacement lacks)
        and one line per replacement naming the optional ports it lacks and
        what is skipped.

    Raises
    ------
    ConfigurationError
        In one message, every required port each replacement lacks (or has
        with another causality, type or unit).
    """
    if not swaps:  # nothing to read (the python master runs without fmpy)
        return SwapCheck((), ())
    from fmpy import read_model_description

    errors, skipped, dropped = [], [], []
    for instance, path in swaps.items():
        try:
            md = read_model_description(str(path), validate=False)
        except Exception as error:  # fmpy raises several kinds for a file that is not an FMU
            raise ConfigurationError(f"--swap {instance}={path}: cannot read its modelDescription.xml: "
                                     f"{error}") from None
        variables = {v.name: v for v in md.modelVariables}
        ports = role_ports(system, instance, estimator, plant)
        wiring = system.wiring(None, estimator, plant)
        bad = [problem for p in ports if p.required
               for problem in _problems(instance, p, variables.get(p.name), Path(path).name, wiring)]
        if bad:
            errors.append(f"{Path(path).name} cannot be the {instance} of the {system.name} system: "
                          + "; ".join(bad))
            continue
        lacking = [p for p in ports if not p.required and _mismatch(p, variables.get(p.name))]
        if lacking:
            for p in lacking:
                if p.causality == "input":
                    dropped += [(s, t) for s, t in system.wiring(None, estimator, plant) if t == f"{instance}.{p.name}"]
            groups = {}  # the ports of one use and causality together
            for p in lacking:
                groups.setdefault((p.causality, p.use.split(": ", 1)[-1]), []).append(p.name)
            skipped.append(f"{Path(path).name} in {instance}'s place lacks optional "
                           + "; ".join(f"{', '.join(names)} ({causality}{'s' if len(names) > 1 else ''}: {use})"
                                       for (causality, use), names in groups.items())
                           + ": left unconnected, and what reads them is skipped")
    if errors:
        raise ConfigurationError("; ".join(errors) + " (docs/roles.md lists every role's ports)")
    return SwapCheck(tuple(dropped), tuple(skipped))


# -- the page ---------------------------------------------------------------------------------
_ROLE_TEXT = {
    "plant": "the quadcopter and its payload: takes the commands, gives the state and the measured swing",
    "estimator": "estimates the swing angle and rate from the measured angle",
    "estimator_lat": "estimates the lateral swing (3D) from its measured angle",
    "trajectory": "the mission: the commanded position, velocity and acceleration (and yaw, 3D) over time",
    "controller": "computes the thrust and torque commands",
    "wind": "the air's velocity at the quad",
    "allocation": "the payload's controller: each vehicle's commanded cable force and position",
}
#: the roles of the cooperative systems (cases 8 to 10) where they differ from the single quad's
_COOP_ROLE_TEXT = {
    "plant": "the quadcopters and their payload: takes each quad's thrust and torques, gives every body's state "
             "and the cables'",
    "trajectory": "the mission: the payload's commanded position, velocity, acceleration and yaw over time",
}


def _role_text(system, instance):
    """What ``instance`` does in ``system``, for the page."""
    if system.name.startswith("coop"):
        if instance.startswith("vehicle_"):
            i = instance[len("vehicle_"):]
            return (f"vehicle {i}'s controller: its thrust and torques from its quad's state and the allocation's "
                    "commands")
        if instance in _COOP_ROLE_TEXT:
            return _COOP_ROLE_TEXT[instance]
    return _ROLE_TEXT.get(instance, instance)


def page():
    """The text of ``docs/roles.md``, from :data:`OPTIONAL` and the systems' wiring."""
    from cosim.system import SYSTEMS

    lines = ["# Roles: the ports each component must have", "",
             "<!-- generated by `python -m cosim.roles` from cosim/roles.py and cosim/system.py: do not edit -->", "",
             "Any FMU can take an instance's place (`--swap controller=Mine.fmu`, "
             "`cosim.simulate(..., swap={...})`) if it has the instance's **required** ports: every port the "
             "system connects to the instance, with the causality, type and unit given here.  Before any FMU "
             "is instantiated the run checks each swapped FMU against its role: one that lacks a required "
             "port is refused (exit status 2), in one message naming every missing port.  The **optional** "
             "ports are read by the metrics, the figures and the animation, or are inputs the replacement may "
             "do without: one that lacks them runs, the connections to a missing input are left out, and the "
             "run's printout says what is skipped (a metric that needs a missing column prints `n/a` with "
             "the reason).", "",
             "Variants (`--estimator`, `--plant`) change what is wired: the ports each adds are listed under "
             "the role.", ""]
    for system in SYSTEMS.values():
        lines += [f"## {system.name}: {system.description}", "",
                  "Stepping order: " + ", ".join(f"`{name}`" for name in system.order) + ".", ""]
        for instance in system.order:
            default = system.fmu_files()[instance]
            lines += [f"### `{instance}`: {_role_text(system, instance)}", "",
                      f"The project's FMU: `{default}`.", "",
                      "| port | causality | type | unit | required | connected to / used by |",
                      "|---|---|---|---|---|---|"]
            base = role_ports(system, instance)
            for p in base:
                lines.append(f"| `{p.name}` | {p.causality} | {p.type} | {p.unit or ''} | "
                             f"{'yes' if p.required else 'optional'} | {p.use} |")
            lines.append("")
            names = {(p.name, p.causality, p.required) for p in base}
            for kind, table in (("estimator", system.estimators), ("plant", system.plants)):
                for variant in list(table)[1:]:
                    ports = role_ports(system, instance, **{kind: variant})
                    file = system.fmu_files(**{kind: variant})[instance]
                    now = {(p.name, p.causality, p.required) for p in ports}
                    extra = [p for p in ports if p.required and (p.name, p.causality, p.required) not in names]
                    fewer = [p for p in base if p.required and (p.name, p.causality, p.required) not in now]
                    if extra or fewer or file != default:
                        what = f" (`{file}`)" if file != default else ""
                        changes = []
                        if extra:
                            changes.append("also requires " + ", ".join(
                                f"`{p.name}` ({p.causality}, {p.type}{', ' + p.unit if p.unit else ''})"
                                for p in extra))
                        if fewer:
                            changes.append("does not require " + ", ".join(f"`{p.name}`" for p in fewer))
                        lines.append(f"- with `--{kind} {variant}`{what}: "
                                     + ("; ".join(changes) if changes else "the same required ports"))
            if lines[-1] != "":
                lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m cosim.roles",
                                     description="Write docs/roles.md, every role's ports, from cosim/roles.py.")
    parser.add_argument("--check", action="store_true", help="only say whether docs/roles.md is up to date")
    args = parser.parse_args(argv)
    text = page()
    if args.check:
        if not PAGE.exists() or PAGE.read_text() != text:
            print(f"{PAGE.relative_to(ROOT)} is out of date: run python -m cosim.roles", file=sys.stderr)
            return 1
        print(f"{PAGE.relative_to(ROOT)} is up to date")
        return 0
    from quadpayload_util.files import write_text

    write_text(PAGE, text)
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())


def check_swaps_exist(swaps, instances, voice):
    """Each swapped FMU names an instance of the system and is a safe FMU
    file (``swaps``: ``{instance: Path}``): their resolved paths."""
    from quadpayload_util.archives import check_archive

    out = {}
    for instance, path in swaps.items():
        where = f"{voice('swaps')} {instance}={path}" if voice is COMMAND_LINE else f"swaps[{instance!r}]"
        if instance not in instances:
            raise ConfigurationError(f"{where}: no instance {instance!r} (instances: {', '.join(instances)})")
        if not Path(path).is_file():
            raise ConfigurationError(f"{where}: no file {path}")
        check_archive(path, where)  # before any engine unpacks it (quadpayload_util/archives.py)
        out[instance] = Path(path).resolve()
    return out
