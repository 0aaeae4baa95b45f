"""Build the FMI 3.0 FMUs: ``python build_fmus.py --fmi 3`` (or ``--fmi both``, the default).

Writes ``<out>/fmus3/<Id>.fmu`` for every component of ``build_fmus.COMPONENTS``,
FMI 3.0 co-simulation FMUs built with pythonfmu3 from the same staging as
the FMI 2.0 ones (``build_fmus.stage``, with ``fmus/fmi3_slave.py`` in place of
``fmus/fmi_slave.py``), each with the FMI 3.0 contract layer
(``fmus/native/contract3.c``) in front of pythonfmu3's library, and
``<out>/QuadPayload3.ssp``, the planar system over them (docs/fmi3.md).
"""
import sys
import tempfile
import zipfile
from pathlib import Path

from fmus import build_python
from build_fmus import (_CAUSALITIES, BUILD_ONLY, COMPONENTS, ROOT, STEP_SIZE, _c_string, _shown, compile_contract,
                        have_compiler, stage, table_header)


#: The pythonfmu3 version whose native library fmus/fmi3_slave.py and the
#: FMI 3.0 contract layer (fmus/native/contract3.c) were checked against.
PYTHONFMU3_VERSION = "0.3.4"
#: What every FMI 3.0 FMU carries of fmus/ besides what its component imports.
ALWAYS_SHARED3 = ("build_python.py", "fmi3_slave.py")
#: Not in an FMI 3.0 FMU: the FMI 2.0 binding (it imports pythonfmu).
BUILD_ONLY3 = BUILD_ONLY + ("fmu.py",)

#: The pythonfmu3 entry script.  pythonfmu3's library finds the slave class
#: by a regular expression over this file's lines ("class X(... Fmi3Slave
#: ...):", no parenthesis inside) and then takes the module's attribute X;
#: so the class is bound by a class statement, over the generic adapter.
ENTRY_SCRIPT3 = '''"""pythonfmu3 entry point of {identifier}; the code lives in the {package} package."""
from pythonfmu3 import Fmi3Slave
import {package}.{component}.component as _component
from {package}.fmi3_slave import slave3_of as _slave3_of

_Adapter = _slave3_of(_component.{identifier})


class {identifier}(_Adapter, Fmi3Slave):
    """The FMI 3.0 FMU of {package}.{component}.component.{identifier}."""
'''


def package3(package):
    """The FMI 3.0 FMU's package name: one process may load the FMI 2.0 and
    the FMI 3.0 FMU of a component, and the interpreter they share must not
    take one's modules for the other's."""
    return f"{package}_fmi3"


def build_one3(component, out_dir, contract=True, names=None):
    """Build the FMI 3.0 FMU of ``fmus/<component>/`` into ``out_dir``, from
    the same staging as the FMI 2.0 one (``fmi3_slave`` in place of ``fmi_slave``)."""
    import pythonfmu3
    from pythonfmu3.builder import FmuBuilder as Fmu3Builder

    if pythonfmu3.__version__ != PYTHONFMU3_VERSION:
        raise SystemExit(f"fmus/fmi3_slave.py and fmus/native/contract3.c were checked against pythonfmu3 "
                         f"{PYTHONFMU3_VERSION}'s native library; pythonfmu3 {pythonfmu3.__version__} is installed: "
                         "check its PySlaveInstance.cpp (exceptions, getters' lengths), then update PYTHONFMU3_VERSION")
    identifier, package = names or COMPONENTS[component]
    package = package3(package)
    with tempfile.TemporaryDirectory(prefix=f"stage3_{component}_") as tmp:
        where = Path(tmp)
        # The script is imported as a top-level module named as its file: not
        # the FMI 2.0 FMU's (the identifier), which the same process may have imported.
        script = stage(component, identifier, package, where, ENTRY_SCRIPT3, ALWAYS_SHARED3, BUILD_ONLY3,
                       script_name=f"{identifier}_fmi3")
        fmu = Path(Fmu3Builder.build_FMU(script, dest=out_dir,
                                         project_files=[where / package, where / "requirements.txt",
                                                        where / build_python.RECORD]))
        _drop_foreign_binaries(fmu)
        if contract:
            install_contract3(fmu, identifier)
        for name in [m for m in sys.modules if m == package or m.startswith(package + ".")
                     or m == f"{identifier}_fmi3"]:
            del sys.modules[name]
    return fmu


def _drop_foreign_binaries(fmu):
    """Keep binaries/x86_64-linux only: pythonfmu3 also packs a Windows DLL
    without a contract layer in front of it, which would not keep the
    contract (and whose Python FMU would not find this build's Python)."""
    rebuilt = fmu.with_name(fmu.name + ".tmp")
    try:
        with zipfile.ZipFile(fmu) as old, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as new:
            for item in old.infolist():
                if item.filename.startswith("binaries/") and not item.filename.startswith("binaries/x86_64-linux/"):
                    continue
                new.writestr(item, old.read(item.filename))
        rebuilt.replace(fmu)
    finally:
        rebuilt.unlink(missing_ok=True)


#: The FMI 3.0 contract layer's sources (fmus/native/contract3.c: why and what).
CONTRACT3_SOURCES = ("contract3.c", "python_loader.c", "python_init.c")
CONTRACT3_INNER_SUFFIX = "_pythonfmu3.so"
_TYPES3 = {t: f"T_{t.upper()}" for t in ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                                         "Int64", "UInt64", "Boolean", "String", "Binary", "Clock", "Enumeration")}
_CAUSALITIES3 = dict(_CAUSALITIES, structuralParameter="C_STRUCTURAL_PARAMETER")


def fmi3_headers():
    """The FMI 3.0 headers pythonfmu3's library was built with (fmpy's are of an FMI 3.0 alpha), from the
    installed distribution: a process that loaded an FMI 3.0 FMU may import pythonfmu3 from its resources."""
    from importlib.metadata import distribution

    return Path(distribution("pythonfmu3").locate_file("pythonfmu3/pythonfmu-export/src/fmi"))


def contract3_table(model_description, max_step=STEP_SIZE):
    """The C header of the FMI 3.0 contract layer for one FMU, from its modelDescription."""
    from fmpy import read_model_description

    md = read_model_description(str(model_description), validate=False)
    identifier = md.coSimulation.modelIdentifier
    variables = sorted(md.modelVariables, key=lambda v: v.valueReference)
    for a, b in zip(variables, variables[1:]):
        if a.valueReference == b.valueReference:
            raise SystemExit(f"{identifier}: value reference {a.valueReference} used twice ({a.name}, {b.name})")
    independent = [v for v in variables if v.causality == "independent"]
    if len(independent) != 1 or independent[0].type != "Float64":
        raise SystemExit(f"{identifier}: the contract layer needs exactly one Float64 independent variable")
    arrays = [v.name for v in variables if getattr(v, "dimensions", None)]
    if arrays:
        raise SystemExit(f"{identifier}: the contract layer checks scalars only; arrays: {', '.join(arrays)}")
    default = {"Float64": "continuous", "Float32": "continuous"}
    # Each input and output of a Float64, Int32 or Boolean has a slot in one
    # of the exchange blocks (real or int, in or out), in table order: see
    # "The exchange" in fmus/native/contract3.c.
    slots, counts = [], {}
    for v in variables:
        block = ((v.type == "Float64", v.causality) if v.type in ("Float64", "Int32", "Boolean")
                 and v.causality in ("input", "output") else None)
        slots.append(counts.setdefault(block, 0) if block else -1)
        if block:
            counts[block] += 1
    rows = [(_TYPES3[v.type], v, _CAUSALITIES3[v.causality], default, slot) for v, slot in zip(variables, slots)]
    return table_header(md, [
        ("CONTRACT_IDENTIFIER", _c_string(identifier)),
        ("CONTRACT_TOKEN", _c_string(md.guid)),
        ("CONTRACT_INNER_SUFFIX", _c_string(CONTRACT3_INNER_SUFFIX)),
        ("CONTRACT_MAX_STEP", repr(max_step)),
        ("CONTRACT_TIME_VR", f"{independent[0].valueReference}u"),
        *((f"CONTRACT_N_{kind}_{way.upper()}", counts.get((kind == "REAL", way + "put"), 0))
          for kind in ("REAL", "INT") for way in ("in", "out"))], rows)


def compile_contract3(table, target):
    """Compile the FMI 3.0 contract layer with one FMU's ``table`` (contract3_table) into ``target``."""
    return compile_contract(table, target, CONTRACT3_SOURCES, fmi3_headers(), "the FMI 3.0 contract layer")


def install_contract3(fmu, identifier):
    """Put the FMI 3.0 contract layer in front of ``binaries/x86_64-linux/<id>.so``
    (renamed to ``<id>_pythonfmu3.so``), compiled for this FMU's modelDescription."""
    original = f"binaries/x86_64-linux/{identifier}.so"
    renamed = f"binaries/x86_64-linux/{identifier}{CONTRACT3_INNER_SUFFIX}"
    rebuilt = fmu.with_name(fmu.name + ".tmp")
    with tempfile.TemporaryDirectory(prefix="contract3_") as tmp:
        with zipfile.ZipFile(fmu) as old:
            (Path(tmp) / "modelDescription.xml").write_bytes(old.read("modelDescription.xml"))
            library = compile_contract3(contract3_table(Path(tmp) / "modelDescription.xml"), Path(tmp) / "contract.so")
            try:
                with zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as new:
                    for item in old.infolist():
                        new.writestr(renamed if item.filename == original else item.filename, old.read(item.filename))
                    new.write(library, original)
                rebuilt.replace(fmu)
            finally:
                rebuilt.unlink(missing_ok=True)


def build_all3(out=None, components=tuple(COMPONENTS), quiet=False):
    """Build the FMI 3.0 FMUs into ``<out>/fmus3`` (default: :func:`cosim.locations.build_dir`)."""
    from cosim.locations import build_dir

    out_dir = Path(build_dir() if out is None else out) / "fmus3"
    out_dir.mkdir(parents=True, exist_ok=True)
    contract = have_compiler()
    built = {}
    for component in components:
        built[component] = build_one3(component, out_dir, contract)
        if not quiet:
            print(f"built {_shown(built[component])}")
    ssp = write_fmi3_ssp(out_dir, Path(out))
    if ssp is not None and not quiet:
        print(f"wrote {_shown(ssp)}")
    return built


#: The planar system with its FMI 3.0 FMUs (SSP 1.0: an FMI 3.0 Float64 connector is an ssc:Real).
FMI3_SSP = "QuadPayload3.ssp"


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
