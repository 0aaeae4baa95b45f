"""cosim.sweep(): the sweep of ``python cosim/sweep.py`` from Python, its
table and folder as a result; its configuration errors are the command
line's checks, named by keyword where the command names its flag; a failed
run is a row of the result; the pure models' sweep is the FMUs', to the bit."""
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cosim
from cosim.cases import GENERIC_METRICS
from cosim.run import reproduce_command
from cosim.sweeps import cli as sweep_cli
from cosim.sweeps import execution as sweep_execution

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))  # the workers import this checkout
STOP = 0.5
#: the command's flags and the API's keywords for the same options
FLAGS = {"--set": "parameters", "--vary": "vary", "--runs": "runs", "--workers": "workers",
         "--scheduler": "scheduler", "--stop-time": "stop_time", "--record": "record",
         "--save-series": "save_series", "--seed": "seed"}
SWEEP_FLAG = re.compile("|".join(rf"{flag}\b" for flag in FLAGS))
SPEC = ["case1", "--runs", "3", "--stop-time", str(STOP), "--seed", "4", "--vary", "plant.m_l=uniform:0.3:0.7",
        "--set", "plant.l=0.75"]


@pytest.fixture(scope="module")
def swept(fmu_dir, tmp_path_factory):
    """The same sweep from Python and from the command line."""
    api_out, cli_out = tmp_path_factory.mktemp("api"), tmp_path_factory.mktemp("cli")
    result = cosim.sweep("case1", vary={"plant.m_l": cosim.Uniform(0.3, 0.7)}, runs=3, stop_time=STOP, seed=4,
                         set={"plant.l": 0.75}, fmus=fmu_dir, out=api_out, workers=1)
    done = subprocess.run([sys.executable, str(ROOT / "cosim" / "sweep.py"), *SPEC, "--workers", "1", "--fmus",
                           str(fmu_dir), "--out", str(cli_out), "--no-progress"],
                          capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return result, api_out, cli_out, done.stdout


def without_wall_time(header, rows):
    wall = header.index("wall time s")
    return [row[:wall] + row[wall + 1:] for row in rows]


def test_the_result_is_the_table_the_command_writes(swept):
    result, api_out, cli_out, stdout = swept
    from cosim.sweeps.store import read_table

    header, rows = read_table(cli_out / "runs.csv")
    assert result.folder == api_out and result.complete and result.size == 3
    assert result.columns == header
    assert without_wall_time(result.columns, result.rows) == without_wall_time(header, rows)
    assert result.rows == read_table(api_out / "runs.csv")[1]
    assert (api_out / "sweep.png").stat().st_size > 10_000 and (api_out / "sweep.json").exists()
    # the summary is the command's, but for the folder it names and how each worst run is
    # reproduced: the API's RunSpec (its repr, Python), the command's run.py command
    printed = stdout.split("\nwall time ")[0].replace(str(cli_out), str(api_out)).splitlines()
    summary = result.summary.splitlines()
    assert len(summary) == len(printed) and any(line.startswith("  worst ") for line in summary)
    for mine, theirs in zip(summary, printed):
        if not mine.startswith("  worst "):
            assert mine == theirs
            continue
        head, spec_text = mine.split("): ", 1)
        assert theirs.split("): ", 1)[0] == head
        index = int(head.rsplit("(run ", 1)[1])
        spec = eval(spec_text, {"RunSpec": cosim.RunSpec})
        assert spec == result.run(index) and spec.parameters["plant"]["l"] == 0.75
        assert theirs.split("): ", 1)[1] == reproduce_command(spec)
    assert result.failures == [] and result.ok == sum(r[header.index("all ok")] == "true" for r in rows)


def test_the_columns_are_typed_and_a_row_is_the_run_simulate_gives(swept, fmu_dir):
    """Row 0 against cosim.simulate with its values: the same metrics, to the last digit."""
    result = swept[0]
    m_l = result.column("plant.m_l")
    assert m_l.dtype == float and np.all((0.3 <= m_l) & (m_l <= 0.7)) and len(set(m_l)) == 3
    assert result.column("all ok").dtype == bool and result.column("error").tolist() == ["", "", ""]
    assert result.data.shape == (3, len(result.columns))
    assert np.array_equal(result.data[:, result.columns.index("plant.m_l")], m_l)
    assert np.isnan(result.data[:, -1]).all()  # the error column is text
    seed = int(result.column("plant.noise_seed")[0])
    sim = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir,
                         set={"plant.l": 0.75, "plant.m_l": float(m_l[0]), "plant.noise_seed": seed})
    metrics = sim.metrics()
    assert [row.label for row in metrics] == [m.label for m in GENERIC_METRICS]
    for row in metrics:
        assert result.column(row.label)[0] == row.value, row.label
    with pytest.raises(KeyError, match="no column 'nosuch'"):
        result.column("nosuch")


def test_a_failed_run_is_in_the_result(fmu_dir, tmp_path):
    result = cosim.sweep("case1", vary={"plant.m_l": cosim.Uniform(-0.5, 0.5)}, runs=6, stop_time=STOP, seed=2,
                         fmus=fmu_dir, out=tmp_path, workers=1, plot=False)
    m_l = result.column("plant.m_l")
    assert result.complete and not (tmp_path / "sweep.png").exists()
    assert [index for index, _ in result.failures] == [i for i in range(6) if m_l[i] < 0] != []
    assert all("m_l must be >= 0" in why for _, why in result.failures)
    assert not result.column("all ok")[m_l < 0].any()
    assert all(math.isfinite(v) for v in result.column("peak |theta|")[m_l >= 0])


@pytest.mark.parametrize("options, argv", [
    (dict(vary={"plant.m_l": "uniform:0.7:0.3"}), ["--vary", "plant.m_l=uniform:0.7:0.3"]),
    (dict(vary={"nosuch.m_l": "uniform:0.3:0.7"}), ["--vary", "nosuch.m_l=uniform:0.3:0.7"]),
    (dict(vary={}, runs=0), ["--runs", "0"]),
    (dict(vary={}, estimator="nosuch"), ["--estimator", "nosuch"]),
    (dict(vary={"plant.m_l": "grid:0.3:0.7:3"}, set={"plant.m_l": 0.5}),
     ["--vary", "plant.m_l=grid:0.3:0.7:3", "--set", "plant.m_l=0.5"]),
    (dict(vary={}, workers=2, scheduler="tcp://127.0.0.1:1"), ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]),
    (dict(vary={}, stop_time=0.005), ["--stop-time", "0.005"]),
    (dict(vary={}, record=["plant.x_Q"]), ["--record", "plant.x_Q"]),
])
def test_configuration_errors_are_the_commands_in_the_apis_words(fmu_dir, tmp_path, capsys, monkeypatch, options, argv):
    def no_cluster(*_):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep_execution, "start_client", no_cluster)
    out = tmp_path / "out"
    assert sweep_cli.main(["case1", *argv, "--fmus", str(fmu_dir), "--out", str(out), "--no-progress"]) == 2
    printed = capsys.readouterr().err.strip()
    assert printed.startswith("error: ") and printed.count("error:") == 1
    with pytest.raises(cosim.ConfigurationError) as raised:
        cosim.sweep("case1", fmus=fmu_dir, out=out, **options)
    # the same message but for how it names the options: each flag of the command is the API's keyword
    words = printed[len("error: "):]
    for flag, keyword in FLAGS.items():
        words = re.sub(rf"{flag}\b", keyword, words)
    assert str(raised.value) == words
    assert not SWEEP_FLAG.search(str(raised.value))
    assert not out.exists()


def test_options_of_the_wrong_kind_are_named(fmu_dir, tmp_path):
    with pytest.raises(cosim.ConfigurationError, match="vary: expected a dict such as"):
        cosim.sweep("case1", vary="plant.m_l=uniform:0.3:0.7", fmus=fmu_dir, out=tmp_path / "o")
    with pytest.raises(cosim.ConfigurationError, match="set: expected a dict such as"):
        cosim.sweep("case1", vary={}, set=[("plant.m_l", 0.3)], fmus=fmu_dir, out=tmp_path / "o")
    with pytest.raises(cosim.ConfigurationError, match="vary 'plant.m_l': expected cosim.Uniform, Normal"):
        cosim.sweep("case1", vary={"plant.m_l": (0.3, 0.7)}, fmus=fmu_dir, out=tmp_path / "o")
    with pytest.raises(cosim.ConfigurationError, match="seed must be a whole number >= 0"):
        cosim.sweep("case1", vary={}, runs=2, seed=-1, fmus=fmu_dir, out=tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_a_sweep_of_the_pure_models_gives_the_fmus_rows_to_the_bit(fmu_dir, tmp_path):
    """master="python" runs each run on the pure Python models of the same
    components: every cell of runs.csv but the wall time is the FMUs'."""
    spec = cosim.SweepSpec(cosim.RunSpec("case2", stop_time=1.0, fmus=fmu_dir),
                           vary={"plant.m_l": cosim.Grid(0.4, 0.6, 2), "controller.kp_x": cosim.Normal(1.0, 0.1)},
                           runs=2, seed=3, workers=1, out=tmp_path / "fmus")
    on_fmus = cosim.sweep(spec, plot=False)
    pure = cosim.sweep(spec.replace(run=spec.run.replace(master="python"), out=tmp_path / "pure"), plot=False)
    assert on_fmus.size == pure.size == 4 and on_fmus.failures == pure.failures == []
    assert on_fmus.columns == pure.columns
    assert without_wall_time(on_fmus.columns, on_fmus.rows) == without_wall_time(pure.columns, pure.rows)
    # the folder records the SweepSpec as data, the same sweep for either back-end
    assert (tmp_path / "fmus" / "sweep.json").read_text() == (tmp_path / "pure" / "sweep.json").read_text()
    stored = json.loads((tmp_path / "pure" / "sweep.json").read_text())
    assert stored["vary"] == {"plant.m_l": {"grid": [0.4, 0.6, 2]}, "controller.kp_x": {"normal": [1.0, 0.1]}}
    assert stored["run"]["case"] == "case2" and stored["seed"] == 3 and stored["runs"] == 2


def test_to_pandas_without_pandas_says_how_to_get_it(swept, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pip install pandas"):
        swept[0].to_pandas()


def test_to_pandas(swept):
    pandas = pytest.importorskip("pandas")
    frame = swept[0].to_pandas()
    assert isinstance(frame, pandas.DataFrame) and list(frame.columns) == swept[0].columns
    assert frame["all ok"].dtype == bool and frame["plant.m_l"].tolist() == swept[0].column("plant.m_l").tolist()


def test_cosim_sweep_is_the_function_and_the_script_no_module():
    """``cosim.sweep`` is the API's function; cosim/sweep.py is a command,
    and importing it as a module is refused in one line (the import would
    bind ``cosim.sweep`` to the module)."""
    code = ("import sys, cosim\n"
            "assert cosim.sweep.__module__ == 'cosim.sweeps.api' and 'fmpy' not in sys.modules\n"
            "try:\n"
            "    import cosim.sweep\n"
            "except ImportError as error:\n"
            "    print(error)\n"
            "assert cosim.sweep.__module__ == 'cosim.sweeps.api'\n"
            "try:\n"
            "    cosim.sweep('case99', vary={})\n"
            "except cosim.ConfigurationError as error:\n"
            "    print(error)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    said = done.stdout.splitlines()
    assert said[0].startswith("cosim/sweep.py is the sweep's command"), said
    assert said[1].startswith("unknown case 'case99'"), said


def test_an_unknown_keyword_names_sweep_and_its_keywords():
    """Refused before any worker starts; the keywords listed are the
    signatures' own (the lists cannot drift from them)."""
    import inspect

    from cosim.spec import RUN_KEYWORDS, run_spec
    from cosim.sweeps.api import SWEEP_KEYWORDS, sweep_spec

    assert set(RUN_KEYWORDS) == set(inspect.signature(run_spec).parameters) - {"case"}
    assert set(SWEEP_KEYWORDS) == set(inspect.signature(sweep_spec).parameters) - {"case", "run"}
    with pytest.raises(TypeError) as raised:
        cosim.sweep("case1", vary={}, runs=2, stoptime=3.0)
    assert str(raised.value) == ("sweep() got unexpected keyword 'stoptime'; its keywords are: " + ", ".join(
        sorted((*RUN_KEYWORDS, *SWEEP_KEYWORDS, "plot"))))
