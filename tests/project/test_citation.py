"""CITATION.cff is valid CFF 1.2.0 and says what pyproject.toml says; the
LICENSE is the one pyproject.toml declares."""
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _pyproject():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: tomli is the same module
        tomllib = pytest.importorskip("tomli")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


@pytest.fixture(scope="module")
def citation():
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load((ROOT / "CITATION.cff").read_text())


def test_citation_is_valid_cff_1_2_0(citation):
    """Against the schema of CFF 1.2.0 (tests/data/cff-1.2.0-schema.json,
    from citation-file-format/citation-file-format at its tag 1.2.0, CC-BY-4.0)."""
    import jsonschema

    schema = json.loads((ROOT / "tests" / "data" / "cff-1.2.0-schema.json").read_text())
    jsonschema.Draft7Validator(schema).validate(citation)
    broken = dict(citation, authors=[{"family-names": 3}])
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft7Validator(schema).validate(broken)


def test_citation_says_what_pyproject_says_and_cites_the_paper(citation):
    project = _pyproject()
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert citation["version"] == project["version"]
    assert citation["license"] == project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    paper = citation["preferred-citation"]
    assert paper["title"] in " ".join((ROOT / "README.md").read_text().split())
    seed_title = ("Mathematical Modeling and Control of an Unmanned Aerial System with a Cable Suspended Payload")
    assert paper["title"] == seed_title


def test_the_license_file_is_mit():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n") and "Permission is hereby granted, free of charge" in text
