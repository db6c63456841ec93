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


def _readme_section(title: str) -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


def test_readme_ci_section_documents_the_plugin_and_check():
    """The README's CI section names every option and ini option the pytest plugin registers,
    its marker, check's exit codes and --suggest-limits, and holds a CI job that runs check with
    --junit (#15 item 3); the pyproject example matches this repository's own setting."""
    import argparse
    from localshade.ci import pytest_plugin
    from localshade.cli import check as check_cli

    class Parser:                       # records what pytest_addoption registers
        def __init__(self):
            self.options, self.inis = [], []

        def getgroup(self, *a, **k):
            return self

        def addoption(self, *names, **kw):
            self.options += [n for n in names if n.startswith("--")]

        def addini(self, name, *a, **kw):
            self.inis.append(name)

    p = Parser()
    pytest_plugin.pytest_addoption(p)
    ci = _readme_section("CI")
    missing = [o for o in p.options + p.inis if f"`{o}" not in ci]
    assert p.options and not missing, missing
    assert "`localshade`" in ci and "marker" in ci
    assert "error 2 > fail 1 > pass 0" in ci
    ap = argparse.ArgumentParser()
    check_cli.add_arguments(ap)
    for opt in ("--suggest-limits", "--margin", "--noise-floor-factor", "--update-references", "--quiet",
                "--junit", "--report"):
        assert opt in ap._option_string_actions and opt in ci, opt
    job = re.findall(r"```yaml\n(.*?)```", ci, flags=re.S)
    assert job and "pip install" in job[0] and re.search(r"localshade check \S+ --junit", job[0])
    yaml = pytest.importorskip("yaml")
    steps = yaml.safe_load(job[0])["jobs"]["render-gate"]["steps"]          # the job is valid YAML
    assert any("localshade check" in str(s.get("run", "")) for s in steps)
    toml_block = re.findall(r"```toml\n(.*?)```", ci, flags=re.S)[0]
    ours = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert tomllib.loads(toml_block)["tool"]["pytest"]["ini_options"]["localshade_suite"] == ours["localshade_suite"]
    assert (ROOT / ours["localshade_suite"][0]).is_file()
