"""Instantiation that cannot crash or hang the host: fmi2Instantiate and
fmi3InstantiateCoSimulation with a resource location that is NULL, empty,
not a file: URI, a folder that does not exist or one without the FMU's
entry script, an empty GUID, and a Python that cannot start (PYTHONHOME
wrong) return NULL with one message naming what is wrong.

Each call is made by the C script hosts (tests/data/c/script_host.c,
script_host3.c) in a process of its own with an empty environment, so that
an abort or a SIGSEGV fails the test rather than the suite; the script
host's exit status 0 says the host lived on.  The fmpy master refuses
``--swap`` of such an FMU with status 2."""
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from helpers import C_SOURCES, GCC, compile_c
from fmus import build

ROOT = Path(__file__).parents[2]



@pytest.fixture(scope="module")
def fmu3_dir(fmu_dir):
    return fmu_dir.parent / "fmus3"

@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    if GCC is None:
        pytest.skip("gcc is not installed: the C hosts cannot be compiled")
    where = tmp_path_factory.mktemp("hosts")
    host2 = compile_c(C_SOURCES / "script_host.c", where / "script_host")
    host3 = where / "script_host3"
    done = subprocess.run([GCC, "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(build.fmi3_headers()),
                           str(C_SOURCES / "script_host3.c"), "-o", str(host3), "-ldl"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return host2, host3


@pytest.fixture(scope="module")
def unzipped(fmu_dir, fmu3_dir, tmp_path_factory):
    where = tmp_path_factory.mktemp("unzipped")
    out = {}
    for key, path in (("plant", fmu_dir / "QuadPayloadPlant.fmu"), ("container", fmu_dir / "QuadPayloadClosedLoop.fmu"),
                      ("plant3", fmu3_dir / "QuadPayloadPlant.fmu")):
        if path.exists():
            out[key] = (read_model_description(str(path)), Path(extract(str(path), unzipdir=str(where / key))))
    # the resources folder without the entry script (slavemodule.txt names it)
    broken = where / "no_entry"
    shutil.copytree(out["plant"][1] / "resources", broken)
    (broken / (broken / "slavemodule.txt").read_text().strip()).with_suffix(".py").unlink()
    out["no_entry"] = broken
    return out


def instantiate(host, binary, location, guid, tmp_path, env=None, lines=("new 0 0",)):
    script = tmp_path / "script.txt"
    script.write_text("\n".join([f"fmu {location} {guid}", *lines, ""]))
    done = subprocess.run([str(host), str(binary), str(script)], capture_output=True, text=True,
                          env={} if env is None else env, timeout=120)
    assert done.returncode == 0, f"the host ended with {done.returncode}: {done.stderr[-2000:]}"
    return done


def binary2(unzipped, key):
    md, where = unzipped[key]
    return md, where / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"


LOCATIONS2 = {
    "NULL": "fmuResourceLocation is NULL",
    "EMPTY": "fmuResourceLocation is empty",
    "http://example.com/resources": "is not a file: URI",
    "file:///nonexistent/resources": "the folder /nonexistent/resources does not exist",
}


@pytest.mark.parametrize("location", list(LOCATIONS2))
@pytest.mark.parametrize("key", ["plant", "container"])
def test_fmi2_instantiate_with_a_bad_resource_location_returns_null_and_says_why(hosts, unzipped, key, location,
                                                                                 tmp_path):
    if key not in unzipped:
        pytest.skip("the closed loop is not built")
    md, binary = binary2(unzipped, key)
    done = instantiate(hosts[0], binary, location, md.guid, tmp_path)
    assert "new 0 null" in done.stdout
    assert LOCATIONS2[location] in done.stderr, done.stderr


def test_fmi2_instantiate_without_the_entry_script_returns_null_and_says_why(hosts, unzipped, tmp_path):
    md, binary = binary2(unzipped, "plant")
    done = instantiate(hosts[0], binary, unzipped["no_entry"].as_uri(), md.guid, tmp_path)
    assert "new 0 null" in done.stdout
    assert "the entry script QuadPayloadPlant.py is missing" in done.stderr, done.stderr


def test_fmi2_instantiate_with_an_empty_guid_returns_null(hosts, unzipped, tmp_path):
    md, binary = binary2(unzipped, "plant")
    done = instantiate(hosts[0], binary, (unzipped["plant"][1] / "resources").as_uri(), "EMPTY", tmp_path)
    assert "new 0 null" in done.stdout and "the GUID is empty" in done.stderr, done.stderr


@pytest.mark.parametrize("location, expected", [
    ("NULL", "resourcePath is NULL"), ("EMPTY", "resourcePath is empty"),
    ("/nonexistent/resources/", "the folder /nonexistent/resources does not exist"),
    ("NO_ENTRY", "the entry script QuadPayloadPlant_fmi3.py is missing")])
def test_fmi3_instantiate_with_a_wrong_resource_path_returns_null_at_once(hosts, unzipped, location, expected,
                                                                          tmp_path):
    md, where = unzipped["plant3"]
    if location == "NO_ENTRY":
        broken = tmp_path / "no_entry3"
        shutil.copytree(where / "resources", broken)
        (broken / (broken / "slavemodule.txt").read_text().strip()).with_suffix(".py").unlink()
        location = f"{broken}/"
    binary = where / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so"
    done = instantiate(hosts[1], binary, location, md.guid, tmp_path)  # the timeout: it must return
    assert "new 0 null" in done.stdout
    assert expected in done.stderr, done.stderr


@pytest.mark.parametrize("home", ["/nonexistent", "/usr"])
@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_python_that_cannot_start_ends_in_null_and_a_message_naming_pythonhome(hosts, unzipped, home, fmi, tmp_path):
    if fmi == "2":
        md, binary = binary2(unzipped, "plant")
        host, location = hosts[0], (unzipped["plant"][1] / "resources").as_uri()
    else:
        md, where = unzipped["plant3"]
        host, location = hosts[1], f"{where / 'resources'}/"
        binary = where / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so"
    done = instantiate(host, binary, location, md.guid, tmp_path, env={"PYTHONHOME": home},
                       lines=["new 0 0", "new 1 0"])
    assert "new 0 null" in done.stdout and "new 1 null" in done.stdout, done.stdout
    # the message leads with PYTHONHOME and what to do; what Python itself
    # said ("No module named '_struct'") comes only after, as its detail
    messages = [line.split("logStatusError: ", 1)[1] for line in done.stderr.splitlines() if "logStatusError" in line]
    assert len(messages) == 2, done.stderr
    for message in messages:
        lead, detail = message.split(". Detail: ")
        assert lead.startswith(f"cannot start Python for this FMU: PYTHONHOME is set to {home}, which is not the "
                               "home (the prefix) of the Python whose libpython the FMU loaded"), message
        assert "unset PYTHONHOME, or set it to " in lead, message
        assert "No module named" not in lead and "init_fs_encoding" not in lead, message
        assert ("No module named '_struct'" if home == "/usr" else "init_fs_encoding") in detail, message


def test_the_master_refuses_to_swap_in_an_fmu_that_cannot_instantiate(fmu_dir, tmp_path):
    """An estimator FMU whose archive lacks its entry script: the fmpy
    master refuses it before anything runs, with status 2 (its
    fmi2Instantiate would return NULL, see above)."""
    source = fmu_dir / "CableAngleESO.fmu"
    broken = tmp_path / "BrokenESO.fmu"
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(broken, "w", zipfile.ZIP_DEFLATED) as new:
        for item in old.infolist():
            if item.filename != "resources/CableAngleESO.py":
                new.writestr(item, old.read(item.filename))
    done = subprocess.run([sys.executable, str(ROOT / "cosim" / "run.py"), "case1", "--no-plot", "--stop-time", "0.1",
                           "--out", str(tmp_path / "out"), "--fmus", str(fmu_dir), "--swap", f"estimator={broken}"],
                          capture_output=True, text=True, timeout=300, cwd=str(ROOT),
                          env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 2, done.stdout + done.stderr
    assert done.stderr.strip() == (f"error: estimator: {broken} has no resources/CableAngleESO.py, the entry script "
                                   "its resources/slavemodule.txt names: the archive is incomplete")

