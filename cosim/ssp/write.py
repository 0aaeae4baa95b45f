"""Writing a system and its cases as an SSP archive (see :mod:`cosim.ssp` for why it is written so)."""
import math
import os
import zipfile
from pathlib import Path

from lxml import etree

from cosim import validate
from quadpayload_util.files import atomic_path
from cosim.system import STEP_SIZE

from .common import (_BASE_UNIT_EXPONENTS, _KINDS, _TYPES, FMU_TYPE, NS, OMS_ANNOTATION_TYPE, OSP_ANNOTATION_TYPE,
                     SSD_NAME, SSPError, _q, _split)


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
            if validate.value_type(v) != "Real" or not v.unit or v.causality not in _KINDS or v.unit not in defined:
                continue
            b = defined[v.unit]
            base = tuple(getattr(b, e) for e in _BASE_UNIT_EXPONENTS) + (b.factor, b.offset)
            if units.setdefault(v.unit, base) != base:
                raise SSPError(f"unit {v.unit!r} of {instance}.{v.name} is defined differently in another FMU")
    return units


def _ssd_tree(descriptions, sources, connections, cases, case_names, step_size, system_name, description):
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=NS,
                         version="1.0", name=system_name, generationTool="quadpayload-fmi cosim.ssp")
    system = etree.SubElement(root, _q("ssd", "System"), name=system_name, description=description)
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for instance, md in descriptions.items():
        component = etree.SubElement(elements, _q("ssd", "Component"), name=instance, type=FMU_TYPE,
                                     source=sources[instance], implementation="CoSimulation")
        connectors = etree.SubElement(component, _q("ssd", "Connectors"))
        for v in md.modelVariables:
            if v.causality not in _KINDS:
                continue
            kind = validate.value_type(v)  # an FMI 3.0 Float64 is an SSP 1.0 Real
            if kind not in _TYPES:
                raise SSPError(f"{instance}.{v.name}: {v.type} connectors are not supported")
            connector = etree.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=_KINDS[v.causality])
            typed = etree.SubElement(connector, _q("ssc", kind))
            if kind == "Real" and v.unit:  # SSP has a unit only on Real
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
                kind = validate.value_type(v)
                try:
                    text = _format_value(kind, value)
                except (SSPError, TypeError, ValueError) as error:
                    raise SSPError(f"{case_name}: {instance}.{name}: {error}") from None
                parameter = etree.SubElement(parameters, _q("ssv", "Parameter"), name=name)
                typed = etree.SubElement(parameter, _q("ssv", kind), value=text)
                if kind == "Real" and v.unit:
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
    # Written whole or not at all (quadpayload_util/files.py): a failure leaves no half archive.
    with atomic_path(path, needed=sum(os.path.getsize(fmu) for fmu in members.values())) as tmp:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(SSD_NAME, etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="UTF-8"))
            for member, fmu in members.items():
                zf.write(fmu, member)
    return path
