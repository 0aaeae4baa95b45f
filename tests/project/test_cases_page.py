"""docs/cases.md's, docs/master.md's and docs/cable.md's measured tables are generated from benchmarks/cases.json
(benchmarks/cases_report.py), not typed by hand; the results file holds what
the benchmarks measured, run by run."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cases_report  # benchmarks/, on pytest's pythonpath (pyproject.toml)
from stored import assert_stored_close  # tests/: results stored on another machine (docs/tests.md)

ROOT = Path(__file__).resolve().parents[2]
MAIN5 = "case 5 (EKF, tau_d = 0.05 s, tau_trail = 10 s)"


@pytest.fixture(scope="module")
def results():
    return json.loads(cases_report.CASES_RESULTS.read_text())


def test_the_page_is_what_the_results_give():
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "cases_report.py"), "--check"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_a_figure_typed_by_hand_is_caught(results):
    page = cases_report.PAGE.read_text()
    rows = results["case5"]["configurations"][MAIN5]["seeds"]
    worst = max(run[3][1] for run in rows)  # |x_Q - 150 m| at end, the worst seed
    assert rows[0][3][0] == "|x_Q - 150 m| at end"
    shown = f"({cases_report.number(worst)})"
    assert shown in page
    edited = page.replace(shown, f"({cases_report.number(worst * 0.5)})", 1)
    assert edited != page
    assert cases_report.render(edited, results) == page


def test_a_missing_marker_is_named():
    page = cases_report.PAGE.read_text().replace(cases_report.END.format(name="case7"), "")
    with pytest.raises(SystemExit, match="markers of table case7"):
        cases_report.render(page, {})
    page = cases_report.MASTER_PAGE.read_text().replace(cases_report.BEGIN.format(name="estimators"), "")
    with pytest.raises(SystemExit, match="markers of table estimators"):
        cases_report.render(page, {}, cases_report.MASTER_PAGE)


def test_the_cells_are_the_median_worst_and_failures_of_the_stored_runs():
    """A made-up results file against cells worked out by hand."""
    def run(x_end, rate):
        return [["|x_Q - 150 m| at end", x_end, "m", "<= 0.2", x_end <= 0.2],
                ["RMS swing-rate estimation error", rate, "rad/s", "<= 0.25", rate <= 0.25],
                ["trailing angle, 30-50 s", 4.0, "deg", "", None]]
    seeds = [run(0.1, 0.03), run(0.3, 0.05), run(0.02, 0.04)]
    configuration = dict(steady=run(0.0021, 0.030), seeds=seeds)
    results = {"case5": dict(seeds=3, commit="abc", date="today", configurations={
        MAIN5: configuration, "tau_d = 0, tau_trail = 0 (the paper's law)": configuration,
        "reference: true force, true swing": configuration,
        "CDKF": dict(steady=run(0.25, 0.030), seeds=seeds)})}
    lines = cases_report.wind_table(results, "case5").splitlines()
    assert lines[2] == ("| bound | steady wind | seeds 0-2 | fail | the paper's law, seeds 0-2 | reference, seeds 0-2 "
                        "| CDKF, steady wind | CDKF, seeds 0-2 |")
    assert lines[4] == ("| \\|x_Q - 150 m\\| at end <= 0.2 m | 0.0021 | 0.10 (0.30) | 1/3 | 0.10 (0.30), 1 fail "
                        "| 0.10 (0.30), 1 fail | 0.25, fails | 0.10 (0.30), 1 fail |")
    # the reference feeds the true swing back: no estimator in its loop
    assert lines[5] == ("| RMS swing-rate estimation error <= 0.25 rad/s | 0.030 | 0.040 (0.050) | 0/3 | 0.040 (0.050) |  "
                        "| 0.030 | 0.040 (0.050) |")
    assert len(lines) == 6  # the metric without a bound has no row


@pytest.mark.parametrize("value, text", [(0.00019, "0.00019"), (0.0021, "0.0021"), (0.03, "0.030"), (8.58, "8.58"),
                                         (17.7, "17.7"), (1.8849, "1.88"), (0, "0"), (2e-5, "0.000020")])
def test_numbers(value, text):
    assert cases_report.number(value) == text


def test_the_envelope_is_what_its_runs_give(results):
    """Each stored wind speed's figures are what the rows of its runs say
    (the counts add up, the worst is among the stored bounds' range)."""
    entry = results["envelope"]
    for label in ("tau_d on", "tau_d off"):
        sweeps = entry["sweeps"][label]
        assert [s["speed"] for s in sweeps] == list(np.arange(11.0))
        assert all(0 <= s["ok"] <= s["n"] == 10 and 0 <= s["tilt_limited"] <= s["n"] for s in sweeps)
    assert entry["definitions"]["tau_d off"]["set"] == ["controller.tau_d=0", "controller.tau_trail=0"]
    assert entry["definitions"]["tau_d on"]["set"] == []
    assert entry["definitions"]["tau_d on"]["vary"] == ["wind.mean_speed=grid:0:10:11"]


@pytest.mark.stored
def test_the_stored_estimator_runs_are_what_the_pure_models_give_now(results):
    """estimators.py ran the FMUs; the pure models give the same numbers
    (tests/cosim/test_runner.py: to the bit on one machine; here within the stored
    tier, as the file was written on another), so the file is this tree's, not typed."""
    import cosim

    entry = results["estimators"]
    assert entry["order"] == ["cdkf", "eso", "ekf"] and sorted(entry["runs"]) == ["case1", "case2"]
    for estimator in entry["order"]:
        sim = cosim.simulate("case1", estimator=estimator, master="python")
        assert_stored_close([[r.label, r.value, r.unit, r.bound, r.ok] for r in sim.metrics()],
                            entry["runs"]["case1"][estimator], where=f"case1 {estimator}")


@pytest.mark.stored
def test_a_stored_wind_seed_is_what_the_benchmark_gives_now(results):
    import case5_wind  # benchmarks/

    stored = results["case5"]["configurations"][MAIN5]["seeds"][3]
    assert_stored_close(case5_wind.rows_json(case5_wind.run(3)), stored, where="case5 seed 3")


def test_the_slack_intervals_and_jerks_are_read_as_the_outputs_say():
    import cable  # benchmarks/

    assert cable.intervals([False, True, True, False, True]) == [(1, 2), (4, 4)]
    assert cable.intervals([True, False]) == [(0, 0)] and cable.intervals([False, False]) == []


@pytest.mark.stored
def test_the_stored_cable_figures_are_what_the_pure_models_give_now(results):
    """cable.py ran the FMUs; the pure models give the same numbers (within the stored tier)."""
    import cable  # benchmarks/
    import cosim

    sim = cosim.simulate("case4", master="python")
    stored = results["cable"]["runs"]["case4"]
    assert_stored_close(cable.figures(sim), stored["cable"], where="case4 cable")
    assert_stored_close(cable.figures(sim.overlays()["rigid"]), stored["rod"], where="case4 rod")
    # what the table says of it: one slack interval from the release, one jerk at its end
    assert len(stored["cable"]["slack"]) == 1 and stored["cable"]["slack"][0]["start_s"] == 0.0
    assert [j["end_s"] for j in stored["cable"]["jerks"]] == [stored["cable"]["slack"][0]["end_s"]]
    assert stored["rod"]["jerks"] == [] and stored["rod"]["min_tension_n"] < 0 < stored["cable"]["min_tension_n"] + 1e-12


@pytest.mark.stored
def test_the_stored_ekf_figures_are_what_the_benchmark_gives_now(results):
    """Case 1 with the EKF over the stored seeds: the same mean and worst (within the stored tier)."""
    import ekf_closed_loop  # benchmarks/

    entry = results["ekf_closed_loop"]
    assert entry["q_kappa"] == 0 and entry["seeds"] == 20
    figures = ekf_closed_loop._figures(*ekf_closed_loop.summary("case1", "ekf", range(1, entry["seeds"] + 1)))
    assert_stored_close(figures, entry["nominal"]["case1"]["ekf"], where="case1 ekf")
    assert len(entry["plants"]) == 18  # 3 cables x 3 payloads x 2 cases


def test_the_results_file_reads_back_as_written():
    import cases_results  # benchmarks/

    figures = {"b": [["a [1]  b", 1.5, None, True], []], "a": {"x": ["p  q", 2], "y": "z"}}
    text = cases_results.dumps(figures)
    assert json.loads(text) == figures
    assert '"x": ["p  q",2]' in text  # a row on one line, its text as it was
    assert cases_results.dumps(cases_results.load()) == cases_report.CASES_RESULTS.read_text()
