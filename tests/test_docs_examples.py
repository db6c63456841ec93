"""Every TOML example in docs/ parses with the parser it documents (the docs cannot drift)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def _examples(name: str) -> list[str]:
    text = (ROOT / "docs" / name).read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert blocks, f"docs/{name} has no TOML example"
    return blocks


@pytest.mark.parametrize("text", _examples("suite-format.md"))
def test_suite_examples_parse(text):
    from localshade.ci.suite import parse_suite
    suite = parse_suite(text, ROOT / "example.toml")   # scenes resolve against the repository root
    assert suite.cases
    for case in suite.cases:
        assert Path(case.scene).is_file()


@pytest.mark.parametrize("text", _examples("study-format.md"))
def test_study_examples_parse(text):
    from localshade.study.grid import parse_study
    study = parse_study(tomllib.loads(text), ROOT / "example.toml")
    assert study.name


def test_readme_links_the_formats():
    readme = (ROOT / "README.md").read_text()
    for doc in ("docs/suite-format.md", "docs/study-format.md"):
        assert doc in readme, f"README does not link {doc}"
