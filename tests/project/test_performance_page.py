"""docs/performance.md's and docs/sweeps.md's measured figures are generated
from benchmarks/results.json (benchmarks/report.py), not typed by hand."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
import report  # benchmarks/, on pytest's pythonpath (pyproject.toml)


def test_the_page_is_what_the_results_give():
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "report.py"), "--check"], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr


def test_a_figure_typed_by_hand_is_caught():
    page = report.PAGE.read_text()
    results = json.loads(report.RESULTS.read_text())
    label = page.split("label=", 1)[1].split()[0]
    median = results["runs"][label]["variants"]["a"]["median_s"]
    shown = f"{median:.3f}"
    assert shown in page
    edited = page.replace(shown, f"{median * 0.5:.3f}", 1)
    assert report.render(edited, results) == page != edited


def test_a_sweep_figure_typed_by_hand_is_caught():
    page = report.SWEEPS_PAGE.read_text()
    results = json.loads(report.RESULTS.read_text())
    label = page.split(report.SWEEPS_BEGIN, 1)[1].split("label=", 1)[1].split()[0]
    run = results["sweeps"][label]
    wall = next(s["wall_s"] for s in run["sweeps"] if (s["runs"], s["workers"]) == (1000, 2))
    shown = f"| {wall:.1f} s |"
    assert shown in page
    assert f"speedup of 2 workers is {run['speedup_2_workers']:.2f}" in page
    edited = page.replace(shown, f"| {wall * 0.5:.1f} s |", 1)
    assert edited != page and report.render_sweeps(edited, results) == page


def test_an_inline_figure_typed_by_hand_is_caught():
    """The prose figures marked ``<!-- value FILE PATH FORMAT -->`` (docs/fmi3.md,
    docs/master.md) come from the results file: one edited by hand is
    rewritten to what the file gives, and report.py --check fails on it."""
    import common

    page = (ROOT / "docs" / "fmi3.md").read_text()
    results = json.loads(report.RESULTS.read_text())
    shown = f"{results['runs']['fmi3']['per_step']['a_us']:.1f}"
    marked = f"<!-- value results.json runs/fmi3/per_step/a_us .1f -->{shown}<!-- /value -->"
    assert marked in page
    edited = page.replace(marked, marked.replace(f"-->{shown}<", "-->999.9<"))
    assert edited != page and common.render_values(edited) == page
    assert common.render_values("<!-- value results.json runs/latest/instances/per_run/fresh_s ms:.1f -->"
                                "?<!-- /value -->").endswith(
        f"-->{1000 * results['runs']['latest']['instances']['per_run']['fresh_s']:.1f}<!-- /value -->")


def test_an_inline_figure_with_no_such_result_says_which():
    import common
    import pytest

    with pytest.raises(SystemExit, match="results.json has no runs/nothing/here"):
        common.render_values("<!-- value results.json runs/nothing/here .1f -->1<!-- /value -->")


def test_the_generated_pages_name_no_commit():
    """A page speaks to a user who never saw the project's history: the
    generated tables name runs and code by date, never by commit hash or a
    results file's label (those stay in the marker comments)."""
    import re

    import cases_report

    results = json.loads(report.RESULTS.read_text())
    cases = json.loads(cases_report.CASES_RESULTS.read_text())
    commits = {run["commit"].split("-")[0].split("+")[0] for run in results["runs"].values() if run.get("commit")}
    commits |= {t["commit"].split("-")[0] for run in results["instructions"].values() for t in run["trees"].values()}
    commits |= {entry["commit"].split("-")[0] for entry in cases.values()
                if isinstance(entry, dict) and entry.get("commit")}
    assert len(commits) >= 5
    for page in (ROOT / "docs").glob("*.md"):
        shown = re.sub(r"<!--.*?-->", "", page.read_text(), flags=re.S)
        named = sorted(c for c in commits if re.search(rf"\b{c}\b", shown))
        assert not named, f"{page.name} names commits {named}"
        assert not re.search(r"`(sweeps\.|instructions\.)?(round\d|f01fcfd)", shown), page.name
