"""The HTML report in a real browser: headless Chromium loads every image, the tables are there, and
a screenshot of the page is not blank.

The report's own inline script sets ``document.body.dataset.imagesOk`` once the page has loaded
(``"true"`` when every ``img`` is ``complete`` with ``naturalWidth > 0``); ``--dump-dom`` shows it.
Screenshots are kept in ``reports/screenshots/`` (``report.png``: a check report of two real tiny
renders; ``study.png``: a study report) for a person to look at.

Needs Chromium (Debian package ``chromium``); skipped with the reason when it is absent.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "study"
SHOTS = REPO / "reports" / "screenshots"


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        p = shutil.which(name)
        if p:
            return p
    return "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None


CHROMIUM = _chromium()
if CHROMIUM is None:
    pytest.skip("headless Chromium not found (Debian: apt-get install -y chromium; `make browser` does it "
                "as root)", allow_module_level=True)


def chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess:
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--disable-extensions", "--hide-scrollbars", f"--user-data-dir={profile}",
             "--virtual-time-budget=10000"]
    r = subprocess.run([CHROMIUM, *flags, *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"chromium exited {r.returncode}: {r.stderr[-2000:]}"
    return r


def body_data(dom: str) -> dict:
    m = re.search(r"<body([^>]*)>", dom)
    assert m, "no <body> in the dumped DOM"
    return dict(re.findall(r'data-([\w-]+)="([^"]*)"', m.group(1)))


def check_page(index: Path, tmp: Path, shot: Path, *, height: int = 1700) -> str:
    """Open ``index`` headless: every image loads; save a screenshot; return the dumped DOM."""
    dom = chromium(["--dump-dom", index.as_uri()], tmp / "profile-dom").stdout
    data = body_data(dom)
    n_img = index.read_text(encoding="utf-8").count("<img ")
    assert data.get("images-ok") == "true", f"images not all loaded: {data}"
    assert int(data["images-total"]) == n_img > 0
    assert data["images-broken"] == "0"
    out = tmp / "shot.png"
    chromium([f"--screenshot={out}", f"--window-size=1280,{height}", index.as_uri()], tmp / "profile-shot")
    import matplotlib.image
    img = matplotlib.image.imread(out)
    assert img.shape[0] == height and img.shape[1] == 1280
    assert float(np.var(img[..., :3])) > 1e-3, "screenshot is blank"
    SHOTS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out, shot)
    return dom


@pytest.fixture(scope="module")
def check_report(tmp_path_factory, mi):
    """A check-style report of two real 32×32 renders of the tiny scene, one with its ladder."""
    from localshade.measure.compare import compare_frames
    from localshade.local.config import PHYSICAL, TEXTBOOK
    from localshade.measure.ladder import run_ladder
    from localshade.reference.direct import render_reference
    from localshade.local.render import render_local
    from localshade.report.html import write_check_report
    scene = DATA / "tiny_sphere.xml"
    kw = dict(spp=4, resolution=(32, 32))
    ref = render_reference(scene, seed=0, **kw)
    nf = render_reference(scene, seed=1, **kw)
    records = []
    for name, model, limit in (("textbook vs direct", TEXTBOOK, 1e-3), ("physical vs direct", PHYSICAL, 0.5)):
        loc = render_local(scene, model, seed=0, **kw)
        cmp = compare_frames(ref, loc, noise_floor=nf)
        v = cmp.metrics["relmse"]
        records.append({"name": name, "reference": ref, "local": loc, "comparison": cmp,
                        "status": "fail" if v > limit else "pass",
                        "info": {"scene": "tests/data/study/tiny_sphere.xml", "spp": 4, "resolution": "32x32"},
                        "verdicts": [{"kind": "fail", "layer": "beauty", "metric": "relmse", "op": "<=",
                                      "limit": limit, "value": v, "status": "FAIL" if v > limit else "ok",
                                      "noise_floor": cmp.noise_floor.metrics["relmse"]}]})
    rungs, _ = run_ladder(scene, reference=ref, **kw)
    records[0]["ladder"] = rungs
    out = tmp_path_factory.mktemp("browser") / "report"
    return write_check_report(records, out, title="localshade check: browser test")


def test_check_report_in_chromium(check_report, tmp_path):
    dom = check_page(check_report, tmp_path, SHOTS / "report.png")
    assert dom.count('class="metrics"') == 2
    assert 'class="summary"' in dom and 'class="verdicts"' in dom and 'class="ladder"' in dom
    assert "textbook vs direct" in dom and "+ shadows" in dom


def test_study_report_in_chromium(tmp_path):
    from localshade.study.grid import load_study
    from localshade.report.study import write_study_outputs
    from localshade.study.runner import run_study
    shutil.copy(DATA / "tiny_sphere.xml", tmp_path / "tiny_sphere.xml")
    (tmp_path / "s.toml").write_text('''
[study]
name = "browser"
scenes = ["tiny_sphere.xml"]
spp = 1
resolution = "16x16"
metrics = ["relmse", "flip"]
[grid]
"param.alpha" = [0.1, 0.3]
''')
    res = run_study(load_study(tmp_path / "s.toml"), tmp_path / "study", report=write_study_outputs)
    dom = check_page(res.report, tmp_path, SHOTS / "study.png", height=2400)
    assert 'class="results"' in dom and "relmse vs param.alpha" in dom
