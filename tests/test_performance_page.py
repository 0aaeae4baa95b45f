"""docs/performance.md's and docs/sweeps.md's measured figures are generated
from benchmarks/results.json (benchmarks/report.py), not typed by hand."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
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
