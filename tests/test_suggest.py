"""Suggested limits: formulas, rounding away from failing, comments and order kept."""
from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from localshade.ci.suggest import suggest_limits, suggest_value
from localshade.errors import InputError

SUITE = """\
# the gate
[defaults]
spp = 4
[defaults.fail]
relmse = 0.05                 # default bound

[[case]]
name = "exact"                # kept comment
scene = "a.xml"
[case.fail]
relmse = 1e-6                 # measured 7.2e-15
[case.warn]
psnr = 120

[[case]]
name = "textbook"
scene = "b.xml"
[case.fail.pixels]
abs = 0.01
rel = 0.05
fraction = 0.5

[[case]]
name = "not-run"
scene = "c.xml"
"""


@dataclass
class Row:
    case: str
    kind: str
    metric: str
    value: float | None
    noise_floor: float | None = None


def test_formulas():
    assert suggest_value("relmse", 0.1, 0.001) == pytest.approx(0.105)
    assert suggest_value("relmse", 0.001, 0.01) == pytest.approx(0.0125)      # k · nf wins
    assert suggest_value("psnr", 40.0, 60.0) == pytest.approx(40 - 10 * math.log10(1.05))
    assert suggest_value("psnr", 40.0, 40.5) == pytest.approx(40.5 - 10 * math.log10(1.25))
    assert suggest_value("pixels", 0.99, 0.0) == 1.0
    assert suggest_value("relmse", 0.0, 0.0) is None                          # no zero limit
    assert suggest_value("psnr", math.inf, None) is None


def test_rewrite_keeps_comments_order_and_untouched_cases():
    rows = [Row("exact", "fail", "relmse", 7.2e-15, 1.3e-15), Row("exact", "warn", "psnr", 145.5, 152.8),
            Row("textbook", "fail", "relmse", 0.65, 0.001), Row("textbook", "fail", "pixels", 0.53, 0.0)]
    s = suggest_limits(SUITE, rows)
    doc = tomllib.loads(s.text)
    exact, textbook, not_run = doc["case"]
    assert exact["fail"]["relmse"] == pytest.approx(1.25 * 1.3e-15, rel=1e-2)
    assert exact["fail"]["relmse"] >= 1.25 * 1.3e-15                          # rounded up, not down
    assert exact["warn"]["psnr"] <= 145.5 - 10 * math.log10(1.05)             # rounded down
    assert textbook["fail"]["relmse"] >= 0.65 * 1.05                          # inherited, now explicit
    assert textbook["fail"]["pixels"]["fraction"] >= 0.53 * 1.05
    assert "fail" not in not_run and not_run["scene"] == "c.xml"
    assert doc["defaults"]["fail"]["relmse"] == 0.05
    for kept in ("# the gate", "# default bound", "# kept comment", 'name = "not-run"'):
        assert kept in s.text
    assert "suggested: measured 7.2e-15 (nf 1.3e-15)" in s.text
    assert s.text.index('"exact"') < s.text.index('"textbook"') < s.text.index('"not-run"')
    assert len(s.changed) == 4, s.changed


def test_worst_layer_sets_the_limit_and_errors_are_kept():
    rows = [Row("exact", "fail", "relmse", 1e-3), Row("exact", "fail", "relmse", 4e-3)]
    s = suggest_limits(SUITE, rows, errored=["textbook"], margin=0.0)
    assert tomllib.loads(s.text)["case"][0]["fail"]["relmse"] == pytest.approx(4e-3)
    assert any("textbook" in k and "errored" in k for k in s.kept)


def test_zero_measurement_keeps_the_limit():
    s = suggest_limits(SUITE, [Row("exact", "fail", "relmse", 0.0, 0.0)])
    assert tomllib.loads(s.text)["case"][0]["fail"]["relmse"] == 1e-6
    assert s.kept and not s.changed


def test_bad_input():
    with pytest.raises(InputError, match="not valid TOML"):
        suggest_limits("[[case]\n", [], label="s.toml")
    with pytest.raises(InputError, match="--margin"):
        suggest_limits(SUITE, [], margin=-1)


def test_inline_pixel_rule_stays_valid_toml():
    """A pixel rule written inline (``pixels = { … }``) gets its comment after the closing brace."""
    text = '[[case]]\nname = "t"\nscene = "b.xml"\n[case.fail]\npixels = { abs = 0.01, rel = 0.05, fraction = 0.05 }\n'
    rows = [Row("t", "fail", "pixels", 0.5295, 0.0)]
    sug = suggest_limits(text, rows)
    print(sug.text)
    doc = tomllib.loads(sug.text)
    assert doc["case"][0]["fail"]["pixels"] == {"abs": 0.01, "rel": 0.05, "fraction": 0.556}
    assert "# suggested: measured 0.5295" in sug.text
