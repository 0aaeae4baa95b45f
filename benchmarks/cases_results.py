"""benchmarks/cases.json: the figures of the benchmarks behind docs/cases.md
(``case5_wind.py``, ``case5_wind.py --case7``, ``envelope.py``), one key each,
with the commit and the date they were measured at; written whole
(quadpayload_util/files.py), never by hand: ``cases_report.py`` makes the page's tables
from it."""
import json
import re
import time
from pathlib import Path

from common import git_commit

ROOT = Path(__file__).resolve().parent.parent
CASES_RESULTS = ROOT / "benchmarks" / "cases.json"


def load(path=CASES_RESULTS):
    return json.loads(Path(path).read_text()) if Path(path).exists() else {}


def store(key, entry, merge=False, path=CASES_RESULTS):
    """Store ``entry`` under ``key`` (with the commit and the date); ``merge``:
    its ``configurations`` join those already stored (a run with ``--only``).
    Returns the path written."""
    from quadpayload_util.files import write_text

    results = load(path)
    if merge and key in results:
        configurations = dict(results[key].get("configurations", {}), **entry.get("configurations", {}))
        entry = dict(entry, configurations=configurations)
    results[key] = dict(entry, commit=git_commit(), date=time.strftime("%Y-%m-%d %H:%M:%S"))
    write_text(Path(path), dumps(results))
    return path


def dumps(results):
    """The file's text: indented, but each innermost list (a metric row) on
    one line (a JSON string holds no raw newline, so only indentation goes)."""
    text = json.dumps(results, indent=1, sort_keys=True)
    text = re.sub(r"\[([^\[\]{}]*)\]", lambda m: "[" + re.sub(r"\n\s*", "", m.group(1)) + "]", text)
    if json.loads(text) != results:  # never: a safeguard for the regular expression
        raise AssertionError("cases.json would not read back as the figures")
    return text + "\n"
