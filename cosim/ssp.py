"""The system as an SSP 1.0 archive (System Structure and Parameterization).

Usage::

    from cosim.cases import CASES
    from cosim.system import PLANAR
    write_ssp("quadpayload.ssp", fmu_paths, PLANAR.connections, CASES)                 # every case
    write_ssp("case2.ssp", fmu_paths, PLANAR.connections, CASES, case_names=["case2"])  # one case

The archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/``.
The SSD has one System with one Component per instance, every parameter,
input and output of each FMU as a typed connector (units in ``ssd:Units``),
every connection, a DefaultExperiment, and each case as a *named* parameter
set.

How the parameter sets are written, and why (libcosim 0.11.2 through
libcosimpy 0.0.6, ecos 0.7.2 through ecospy 0.7.2; read from their SSP
parsers and checked by running both):

* Both engines read parameter sets only from a **Component's**
  ``ssd:ParameterBindings``; a binding on the System is ignored by both.
  Both accept the set inline (``ssd:ParameterValues/ssv:ParameterSet``) or
  as a separate ``.ssv`` file (``source=``).  We write them inline: one file,
  nothing to keep in step.
* ecos applies the set named in ``init(parameter_set=...)``: it collects the
  sets of all components by name.  libcosim cannot be told a name through
  libcosimc: it applies the **first** binding of each component.  So every
  component gets one binding per case, in the same order, even where the
  case sets nothing on it (an empty ``ssv:Parameters``): otherwise libcosim
  would combine the first set of one component with another case's set of
  the next.  With ``case_names=[name]`` the archive holds that case alone,
  which is how a libcosim run picks its case.
* Both parsers match element names *with their prefix* (boost ptree and
  pugixml, neither namespace-aware), so the prefixes ``ssd``, ``ssc`` and
  ``ssv`` are not a choice here: they must be exactly these.
* OMSimulator (3.0) imports a system only if the root ``ssd:System`` carries
  an ``org.openmodelica`` annotation that says what kind of system it is:
  ``oms:FixedStepMaster`` ("oms-ma", our step size), a fixed-step
  co-simulation.  libcosim and ecos ignore it, and the SSP schema admits any
  XML inside ``ssc:Annotation``.
* A case's set holds only the values ``Case.parameters`` gives.  That
  defines the case completely, because every other parameter keeps the
  start value of the FMU's modelDescription, which is what our master does
  too (the set is applied on a freshly instantiated FMU by both engines).
"""
import io
import math
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

from lxml import etree

from cosim import validate
from cosim.system import STEP_SIZE

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    # libcosim reads its algorithm and base step size from this annotation.
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    # OMSimulator reads the system's type (a fixed-step co-simulation) and
    # step from this one, on the root system; without it, it cannot import
    # the system at all.
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
OMS_ANNOTATION_TYPE = "org.openmodelica"

# FMI 2.0 causality -> SSP connector kind; other causalities get no connector.
_KINDS = {"input": "input", "output": "output", "parameter": "parameter",
          "calculatedParameter": "calculatedParameter"}
_TYPES = ("Real", "Integer", "Boolean")
_BASE_UNIT_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class SSPError(ValueError):
    """The system cannot be written as, or read from, an SSP."""


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


def _split(port):
    try:
        return validate.split_port(port)
    except ValueError as error:
        raise SSPError(str(error)) from None


def _format_value(kind, value):
    """The XML text of a value: shortest round-trip repr for reals, so that
    both engines' strtod gives back the very same double."""
    if kind == "Real":
        value = float(value)
        if not math.isfinite(value):
            raise SSPError(f"cannot write the non-finite value {value!r}")
        return repr(value)
    if kind == "Integer":
        if isinstance(value, bool) or int(value) != value:
            raise SSPError(f"{value!r} is not an integer")
        return str(int(value))
    if kind == "Boolean":
        if value not in (True, False, 0, 1):
            raise SSPError(f"{value!r} is not a boolean")
        return "true" if value else "false"
    raise SSPError(f"cannot write a {kind} value")


def _read_model_descriptions(fmu_paths):
    from fmpy import read_model_description

    descriptions = {}
    for instance, path in fmu_paths.items():
        try:
            descriptions[instance] = read_model_description(str(path))
        except Exception as error:  # fmpy raises bare Exceptions for bad files
            raise SSPError(f"{instance}: cannot read the modelDescription of {path}: {error}") from None
        if descriptions[instance].coSimulation is None:
            raise SSPError(f"{instance}: {path} is not a co-simulation FMU")
    return descriptions


def _check(descriptions, connections, cases, paths):
    """The master's checks (cosim/validate.py), so that a bad system fails
    here with a clear message instead of somewhere inside an engine."""
    variables = {name: {v.name: v for v in md.modelVariables} for name, md in descriptions.items()}
    problems = validate.connection_problems(variables, paths, connections)
    for case_name, case in cases.items():
        problems += [f"{case_name}: {p}" for p in
                     validate.parameter_problems(variables, paths, case.parameters, types=_TYPES)]
    if problems:
        raise SSPError("cannot write the SSP:\n  " + "\n  ".join(problems))


def _units(descriptions):
    """Every unit the connectors use, name -> (base-unit exponents, factor,
    offset), from the FMUs' UnitDefinitions.  One name must mean the same unit
    in every FMU.  A unit an FMU uses without defining it is left out of
    ssd:Units (its connectors keep the unit name): an empty BaseUnit would
    wrongly declare it dimensionless."""
    units = {}
    for instance, md in descriptions.items():
        defined = {u.name: u.baseUnit for u in md.unitDefinitions if u.baseUnit is not None}
        for v in md.modelVariables:
            if v.type != "Real" or not v.unit or v.causality not in _KINDS or v.unit not in defined:
                continue
            b = defined[v.unit]
            base = tuple(getattr(b, e) for e in _BASE_UNIT_EXPONENTS) + (b.factor, b.offset)
            if units.setdefault(v.unit, base) != base:
                raise SSPError(f"unit {v.unit!r} of {instance}.{v.name} is defined differently in another FMU")
    return units


def _ssd_tree(descriptions, sources, connections, cases, case_names, step_size, system_name, description):
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=NS,
                         version="1.0", name=system_name, generationTool="quadpayload-fmi cosim/ssp.py")
    system = etree.SubElement(root, _q("ssd", "System"), name=system_name, description=description)
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for instance, md in descriptions.items():
        component = etree.SubElement(elements, _q("ssd", "Component"), name=instance, type=FMU_TYPE,
                                     source=sources[instance], implementation="CoSimulation")
        connectors = etree.SubElement(component, _q("ssd", "Connectors"))
        for v in md.modelVariables:
            if v.causality not in _KINDS:
                continue
            if v.type not in _TYPES:
                raise SSPError(f"{instance}.{v.name}: {v.type} connectors are not supported")
            connector = etree.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=_KINDS[v.causality])
            typed = etree.SubElement(connector, _q("ssc", v.type))
            if v.type == "Real" and v.unit:  # SSP has a unit only on Real
                typed.set("unit", v.unit)
        bindings = etree.SubElement(component, _q("ssd", "ParameterBindings"))
        variables = {v.name: v for v in md.modelVariables}
        for case_name in case_names:
            # One binding per case on every component, in case order, even if
            # empty: libcosim applies each component's *first* binding.
            bindings.append(etree.Comment(
                f" {case_name}: the parameters the case changes; all others keep the FMU's start values "))
            binding = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
            values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
            parameter_set = etree.SubElement(values, _q("ssv", "ParameterSet"), version="1.0", name=case_name,
                                             description=cases[case_name].title)
            parameters = etree.SubElement(parameter_set, _q("ssv", "Parameters"))
            for name, value in cases[case_name].parameters.get(instance, {}).items():
                v = variables[name]
                try:
                    text = _format_value(v.type, value)
                except (SSPError, TypeError, ValueError) as error:
                    raise SSPError(f"{case_name}: {instance}.{name}: {error}") from None
                parameter = etree.SubElement(parameters, _q("ssv", "Parameter"), name=name)
                typed = etree.SubElement(parameter, _q("ssv", v.type), value=text)
                if v.type == "Real" and v.unit:
                    typed.set("unit", v.unit)
    links = etree.SubElement(system, _q("ssd", "Connections"))
    for source, target in connections:
        (a, a_var), (b, b_var) = _split(source), _split(target)
        etree.SubElement(links, _q("ssd", "Connection"), startElement=a, startConnector=a_var,
                         endElement=b, endConnector=b_var)
    system_annotations = etree.SubElement(system, _q("ssd", "Annotations"))
    oms = etree.SubElement(etree.SubElement(system_annotations, _q("ssc", "Annotation"), type=OMS_ANNOTATION_TYPE),
                           _q("oms", "Annotations"))
    etree.SubElement(etree.SubElement(oms, _q("oms", "SimulationInformation")), _q("oms", "FixedStepMaster"),
                     description="oms-ma", stepSize=repr(float(step_size)))

    units = _units(descriptions)
    if units:
        unit_list = etree.SubElement(root, _q("ssd", "Units"))
        for name in sorted(units):
            unit = etree.SubElement(unit_list, _q("ssc", "Unit"), name=name)
            base = etree.SubElement(unit, _q("ssc", "BaseUnit"))
            *exponents, factor, offset = units[name]
            for e, value in zip(_BASE_UNIT_EXPONENTS, exponents):
                if value:
                    base.set(e, str(value))
            if factor != 1.0:
                base.set("factor", repr(float(factor)))
            if offset != 0.0:
                base.set("offset", repr(float(offset)))

    # The default experiment is that of the first case, whose parameter set
    # is also the one libcosim applies.
    experiment = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0")
    if case_names:
        experiment.set("stopTime", repr(float(cases[case_names[0]].stop_time)))
    annotations = etree.SubElement(experiment, _q("ssd", "Annotations"))
    annotation = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION_TYPE)
    algorithm = etree.SubElement(annotation, _q("osp", "Algorithm"))
    etree.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=repr(float(step_size)))
    return etree.ElementTree(root)


def write_ssp(path, fmu_paths, connections, cases, case_names=None, *, step_size=STEP_SIZE,
              system_name="QuadPayloadSystem", description="Quadcopter with a cable-suspended payload"):
    """Write an SSP archive of the system; return its path.

    ``fmu_paths``: instance -> .fmu file; ``connections``: (source, target)
    as "instance.variable"; ``cases``: name -> Case; ``case_names``: the cases
    whose parameter sets to write, in this order (default: all, in the order
    of ``cases``).  The first is the one libcosim applies.
    """
    fmu_paths = {name: Path(p) for name, p in fmu_paths.items()}
    case_names = list(cases) if case_names is None else list(case_names)
    unknown = [name for name in case_names if name not in cases]
    if unknown:
        raise SSPError(f"unknown case(s) {', '.join(unknown)}; known cases: {', '.join(cases)}")
    if len(set(case_names)) != len(case_names):
        raise SSPError(f"a case is named twice in {case_names}")
    if not step_size > 0:
        raise SSPError(f"step size must be > 0, got {step_size!r}")
    descriptions = _read_model_descriptions(fmu_paths)
    _check(descriptions, connections, {name: cases[name] for name in case_names}, fmu_paths)

    sources, members = {}, {}
    for instance, fmu in fmu_paths.items():
        member = f"resources/{fmu.name}"
        if member in members and members[member] != fmu.resolve():
            raise SSPError(f"two different FMUs are both named {fmu.name}")
        members[member] = fmu.resolve()
        sources[instance] = member
    tree = _ssd_tree(descriptions, sources, connections, cases, case_names, step_size, system_name, description)

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Write next to the target and rename, so that a failure leaves no half archive.
    tmp = path.with_name(path.name + ".tmp")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(SSD_NAME, etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="UTF-8"))
            for member, fmu in members.items():
                zf.write(fmu, member)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# -- reading and validation ------------------------------------------------------------

def _read_ssd_bytes(path):
    """SystemStructure.ssd of an .ssp archive, an extracted SSP folder or a bare .ssd."""
    path = Path(path)
    if path.is_dir():
        path = path / SSD_NAME
    if not path.exists():
        raise SSPError(f"no such file: {path}")
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as zf:
            if SSD_NAME not in zf.namelist():
                raise SSPError(f"{path} has no {SSD_NAME}")
            return zf.read(SSD_NAME)
    return path.read_bytes()


def _read_resource(ssp_or_ssd_path, source):
    """A file the SSD refers to (``source=``), from the archive or from the
    SSD's folder; None if it is not there."""
    path = Path(ssp_or_ssd_path)
    if path.is_file() and zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as zf:
            return zf.read(source) if source in zf.namelist() else None
    resource = (path if path.is_dir() else path.parent) / source
    return resource.read_bytes() if resource.is_file() else None


def _as_archive(path, workdir):
    """fmpy's read_ssd only reads an archive: wrap a bare SSD (and the .ssv
    files next to it) in one."""
    path = Path(path)
    if path.is_file() and zipfile.is_zipfile(path):
        return path
    folder = path if path.is_dir() else path.parent
    archive = Path(workdir) / "wrapped.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr(SSD_NAME, _read_ssd_bytes(path))
        for extra in folder.rglob("*"):
            if extra.suffix in (".ssv", ".ssm", ".ssb") and extra.is_file():
                zf.write(extra, extra.relative_to(folder).as_posix())
    return archive


def read_connections(ssp_or_ssd_path, validate=True):
    """The connections and components of the SSP's top-level system.

    Returns ``(connections, components)``: ``connections`` a list of
    (source "instance.variable", target "instance.variable") in the SSD's
    order, ``components`` a dict instance -> source (e.g.
    "resources/QuadPayloadPlant.fmu") in the SSD's order.  Read with
    ``fmpy.ssp.ssd.read_ssd``, which also validates the SSD against the SSP
    1.0 schema unless ``validate`` is false.
    """
    from fmpy.ssp.ssd import Component, read_ssd

    workdir = tempfile.mkdtemp(prefix="cosim_ssd_")
    try:
        try:
            ssd = read_ssd(str(_as_archive(ssp_or_ssd_path, workdir)), validate=validate)
        except SSPError:
            raise
        except Exception as error:  # read_ssd raises bare Exceptions (e.g. failed validation)
            raise SSPError(f"cannot read {ssp_or_ssd_path}: {error}") from None
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    system = ssd.system
    components = {e.name: e.source for e in system.elements if isinstance(e, Component)}
    connections = []
    for c in system.connections:
        if c.startElement is None or c.endElement is None:
            # A connection to the system's own connectors: our systems have none.
            raise SSPError(f"connection {c.startElement}.{c.startConnector} -> {c.endElement}.{c.endConnector}: "
                           "connections to the system's own connectors are not supported")
        connections.append((f"{c.startElement}.{c.startConnector}", f"{c.endElement}.{c.endConnector}"))
    return connections, components


def stale(ssp_path, system):
    """Why the SSP no longer describes ``system`` (a :class:`cosim.system.System`),
    or None if its components and wiring are the system's: an SSP written by an
    older build must not run silently in place of the current description."""
    try:
        connections, components = read_connections(ssp_path, validate=False)
    except SSPError as error:
        return str(error)
    expected = {name: f"resources/{file}" for name, file in system.fmus.items()}
    if components != expected:
        return f"{ssp_path} holds the components {components}, the {system.name} system {expected}"
    wanted = [tuple(c) for c in system.connections]
    if connections != wanted:
        missing = [c for c in wanted if c not in connections]
        extra = [c for c in connections if c not in wanted]
        return (f"{ssp_path} is older than the {system.name} system in cosim/system.py: its wiring lacks "
                f"{missing or 'nothing'} and has {extra or 'nothing'} beyond it")
    return None


def _schema(name):
    import fmpy.ssp

    folder = Path(fmpy.ssp.__file__).resolve().parent / "schema"
    return etree.XMLSchema(etree.parse(str(folder / name)))


def _schema_problems(schema, element, what):
    if schema.validate(element):
        return []
    return [f"{what}: line {e.line}, column {e.column}: {e.message}" for e in schema.error_log]


def validate_ssd(path):
    """Problems of the SSP's SystemStructure.ssd; an empty list if there are none.

    ``path``: an .ssp archive, an extracted SSP folder or an .ssd file.  The
    SSD is validated with lxml against ``SystemStructureDescription.xsd``, the
    SSP 1.0 schema fmpy ships (lxml has no XML Schema 1.1, so not its
    ``...11.xsd`` variant).  That schema accepts anything inside
    ``ssd:ParameterValues`` (``xs:any``, lax, with no schema for ``ssv``), so
    each inline ``ssv:ParameterSet`` and each ``.ssv`` file a binding refers
    to in an archive is validated against ``SystemStructureParameterValues.xsd``
    as well.  Last come the checks no schema makes and both engines rely on:
    each connection joins an existing output connector to an existing input
    connector, each input at most once.
    """
    try:
        text = _read_ssd_bytes(path)
    except SSPError as error:
        return [str(error)]
    try:
        root = etree.fromstring(text)
    except etree.XMLSyntaxError as error:
        return [f"{SSD_NAME}: not well-formed XML: {error}"]

    problems = _schema_problems(_schema("SystemStructureDescription.xsd"), root, SSD_NAME)
    values_schema = _schema("SystemStructureParameterValues.xsd")
    for component in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        name = component.get("name")
        for binding in component.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            source = binding.get("source")
            inline = binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
            if source is None and not inline:
                problems.append(f"{SSD_NAME}: component {name}: a parameter binding without values or source")
            for parameter_set in inline:
                # Validate a copy: as a document root, as the schema expects.
                copy = etree.fromstring(etree.tostring(parameter_set))
                problems += _schema_problems(values_schema, copy,
                                             f"{SSD_NAME}: {name}: parameter set {parameter_set.get('name')!r}")
            if source is not None:
                data = _read_resource(path, source)
                if data is None:
                    problems.append(f"{SSD_NAME}: component {name}: parameter values {source} not found")
                    continue
                try:
                    problems += _schema_problems(values_schema, etree.fromstring(data), source)
                except etree.XMLSyntaxError as error:
                    problems.append(f"{source}: not well-formed XML: {error}")

    connectors = {}
    for component in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        for c in component.iterfind("ssd:Connectors/ssd:Connector", NS):
            connectors[(component.get("name"), c.get("name"))] = c.get("kind")
    targets = set()
    for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS):
        start = (c.get("startElement"), c.get("startConnector"))
        end = (c.get("endElement"), c.get("endConnector"))
        for (element, connector), kind in ((start, "output"), (end, "input")):
            found = connectors.get((element, connector))
            if found is None:
                problems.append(f"{SSD_NAME}: connection {'.'.join(map(str, start))} -> {'.'.join(map(str, end))}: "
                                f"no connector {connector!r} on element {element!r}")
            elif found != kind:
                problems.append(f"{SSD_NAME}: connection end {element}.{connector} is an {found}, not an {kind}")
        if end in targets:
            problems.append(f"{SSD_NAME}: input {end[0]}.{end[1]} is connected twice")
        targets.add(end)
    return problems


def parameter_set_names(ssp_or_ssd_path):
    """The names of the parameter sets bound to each component, in order:
    instance -> [name, ...] (inline sets and .ssv files alike)."""
    root = etree.fromstring(_read_ssd_bytes(ssp_or_ssd_path))
    names = {}
    for component in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        found = names.setdefault(component.get("name"), [])
        for binding in component.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            inline = binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
            found += [s.get("name") for s in inline]
            source = binding.get("source")
            if source is not None and not inline:
                data = _read_resource(ssp_or_ssd_path, source)
                if data is None:
                    raise SSPError(f"{ssp_or_ssd_path}: parameter values {source} not found")
                found.append(etree.fromstring(data).get("name"))
    return names


def fmu_model_descriptions(ssp_path):
    """instance -> fmpy ModelDescription of each component's FMU in the archive."""
    from fmpy import read_model_description

    _, components = read_connections(ssp_path, validate=False)
    path = Path(ssp_path)
    descriptions = {}
    if path.is_file() and zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as zf:
            for instance, source in components.items():
                try:
                    data = zf.read(source)
                except KeyError:
                    raise SSPError(f"{path}: component {instance}: no {source} in the archive") from None
                descriptions[instance] = read_model_description(io.BytesIO(data))
    else:
        folder = path if path.is_dir() else path.parent
        for instance, source in components.items():
            descriptions[instance] = read_model_description(str(folder / source))
    return descriptions
