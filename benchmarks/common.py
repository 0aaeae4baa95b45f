"""What the benchmark scripts share: the commit a tree is at, the options of
the scripts that store case figures, and rewriting (or checking) the docs
pages generated from the results files."""
import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def git_commit(root=ROOT):
    """``git describe --always --dirty`` of the tree at ``root`` (None without git)."""
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=root, capture_output=True,
                              text=True).stdout.strip() or None
    except OSError:
        return None


def case_figures_parser(description):
    """The options of a script that runs cases and stores their figures in benchmarks/cases.json."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--master", choices=("fmpy", "python"), default="fmpy",
                        help="the FMUs through the fmpy master (default) or the pure models")
    parser.add_argument("--no-store", action="store_true", help="print only: leave benchmarks/cases.json as it is")
    return parser


def update_pages(pages, results, source, script, check):
    """Each ``(page, render)`` rewritten from ``results`` (``render(text,
    results)``) and its inline figures from their files
    (:func:`render_values`), written whole; with ``check``, nothing written
    and 1 if a page is not what the results give."""
    status = 0
    for page, render in pages:
        text = page.read_text()
        new = render_values(render(text, results))
        if check:
            if new != text:
                print(f"{page} differs from what {source} gives: run python {script}", file=sys.stderr)
                status = 1
        elif new != text:
            from quadpayload_util.files import write_text  # files written whole (quadpayload_util/files.py)

            write_text(page, new)
            print(f"wrote {page}")
    return status


#: A figure in a docs page's prose, from a results file:
#: ``<!-- value FILE PATH FORMAT -->text<!-- /value -->``, PATH the keys
#: separated by "/", FORMAT a format spec, optionally after a scale
#: ("ms:.1f": seconds shown in ms; "us:", "pct:" likewise).
VALUE = re.compile(r"<!-- value (\S+) (\S+) (\S+) -->(.*?)<!-- /value -->", re.S)
_SCALES = {"ms": 1e3, "us": 1e6, "pct": 1e2}


def render_values(text, folder=ROOT / "benchmarks"):
    """``text`` with every inline figure rewritten from its results file."""
    files = {}

    def value(match):
        name, path, spec = match.group(1), match.group(2), match.group(3)
        if name not in files:
            files[name] = json.loads((Path(folder) / name).read_text())
        data = files[name]
        for key in path.split("/"):
            try:
                data = data[int(key)] if isinstance(data, list) else data[key]
            except (KeyError, IndexError, ValueError):
                raise SystemExit(f"{name} has no {path} (no {key!r}): the figure {match.group(0)!r}") from None
        scale, _, fmt = spec.rpartition(":") if spec.split(":")[0] in _SCALES else ("", "", spec)
        shown = format(data * _SCALES[scale] if scale else data, fmt)
        return f"<!-- value {name} {path} {spec} -->{shown}<!-- /value -->"

    return VALUE.sub(value, text)
