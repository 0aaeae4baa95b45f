"""FMU and SSP archives the project did not build: checked before any
engine unpacks them; FMUs that cannot run here, or whose fmi2Instantiate
fails, end in one message; runs too long for the memory, and --out names
too long for the file system, are refused before they start."""
import stat
import subprocess
import zipfile
from pathlib import Path

import pytest

from quadpayload_util.archives import ArchiveError, archive_problems, check_archive
from helpers import CHECKOUT_ENV, DATA, RUN, build_test_fmu

ROOT = Path(__file__).resolve().parents[2]


def copy_with(source, target, extra=(), drop=lambda name: False):
    """A copy of the archive ``source`` with the entries ``extra`` ((ZipInfo
    or name, data) pairs) added and the entries ``drop`` names left out."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for item in old.infolist():
            if not drop(item.filename):
                new.writestr(item, old.read(item))
        for info, data in extra:
            new.writestr(info, data)
    return target


def symlink_entry(name, target):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target


@pytest.fixture
def canary(tmp_path):
    """A path in the temporary folder that an escaping entry would create."""
    return tmp_path / "escaped" / "canary.txt"


@pytest.mark.parametrize("master", ["fmpy", "libcosim", "ecos"])
def test_an_fmu_entry_that_climbs_out_is_refused_before_anything_unpacks_it(fmu_dir, tmp_path, canary, master):
    climbing = "../" * 12 + str(canary).lstrip("/")
    slip = copy_with(fmu_dir / "CableAngleCDKF.fmu", tmp_path / "slip.fmu", [(climbing, "gotcha")])
    done = subprocess.run([*RUN, "case1", "--stop-time", "0.1", "--no-plot", "--master", master, "--fmus",
                           str(fmu_dir), "--out", str(tmp_path / "out"), "--swap", f"estimator={slip}"],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip() == (f"error: refused to unpack --swap estimator={slip}: entry {climbing!r} climbs out "
                                   "of the archive's folder ('..'): an archive entry must stay inside the archive's "
                                   "folder")
    assert not canary.exists() and not canary.parent.exists()
    assert not (tmp_path / "out" / "case1.csv").exists()


@pytest.mark.parametrize("entry, words", [
    (("/tmp/abs.txt", "x"), "is an absolute path"),
    (("C:/Windows/abs.txt", "x"), "is an absolute path"),
    (("resources\\..\\..\\up.txt", "x"), "climbs out of the archive's folder"),
    (symlink_entry("resources/link", "/etc"), "is a symbolic link"),
])
def test_each_kind_of_unsafe_entry_is_named(fmu_dir, tmp_path, entry, words):
    bad = copy_with(fmu_dir / "CableAngleCDKF.fmu", tmp_path / "bad.fmu", [entry])
    with pytest.raises(ArchiveError) as error:
        check_archive(bad)
    name = entry[0] if isinstance(entry[0], str) else entry[0].filename
    assert f"entry {name!r} {words}" in str(error.value)
    # the project's own archives pass
    assert check_archive(fmu_dir / "CableAngleCDKF.fmu") == fmu_dir / "CableAngleCDKF.fmu"
    assert archive_problems(str(fmu_dir.parent / "QuadPayload.ssp"), "ssp") == []


def test_an_fmu_inside_an_ssp_is_checked_too(fmu_dir, tmp_path):
    """--fmus: the system's SSP in the folder's parent holds the FMUs as
    resources; one of them with a climbing entry stops the run (exit 2)."""
    build = tmp_path / "build"
    (build / "fmus").mkdir(parents=True)
    for fmu in fmu_dir.glob("*.fmu"):
        (build / "fmus" / fmu.name).write_bytes(fmu.read_bytes())
    for ssp in fmu_dir.parent.glob("*.ssp"):
        (build / ssp.name).write_bytes(ssp.read_bytes())
    bad_fmu = copy_with(fmu_dir / "CableAngleCDKF.fmu", tmp_path / "inner.fmu", [("../../up.txt", "x")])
    copy_with(fmu_dir.parent / "QuadPayload.ssp", build / "QuadPayload.ssp",
              [("resources/CableAngleCDKF.fmu", bad_fmu.read_bytes())],
              drop=lambda name: name == "resources/CableAngleCDKF.fmu")
    done = subprocess.run([*RUN, "case1", "--stop-time", "0.1", "--no-plot", "--fmus", str(build / "fmus"),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert done.returncode == 2
    assert (f"refused to unpack {build / 'QuadPayload.ssp'}: resources/CableAngleCDKF.fmu: entry '../../up.txt' "
            "climbs out") in done.stderr


@pytest.mark.parametrize("master", ["fmpy", "libcosim"])
def test_an_fmu_without_a_linux64_library_is_refused_before_anything_runs(fmu_dir, tmp_path, master):
    # binaries for another platform only (the build keeps none but linux64: a Windows library stands in)
    nobin = copy_with(fmu_dir / "CableAngleCDKF.fmu", tmp_path / "nobin.fmu",
                      extra=[("binaries/win64/CableAngleCDKF.dll", b"MZ")],
                      drop=lambda name: name.startswith("binaries/linux64/"))
    done = subprocess.run([*RUN, "case1", "--stop-time", "0.1", "--no-plot", "--master", master, "--fmus",
                           str(fmu_dir), "--out", str(tmp_path / "out"), "--swap", f"estimator={nobin}"],
                          capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (f"error: estimator: {nobin} has no binaries/linux64/CableAngleCDKF.so, so it "
                                   "cannot run on this machine (it has binaries for win64)")


@pytest.mark.parametrize("master", ["fmpy", "libcosim"])
def test_an_fmu_whose_instantiate_fails_is_one_message_with_its_log(fmu_dir, tmp_path, master):
    failing = build_test_fmu(DATA / "failing_init" / "FailingInit.py", tmp_path)
    done = subprocess.run([*RUN, "case1", "--stop-time", "0.1", "--no-plot", "--master", master, "--fmus",
                           str(fmu_dir), "--out", str(tmp_path / "out"), "--swap", f"estimator={failing}"],
                          capture_output=True, text=True)
    assert done.returncode == 1, done.stderr
    assert "Traceback (most recent call last)" not in done.stderr
    assert "calibration file swing.cal not found in the FMU's resources" in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1
    if master == "fmpy":
        assert errors[0].startswith(f"error: estimator failed during loading: fmi2Instantiate of {failing} "
                                    "returned NULL; the FMU logged: ")


@pytest.mark.parametrize("stop_time", ["1e8", "1e12"])
@pytest.mark.parametrize("master", ["fmpy", "libcosim"])
def test_a_run_too_long_for_the_memory_is_refused_with_its_size(fmu_dir, tmp_path, stop_time, master):
    from cosim.validate import available_memory

    rows = int(float(stop_time) / 0.01) + 1
    done = subprocess.run([*RUN, "case1", "--stop-time", stop_time, "--no-plot", "--master", master, "--fmus",
                           str(fmu_dir), "--out", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2
    message = done.stderr.strip()
    gib = 8 * rows * 32 / 2**30  # the time and the 31 outputs of plant, estimator, trajectory and controller
    assert message.startswith(f"error: the results of {rows} communication points x 32 columns would need "
                              f"{gib:.4g} GiB of memory; ")
    assert gib > available_memory() / 2**30
    assert not (tmp_path / "case1.csv").exists()


def test_an_out_name_too_long_for_the_file_system_is_the_usual_message(fmu_dir, tmp_path):
    long = tmp_path / ("a" * 300)
    for command in ([*RUN, "case1", "--stop-time", "0.1", "--no-plot", "--fmus", str(fmu_dir)],
                    [*RUN[:1], str(ROOT / "cosim" / "sweep.py"), "case1", "--runs", "2", "--stop-time", "0.1",
                     "--fmus", str(fmu_dir)]):
        done = subprocess.run([*command, "--out", str(long)], capture_output=True, text=True,
                              env=CHECKOUT_ENV)
        assert done.returncode == 2
        assert done.stderr.strip() == f"error: --out {long}: cannot be used (file name too long)"
