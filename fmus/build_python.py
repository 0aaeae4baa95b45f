"""The Python that built an FMU, recorded in its resources, and numpy from it.

A host that does not run Python (a C or C++ tool) gets an interpreter from a
shared libpython that the FMU's C layer loads (``fmus/native/python_loader.c``).
That interpreter starts from its own installation, not from the virtual
environment or site-packages the FMU was built in, so numpy may be missing
from its ``sys.path``.  The build therefore writes ``resources/build_python.txt``
(:func:`record`): the building interpreter's version, libpython, libpython's
soname and site-packages.  The shim reads the first three to find a
libpython; the FMU's package calls :func:`find_numpy` when it is imported,
before anything imports numpy, which appends the recorded site-packages to
``sys.path`` if numpy cannot be imported as the interpreter started.  Nothing
changes in a host that already has numpy (fmpy, libcosim, ecos), and no
environment variable of the host process is touched.

Runs inside the FMU: the standard library only.
"""
import importlib.util
import os
import sys

RECORD = "build_python.txt"
#: The environment variable that names the libpython file to load (read by the shim).
LIBPYTHON_VARIABLE = "QUADPAYLOAD_LIBPYTHON"


def record():
    """The text of ``build_python.txt`` for the running (building) interpreter."""
    import site
    import sysconfig

    import numpy

    version = f"{sys.version_info[0]}.{sys.version_info[1]}"
    soname = sysconfig.get_config_var("INSTSONAME") or f"libpython{version}.so.1.0"
    if ".so" not in soname:  # a static build names its .a here
        soname = f"libpython{version}.so.1.0"
    lines = ["# The Python that built this FMU: the FMU's C layer loads this libpython",
             "# (or the soname) when the host has none; the FMU's package adds these",
             "# site-packages when numpy is not importable otherwise.",
             f"version {version}"]
    libpython = os.path.join(sysconfig.get_config_var("LIBDIR") or "", soname)
    if os.path.isfile(libpython):
        lines.append(f"libpython {os.path.realpath(libpython)}")
    lines.append(f"soname {soname}")
    # The prefix of the standard library that libpython belongs to: without
    # it, an embedded interpreter finds its home from "python3" on PATH, which
    # in a host's plain environment is the system's Python, not this one.
    lines.append(f"home {os.path.realpath(sys.base_prefix)}")
    folders = [os.path.dirname(os.path.dirname(os.path.realpath(numpy.__file__)))]
    folders += [os.path.realpath(p) for p in site.getsitepackages()]
    for folder in dict.fromkeys(folders):
        lines.append(f"site-packages {folder}")
    return "\n".join(lines) + "\n"


def read_record(path):
    """``build_python.txt`` as {key: [values]} ({} if there is none)."""
    found = {}
    try:
        with open(path, encoding="utf-8") as file:
            for line in file:
                key, _, value = line.strip().partition(" ")
                if key and not key.startswith("#") and value:
                    found.setdefault(key, []).append(value)
    except OSError:
        return {}
    return found


def find_numpy(resources):
    """Make numpy importable in this interpreter, or raise ImportError saying
    what is missing, where it looked and what to do.

    ``resources``: the FMU's resources folder.  The recorded site-packages
    are added only to the Python version that built the FMU (numpy's
    compiled modules are for that version) and only if they exist.
    """
    if importlib.util.find_spec("numpy") is not None:
        return []
    built = read_record(os.path.join(resources, RECORD))
    here = f"{sys.version_info[0]}.{sys.version_info[1]}"
    version = (built.get("version") or ["unknown"])[0]
    folders = built.get("site-packages", [])
    added = []
    if version == here:
        for folder in folders:
            if os.path.isdir(folder) and folder not in sys.path:
                sys.path.append(folder)
                added.append(folder)
        importlib.invalidate_caches()
        if importlib.util.find_spec("numpy") is not None:
            return added
    if not folders:
        looked = f"the FMU records no site-packages ({os.path.join(resources, RECORD)})"
    elif version != here:
        looked = (f"the build's site-packages are for Python {version}, not this Python {here}, "
                  f"so they were not used")
    else:
        looked = "it is not in the build's site-packages either (" + ", ".join(
            f"{f}{'' if os.path.isdir(f) else ': missing'}" for f in folders) + ")"
    raise ImportError(
        f"numpy is missing: the Python {here} that runs this FMU ({sys.prefix}) cannot import it, and {looked}. "
        f"Install numpy for it ({sys.prefix}/bin/python{here} -m pip install numpy), or set "
        f"{LIBPYTHON_VARIABLE} to the libpython of a Python that has numpy")
