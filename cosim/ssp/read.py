"""Reading an SSP: its wiring, parameter sets and FMUs; whether it is older than its system."""
import io
import shutil
import tempfile
import zipfile
from pathlib import Path

from lxml import etree

from .common import NS, SSD_NAME, SSPError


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
