"""The planar closed loop as one FMU: ``QuadPayloadClosedLoop.fmu``.

Many FMI tools import one FMU more easily than they wire three.  The build
packs the plant, the CDKF, the trajectory and the controller of :data:`cosim.system.PLANAR`
into one FMI 2.0 co-simulation FMU with fmu-manipulation-toolbox's FMU
container (PyPI ``fmu-manipulation-toolbox``; its native container library
loads the three FMUs and steps them).  The wiring and the order are the
system's own (``PLANAR.connections``, ``PLANAR.order``); the container
exposes the parameters the system's cases set plus the noise seed, as
``instance.name`` (``plant.phi_l_0``, ``trajectory.vx_cruise``, ...), and
every output of the three FMUs under the names of our CSV columns
(``plant.x_Q``, ``estimator.phi_l_dot_hat``, ...).

How the container steps (fmu-manipulation-toolbox 2.0, ``sequential``
mode: the stepping read from its sources, the initialization found by
running it against ``cosim/master.py``, tests/fmi/test_closed_loop.py): at each internal step of 0.01 s it takes the FMUs in
the system's order, and for each sets its inputs from the latest outputs,
steps it and reads its outputs, so the estimator sees the plant's new
measurement and the controller the estimator's new estimate: our master's
Gauss-Seidel order.  It initializes them in the same order, each leaving
initialization with the outputs of the ones before it, except that the
plant, first in a loop, gets 0 for the controller's thrust and torque (the
container's link values before the controller has computed), where our
master leaves the plant's inputs at their start values (hover thrust).
That changes only the plant's outputs at t = 0 that use the command: the
cable tension (0 N) and the slack flag; from the first step on the
trajectories are our master's.  (Its default, parallel mode steps Jacobi but
still initializes in this order: no mode of our master.)
"""
import logging
import shutil
from pathlib import Path

from cosim.cases import CASES
from cosim.system import PLANAR, STEP_SIZE

CLOSED_LOOP_FMU = "QuadPayloadClosedLoop.fmu"
#: Exposed besides the parameters the cases set: the seed of the sensor noise.
EXTRA_PARAMETERS = ("plant.noise_seed",)
#: The longest fmi2DoStep the closed loop accepts (s): 10,000 of its 0.01 s
#: steps, about a second of computing.  Its contract layer refuses a longer
#: step with fmi2Error: one call of fmi2DoStep(0, 1e300) would never return.
MAX_STEP = 100.0
#: The plant's inputs that the container feeds 0 at initialization (see above).
ZERO_AT_INITIALIZATION = {"plant": {"u1": 0.0, "tau_y": 0.0}}


#: The case the container runs by default: its stop time is the default
#: experiment's, its parameters the start values of the exposed parameters.
#: The toolbox's own start values take effect only in fmi2SetupExperiment
#: (overwriting what a host set before it, and never when a host skips it
#: after fmi2Reset), so the container carries none: its contract layer sets
#: these after fmi2Instantiate and fmi2Reset (fmus/native/contract.c,
#: set_start_values), and a host's values override them in any order.
DEFAULT_CASE = "case1"


def default_start_values(system=PLANAR):
    """``instance.name`` -> start value of the exposed parameters that
    :data:`DEFAULT_CASE` sets (every other parameter keeps its embedded FMU's
    default).

    Returns
    -------
    dict
        E.g. ``{"plant.phi_l_0": 0.5235987755982988}``.
    """
    case = CASES[DEFAULT_CASE]
    if case.system != system.name:
        return {}
    return {f"{instance}.{name}": float(value) for instance, values in case.parameters.items()
            for name, value in values.items()}


def exposed_parameters(system=PLANAR):
    """``instance.name`` of every parameter the container exposes."""
    names = [f"{instance}.{name}" for case in CASES.values() if case.system == system.name
             for instance, values in case.parameters.items() for name in values]
    return list(dict.fromkeys(names + list(EXTRA_PARAMETERS)))


def build_closed_loop(fmu_dir, system=PLANAR, name=CLOSED_LOOP_FMU):
    """Write ``<fmu_dir>/<name>`` from the system's FMUs in ``fmu_dir``; return its path."""
    from fmpy import read_model_description
    from fmu_manipulation_toolbox.assembly import AssemblyNode

    fmu_dir = Path(fmu_dir)
    # The container names an embedded FMU by its file, and its internal link
    # variables after that name (``quadpayloadplant.x_Q``): the exposed
    # ``instance.variable`` names stay free for the outputs.
    embedded = {instance: system.fmus[instance] for instance in system.order}
    if len(set(embedded.values())) != len(embedded):
        raise ValueError(f"{system.name}: one FMU file in two instances; the container needs one file each")
    node = AssemblyNode(name, step_size=STEP_SIZE, sequential=True, auto_link=False, auto_input=False,
                        auto_output=False, auto_parameter=False)
    for instance in system.order:
        node.add_fmu(embedded[instance])
    for source, target in system.connections:
        (a, a_var), (b, b_var) = source.split("."), target.split(".")
        node.add_link(embedded[a], a_var, embedded[b], b_var)
    for parameter in exposed_parameters(system):
        instance, variable = parameter.split(".")
        node.add_input(parameter, embedded[instance], variable)
    for instance in system.order:
        md = read_model_description(str(fmu_dir / system.fmus[instance]))
        for v in md.modelVariables:
            if v.causality == "output":
                node.add_output(embedded[instance], v.name, f"{instance}.{v.name}")
    toolbox = logging.getLogger("fmu_manipulation_toolbox")
    level = toolbox.level
    # Its info lines and its warning about the loop (explained above) are not news to a user of the build.
    toolbox.setLevel(logging.ERROR)
    unconnected = _UnconnectedInputs({embedded[i]: set(inputs) for i, inputs in _open_inputs(system).items()})
    toolbox.addFilter(unconnected)
    from quadpayload_util.files import atomic_path

    target = fmu_dir / name
    try:
        # Under a temporary name, renamed when complete (quadpayload_util/files.py); the
        # toolbox works in a folder named after that file, removed either way.
        with atomic_path(target) as tmp:
            try:
                node.make_fmu(fmu_dir, filename=tmp.name)
            finally:
                shutil.rmtree(tmp.with_suffix(""), ignore_errors=True)
            describe(tmp, {instance: fmu_dir / system.fmus[instance] for instance in system.order})
    finally:
        toolbox.setLevel(level)
        toolbox.removeFilter(unconnected)
    return target


def _open_inputs(system):
    """instance -> the inputs the system leaves unconnected on purpose: the
    planar plant's wind inputs, which hold their start value (no wind)."""
    wired = {target for _, target in system.connections}
    return {instance: [name for name in OPEN_INPUTS.get(instance, ()) if f"{instance}.{name}" not in wired]
            for instance in system.order}


#: Inputs of the closed loop's FMUs that no connection feeds: they keep their start values.
OPEN_INPUTS = {"plant": ("wind_x", "wind_z")}


class _UnconnectedInputs(logging.Filter):
    """Drops the toolbox's "Input 'Port F.fmu/name' is not connected" for the
    inputs left open on purpose (:data:`OPEN_INPUTS`); any other input it
    reports unconnected still shows."""

    def __init__(self, open_inputs):
        super().__init__()
        self.expected = {f"Input 'Port {fmu}/{name}' is not connected" for fmu, names in open_inputs.items()
                         for name in names}

    def filter(self, record):
        return record.getMessage() not in self.expected


def describe(fmu, embedded):
    """Complete the container's modelDescription in place: the units of the
    embedded FMUs on the exposed variables (with their definitions), the
    default experiment of :data:`DEFAULT_CASE` (its stop time, and its
    parameters as start values: :func:`default_start_values`), and the
    embedded FMUs' license, not the toolbox's "Proprietary".

    Parameters
    ----------
    fmu : Path
        The container FMU, rewritten.
    embedded : dict
        Instance name -> path of the FMU it embeds.
    """
    import xml.etree.ElementTree as ET
    import zipfile

    units, definitions = {}, {}
    for instance, path in embedded.items():
        with zipfile.ZipFile(path) as z:
            inner = ET.fromstring(z.read("modelDescription.xml"))
        for unit in inner.iter("Unit"):
            definitions.setdefault(unit.get("name"), unit)
        for v in inner.iter("ScalarVariable"):
            real = v.find("Real")
            if real is not None and real.get("unit"):
                units[f"{instance}.{v.get('name')}"] = real.get("unit")
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        items = [(item, z.read(item.filename)) for item in z.infolist()]
    root.set("license", "MIT")
    root.set("author", "quadpayload-fmi")
    used = set()
    starts = default_start_values()
    for v in root.iter("ScalarVariable"):
        real = v.find("Real")
        if real is not None and v.get("name") in starts:
            real.set("start", repr(starts[v.get("name")]))
        if real is not None and v.get("name") in units:
            real.set("unit", units[v.get("name")])
            used.add(units[v.get("name")])
    if used:
        # FMI 2.0's order: UnitDefinitions right after the CoSimulation element
        section = ET.Element("UnitDefinitions")
        section.extend(definitions[name] for name in sorted(used) if name in definitions)
        after = [i for i, child in enumerate(root) if child.tag in ("ModelExchange", "CoSimulation")]
        root.insert(after[-1] + 1 if after else 0, section)
    experiment = root.find("DefaultExperiment")
    if experiment is None:
        experiment = ET.Element("DefaultExperiment")
        root.insert(list(root).index(root.find("ModelVariables")), experiment)
    experiment.set("startTime", "0.0")
    experiment.set("stopTime", repr(float(CASES[DEFAULT_CASE].stop_time)))
    experiment.set("stepSize", repr(float(STEP_SIZE)))
    description = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for item, data in items:
            if "binaries/win64/" in item.filename:
                continue  # the toolbox's and pythonfmu's Windows libraries: never built with our layer nor run here
            z.writestr(item, description if item.filename == "modelDescription.xml" else data)

