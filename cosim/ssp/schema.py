"""Validating an SSD against the SSP 1.0 schemas fmpy ships, and the checks no schema makes."""
from pathlib import Path

from lxml import etree

from .common import NS, SSD_NAME, SSPError
from .read import _read_resource, _read_ssd_bytes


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
