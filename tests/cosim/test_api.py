"""cosim.simulate() (cosim/api.py) against the command line it stands for:
the CSV bytes run.py writes, for every case; the metrics it prints; its
error messages; and the result object's figures, tables and files."""
import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import RUN, assert_lines, assert_png_of

import cosim
from cosim.cases import CASES
from cosim.results import format_metrics, metrics, read_csv

STOP = 1.0
#: run.py's options, as its messages name them
RUN_FLAG = re.compile(r"--(set|swap|estimator|plant|stop-time|algorithm|master|record|fmi|fmus)\b")
ROOT = Path(__file__).resolve().parents[2]


def run_py(fmu_dir, out, case, *extra, stop=STOP):
    done = subprocess.run([*RUN, case, "--no-plot", "--fmus", str(fmu_dir), "--out", str(out),
                           *(["--stop-time", str(stop)] if stop is not None else []), *extra],
                          capture_output=True, text=True)
    return done


@pytest.mark.parametrize("case", list(CASES))
def test_simulate_writes_run_pys_bytes_for_every_case(tmp_path, fmu_dir, case):
    done = run_py(fmu_dir, tmp_path / "cli", case)
    assert done.returncode == 0, done.stderr
    expected = (tmp_path / "cli" / f"{case}.csv").read_bytes()
    for master in ("fmpy", "python"):  # the pure models: the same numbers, so the same bytes
        sim = cosim.simulate(case, stop_time=STOP, fmus=fmu_dir, master=master)
        path = sim.to_csv(tmp_path / master / f"{case}.csv")
        assert path.read_bytes() == expected, master
        # written through a temporary file, yet with the mode of any new file (run.py's)
        assert path.stat().st_mode == (tmp_path / "cli" / f"{case}.csv").stat().st_mode
        assert [p.name for p in path.parent.iterdir()] == [path.name]
    assert len(sim.data) == int(round(STOP / 0.01)) + 1
    # the metrics printed by run.py, line for line
    for line in format_metrics(sim.metrics()).splitlines()[1:]:
        assert line in done.stdout.splitlines()
    # the case's overlay runs, as run.py writes them beside the case
    for name, overlay in sim.overlays().items():
        assert overlay.to_csv(tmp_path / f"{name}.csv").read_bytes() == \
            (tmp_path / "cli" / f"{case}_{name}.csv").read_bytes()
    assert sorted(sim.overlays()) == sorted(name for name, _ in CASES[case].overlays)


@pytest.mark.parametrize("options, cli", [
    (dict(estimator="ekf", set={"plant.m_l": 0.3, "controller": {"kp_x": 1.5}}),
     ["--estimator", "ekf", "--set", "plant.m_l=0.3", "--set", "controller.kp_x=1.5"]),
    (dict(plant="3d", algorithm="jacobi"), ["--plant", "3d", "--algorithm", "jacobi"]),
    (dict(record=["plant.x_Q", "plant.phi_l"]), ["--record", "plant.x_Q,plant.phi_l"]),
    (dict(estimator="truth", set={"plant": {"cable_model": 1, "noise_seed": 7}}),
     ["--estimator", "truth", "--set", "plant.cable_model=1", "--set", "plant.noise_seed=7"]),
])
def test_the_options_mean_what_run_pys_mean(tmp_path, fmu_dir, options, cli):
    done = run_py(fmu_dir, tmp_path, "case1", *cli)
    assert done.returncode == 0, done.stderr
    written = sorted(tmp_path.glob("case1*.csv"))
    assert len(written) == 1
    sim = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, **options)
    assert sim.to_csv(tmp_path / "api" / "run.csv").read_bytes() == written[0].read_bytes()
    if "record" in options:
        assert sim.columns == ["time"] + options["record"] and sim.metrics() == []


def test_set_takes_both_forms_and_changes_the_run(fmu_dir):
    flat = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, set={"plant.m_l": 0.3})
    nested = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, set={"plant": {"m_l": 0.3}})
    default = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir)
    assert np.array_equal(flat.data, nested.data)
    assert not np.array_equal(flat.data, default.data)


def test_metrics_and_ok_judge_the_run_by_the_cases_bounds(tmp_path, fmu_dir):
    whole = cosim.simulate("case1", fmus=fmu_dir, master="python")
    columns, data = whole.columns, whole.data
    want = metrics(CASES["case1"], columns, data, whole=True)
    assert [tuple(row) for row in whole.metrics()] == want
    assert whole.ok and all(row.ok is not False for row in whole.metrics())
    assert any(row.ok for row in whole.metrics())
    # case 4's first seconds: the cable goes slack, the bound on slack steps fails
    slack = cosim.simulate("case4", stop_time=2.0, fmus=fmu_dir)
    assert not slack.ok
    failed = [row.label for row in slack.metrics() if row.ok is False]
    assert failed == ["steps with a slack cable"]
    assert slack.column("plant.cable_slack").sum() == dict((r.label, r.value) for r in slack.metrics())[failed[0]]
    with pytest.raises(KeyError, match="no column 'plant.nothing'"):
        slack.column("plant.nothing")


def test_configuration_errors_name_keywords_in_the_api_and_flags_on_the_command_line(tmp_path, fmu_dir):
    """The same check refuses the same run from both; the API's message
    names its keyword, run.py's (exit status 2) its flag, and neither the
    other's: (keywords, run.py's arguments, the API's words, run.py's words)."""
    missing = tmp_path / "Missing.fmu"
    cases = [
        (dict(case="case99"), ["case99"], "unknown case 'case99'", "unknown case 'case99'"),
        (dict(case="case1", estimator="kalman"), ["case1", "--estimator", "kalman"],
         "unknown estimator 'kalman'", "unknown estimator 'kalman'"),
        (dict(case="case1", set={"plant.m_lx": 1.0}), ["case1", "--set", "plant.m_lx=1.0"], "m_lx", "m_lx"),
        (dict(case="case1", set={"plant": {"m_l": "heavy"}}), ["case1", "--set", "plant.m_l=heavy"],
         "set plant.m_l: 'heavy' is not a number or a boolean", "--set 'plant.m_l=heavy': 'heavy' is not a number"),
        (dict(case="case1", stop_time=0.005), ["case1", "--stop-time", "0.005"],
         "stop time 0.005 is not a whole number of 0.01 s steps", "stop time 0.005 is not a whole number of 0.01 s steps"),
        (dict(case="case1", swap={"estimator": str(missing)}), ["case1", "--swap", f"estimator={missing}"],
         f"swaps['estimator']: no file {missing}", f"--swap estimator={missing}: no file {missing}"),
        (dict(case="case1", swap={"filter": str(missing)}), ["case1", "--swap", f"filter={missing}"],
         "swaps['filter']: no instance 'filter'", f"--swap filter={missing}: no instance 'filter'"),
        (dict(case="case1", master="libcosim", algorithm="jacobi"),
         ["case1", "--master", "libcosim", "--algorithm", "jacobi"],
         "algorithm applies to the fmpy and python masters", "--algorithm applies to the fmpy and python masters"),
        (dict(case="case1", record=[]), ["case1", "--record", ""],
         "record: name at least one output", "--record: name at least one output"),
        (dict(case="case1", fmus=tmp_path / "nowhere"), ["case1", "--fmus", str(tmp_path / "nowhere")],
         "nowhere", "nowhere"),
    ]
    for options, cli, api_words, cli_words in cases:
        options.setdefault("fmus", fmu_dir)
        if "--fmus" not in cli:
            cli += ["--fmus", str(fmu_dir)]
        done = subprocess.run([*RUN, *cli, "--no-plot", "--out", str(tmp_path / "out")], capture_output=True, text=True)
        assert done.returncode == 2, (cli, done.stderr)
        assert "Traceback" not in done.stderr and cli_words in done.stderr, (cli, done.stderr)
        with pytest.raises(cosim.ConfigurationError) as raised:
            cosim.simulate(**options)
        message = str(raised.value)
        assert api_words in message, (options, message)
        assert not RUN_FLAG.search(message), (options, message)  # no flag of run.py's in the API's words
    with pytest.raises(cosim.ConfigurationError, match="master 'simulink': choose one of fmpy, python"):
        cosim.simulate("case1", master="simulink", fmus=fmu_dir)


def test_the_command_lines_text_is_read_into_the_spec_of_the_same_keywords(tmp_path):
    from cosim.run import build_parser, reproduce_command, spec_of

    argv = ["case2", "--set", "plant.m_l=0.4", "--set", "controller.use_estimate=false", "--set",
            "plant.noise_seed=7", "--estimator", "ekf", "--stop-time", "2.5", "--algorithm", "jacobi",
            "--swap", f"estimator={tmp_path / 'X.fmu'}", "--master", "python", "--record", "plant.x_Q,plant.z_Q"]
    spec = spec_of(build_parser().parse_args(argv))
    assert spec == cosim.RunSpec("case2", parameters={"plant": {"m_l": 0.4, "noise_seed": 7},
                                                      "controller": {"use_estimate": False}},
                                 estimator="ekf", stop_time=2.5, algorithm="jacobi",
                                 swaps={"estimator": tmp_path / "X.fmu"}, master="python",
                                 record=["plant.x_Q", "plant.z_Q"])
    assert type(spec.parameters["plant"]["noise_seed"]) is int
    assert type(spec.parameters["controller"]["use_estimate"]) is bool
    # the command that reproduces a spec is read back into that spec
    again = spec_of(build_parser().parse_args(reproduce_command(spec).split()[2:]))
    assert again == spec


def test_a_runspec_is_values_checked_by_kind_and_read_back_from_its_repr(fmu_dir):
    spec = cosim.RunSpec("case1", parameters={"plant.m_l": 0.4, "controller": {"tau_M": 0.1}}, stop_time=1,
                         master="python")
    assert spec.parameters == {"plant": {"m_l": 0.4}, "controller": {"tau_M": 0.1}} and spec.stop_time == 1.0
    assert eval(repr(spec), {"RunSpec": cosim.RunSpec}) == spec
    assert cosim.RunSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    with pytest.raises(TypeError):
        spec.parameters["plant"]["m_l"] = 0.5  # read-only: a spec is a value
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.case = "case2"
    for fields, words in [(dict(stop_time="1"), "stop_time must be a number of seconds or None, got '1'"),
                          (dict(parameters={"plant.m_l": "0.3"}), "parameters plant.m_l: '0.3' is not a number"),
                          (dict(parameters={"plant": 0.3}), "parameters 'plant': expected instance.name"),
                          (dict(fmi=4), "fmi 4: choose 2 (FMI 2.0) or 3 (FMI 3.0)"),
                          (dict(record=[1]), "record: expected output names")]:
        with pytest.raises(cosim.ConfigurationError, match=re.escape(words)):
            cosim.RunSpec("case1", **fields)
    # the keywords make the same spec; simulate(spec) is simulate(case, **keywords)
    by_keywords = cosim.simulate("case1", set={"plant.m_l": 0.4, "controller.tau_M": 0.1}, stop_time=1.0,
                                 master="python")
    assert by_keywords.spec == spec
    np.testing.assert_array_equal(cosim.simulate(spec).data, by_keywords.data)
    with pytest.raises(cosim.ConfigurationError, match=r"spec.replace\(stop_time=...\)"):
        cosim.simulate(spec, stop_time=2.0)


def test_an_fmu_failure_is_in_the_result(tmp_path, fmu_dir):
    done = run_py(fmu_dir, tmp_path, "case1", "--set", "plant.m_l=-1")
    assert done.returncode == 1
    sim = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, set={"plant.m_l": -1.0})
    assert f"error: {sim.error}" in done.stderr.splitlines()
    assert not sim.ok and len(sim.data) == 0
    assert sim.to_csv(tmp_path / "api.csv").read_bytes() == (tmp_path / "case1.csv").read_bytes()


def test_plot_draws_the_cases_figure_from_the_run(tmp_path, fmu_dir):
    sim = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, master="python")
    run_py(fmu_dir, tmp_path, "case1")
    columns, data = read_csv(tmp_path / "case1.csv")
    c = {name: data[:, j] for j, name in enumerate(columns)}
    figure = sim.plot(tmp_path / "api.png")
    assert_lines(figure.axes[0], [("commanded x_d", c["time"], c["trajectory.x_d"]), ("x_Q", c["time"], c["plant.x_Q"])])
    assert_png_of(tmp_path / "api.png", figure)
    # another run drawn with it (the EKF), dashed
    ekf = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, master="python", estimator="ekf")
    both = sim.plot(also={"EKF in the loop": ekf})
    assert [line.get_label() for line in both.axes[0].lines] == \
        ["commanded x_d", "x_Q (CDKF in the loop)", "x_Q (EKF in the loop)"]
    np.testing.assert_array_equal(both.axes[0].lines[2].get_ydata(), ekf.column("plant.x_Q"))
    case3 = cosim.simulate("case3", stop_time=STOP, fmus=fmu_dir, master="python").plot()
    np.testing.assert_array_equal(case3.axes[2].lines[1].get_ydata(),
                                  cosim.simulate("case3", stop_time=STOP, fmus=fmu_dir).column("plant.y_Q"))
    import matplotlib.pyplot as plt

    plt.close("all")


def test_animate_and_to_pandas(tmp_path, fmu_dir):
    from PIL import Image

    sim = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, master="python")
    path = sim.animate(tmp_path / "case1.gif", fps=5)
    with Image.open(path) as gif:
        assert gif.n_frames == 6
    pandas = pytest.importorskip("pandas", reason="pandas is optional")
    frame = sim.to_pandas()
    assert list(frame.columns) == sim.columns
    np.testing.assert_array_equal(frame.to_numpy(), sim.data)
    assert isinstance(frame, pandas.DataFrame)


def test_to_pandas_without_pandas_says_how_to_get_it(fmu_dir, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    sim = cosim.simulate("case1", stop_time=0.1, fmus=fmu_dir, master="python")
    with pytest.raises(ImportError, match="pip install pandas"):
        sim.to_pandas()


def test_import_cosim_loads_no_fmi_library_until_simulate_runs():
    code = ("import sys, cosim\n"
            "assert callable(cosim.Simulation) and 'fmpy' not in sys.modules\n"
            "print(sorted(m for m in ('fmpy', 'pythonfmu') if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_swap_with_either_master_is_run_pys_swap(tmp_path, fmu_dir):
    eso = fmu_dir / "CableAngleESO.fmu"
    # case 1: the CDKF's ports are the ESO's (case 5's EKF takes the thrust and the pitch too)
    done = run_py(fmu_dir, tmp_path, "case1", "--swap", f"estimator={eso}")
    assert done.returncode == 0, done.stderr
    for master in ("fmpy", "python"):
        sim = cosim.simulate("case1", stop_time=STOP, fmus=fmu_dir, swap={"estimator": eso}, master=master)
        assert sim.to_csv(tmp_path / master / "case1.csv").read_bytes() == (tmp_path / "case1.csv").read_bytes()
    default = cosim.simulate("case5", stop_time=STOP, fmus=fmu_dir, master="python")
    assert not np.array_equal(default.data, sim.data), "the swap changed the run"


@pytest.mark.parametrize("keywords, named", [({"out": "results"}, "'out'"), ({"plot": False, "stoptime": 3}, "'plot', 'stoptime'")])
def test_an_unknown_keyword_names_simulate_and_its_keywords(keywords, named):
    with pytest.raises(TypeError) as raised:
        cosim.simulate("case1", **keywords)
    message = str(raised.value)
    assert message.startswith(f"simulate() got unexpected keyword{'s' if ',' in named else ''} {named}"), message
    assert message.endswith("its keywords are: algorithm, estimator, fmi, fmus, master, parameters, plant, record, "
                            "set, stop_time, swap, swaps"), message
    assert "run_spec" not in message
    assert ("to_csv(path)" in message) == ("out" in keywords or "plot" in keywords)


def test_an_fmu_of_fmpys_own_after_a_run_still_prints_its_messages(fmu_dir, capsys):
    """fmpy's formatting proxy keeps the master's dispatcher after a run; the
    messages of an FMU that fmpy.simulate_fmu runs on its default callbacks
    then reach fmpy's own printer, as without the master."""
    import fmpy

    cosim.simulate("case1", stop_time=0.05, fmus=fmu_dir)
    capsys.readouterr()
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
        fmpy.simulate_fmu(str(fmu_dir / "QuadPayloadPlant.fmu"), start_values={"m_l": -1.0}, stop_time=0.05)
    assert "[ERROR] invalid parameter or initial value: m_l must be >= 0, got -1.0" in capsys.readouterr().out
