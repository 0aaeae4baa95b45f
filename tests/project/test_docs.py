"""Every relative link of the Markdown pages (README.md, docs/, the
components' and the benchmarks' READMEs) reaches a file, and every anchor a
heading of its page (GitHub's anchors: the heading in lower case, spaces to
hyphens, other punctuation dropped)."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "fmus").glob("*/README.md")),
         ROOT / "benchmarks" / "README.md"]


def prose(page):
    """The page without its code blocks (a ``](x)`` in code is no link)."""
    return re.sub(r"```.*?```", "", page.read_text(), flags=re.S)


def anchors(page):
    headings = re.findall(r"^#+\s+(.*?)\s*$", prose(page), re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in headings}


def test_the_anchors_are_githubs():
    assert "tools-that-do-not-run-python" in anchors(ROOT / "docs" / "native-tools.md")
    assert "the-model-and-where-the-paper-is-wrong-or-silent" in anchors(ROOT / "docs" / "paper.md")
    assert "exit-statuses-and-what-is-left-after-each" in anchors(ROOT / "docs" / "errors.md")


def test_the_readme_is_one_screen_that_links_every_docs_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) < 200
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert f"](docs/{page.name}" in readme, f"README.md does not link docs/{page.name}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    links = [t for t in re.findall(r"\]\(([^)\s]+)\)", prose(page)) if not re.match(r"[a-z]+:", t)]
    broken = []
    for target in links:
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{target}: no heading with that anchor")
    assert not broken, broken
