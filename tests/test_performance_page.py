"""docs/performance.md's measured figures are generated from
benchmarks/results.json (benchmarks/report.py), not typed by hand."""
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
