"""HTML reports: every name escaped, every link inside the folder, every linked file present.

Most reports here are built from small synthetic frames (no rendering); one comes from a tiny study.
"""
from __future__ import annotations

import html.parser
import shutil
import urllib.parse
from pathlib import Path

import numpy as np
import pytest

from localshade.report import html as R
from localshade.cli import main
from localshade.errors import InputError
from localshade.io.exr import write_exr
from localshade.io.frame import Frame

EVIL = "<script>alert(1)</script>"
EVIL_ESCAPED = "&lt;script&gt;alert(1)&lt;/script&gt;"
DATA = Path(__file__).resolve().parent / "data" / "study"


def frame(seed=0, bump=0.0, size=(12, 16)) -> Frame:
    h, w = size
    rng = np.random.default_rng(seed)
    ramp = np.linspace(0.05, 1.5, w)[None, :] * np.ones((h, 1))
    rgb = np.stack([ramp * s for s in (1.0, 0.7, 0.4)], -1) + 0.01 * rng.random((h, w, 3))
    rgb[3:6, 4:9] += bump
    f = Frame({})
    f.set_layer("", rgb, ("R", "G", "B"))
    f.channels["A"] = np.ones((h, w), np.float32)
    return f


class Links(html.parser.HTMLParser):
    """Collects every src/href, every id, the <script> count and the text."""

    def __init__(self):
        super().__init__()
        self.links, self.ids, self.scripts, self.tables, self.imgs = [], set(), 0, 0, 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "script":
            self.scripts += 1
            assert "src" not in a, "scripts must be inline"
        if tag == "link":
            raise AssertionError(f"<link> element (external resource): {a}")
        if tag == "table":
            self.tables += 1
        if tag == "img":
            self.imgs += 1
        for k in ("src", "href", "srcset", "action", "data", "poster"):
            if k in a:
                self.links.append((tag, k, a[k]))
        if "id" in a:
            self.ids.add(a["id"])
        for k, v in a.items():
            assert not k.startswith("on"), f"inline event handler {k}={v!r}"


def check_folder(root: Path, page: Path | None = None) -> Links:
    """Assert that ``page`` (default root/index.html) links only to existing files inside ``root``."""
    page = page or root / "index.html"
    text = page.read_text(encoding="utf-8")
    assert "url(" not in text and "@import" not in text     # no CSS-fetched resources
    p = Links()
    p.feed(text)
    assert p.links, "no links at all?"
    for tag, attr, url in p.links:
        assert not url.lower().startswith(("http:", "https:", "//", "/", "file:", "data:", "javascript:")), url
        if url.startswith("#"):
            assert url[1:] in p.ids, f"anchor {url} has no target"
            continue
        rel = urllib.parse.unquote(url.split("#")[0])
        assert ".." not in Path(rel).parts, url
        target = (page.parent / rel).resolve()
        assert root.resolve() in target.parents, f"{tag} {attr}={url} leaves the folder"
        assert target.is_file(), f"{tag} {attr}={url}: missing file"
    return p


# ---- escaping ----------------------------------------------------------------------------------

def test_every_name_is_escaped(tmp_path):
    ref, loc, nf = frame(0), frame(0, bump=0.3), frame(1)
    rec = R.CaseRecord(
        name=EVIL, reference=ref, local=loc, noise_floor=nf, status=EVIL, description=EVIL,
        info={EVIL: EVIL, "scene": f"scenes/{EVIL}.xml"},
        verdicts=[{"metric": EVIL, "layer": EVIL, "limit": 0.1, "value": 0.2, "status": EVIL, "note": EVIL,
                   EVIL: EVIL}],
        ladder=[{"name": EVIL, "change": EVIL, "metrics": {"relmse": 0.1, EVIL: 1.0}},
                {"name": "+ shadows", "change": "x", "metrics": {"relmse": 1e-9, EVIL: 0.5}}])
    index = R.write_check_report([rec, {"name": EVIL + "2", "reference": ref, "local": loc, "status": "pass"}],
                                 tmp_path / "rep", title=EVIL)
    text = index.read_text(encoding="utf-8")
    assert EVIL not in text
    assert "<script>alert" not in text and "alert(1)</script>" not in text
    assert text.count(EVIL_ESCAPED) >= 10
    p = check_folder(tmp_path / "rep")
    assert p.scripts == 1                     # our one inline script, nothing injected
    assert p.tables >= 5                      # summary, info, metrics, limits, ladder ...


def test_links_stay_inside_and_files_exist(tmp_path):
    ref, loc = frame(0), frame(0, bump=0.2)
    src = tmp_path / "in"
    src.mkdir()
    write_exr(src / "ref.exr", ref)
    write_exr(src / "loc.exr", loc)
    index = R.write_case_report(src / "ref.exr", src / "loc.exr", tmp_path / "rep", name="pair",
                                noise_floor=src / "ref.exr")
    p = check_folder(tmp_path / "rep")
    files = {urllib.parse.unquote(u) for _, _, u in p.links if not u.startswith("#")}
    # the EXRs are copied in, three exposures of each image, two error maps
    assert {"case-001/local.exr", "case-001/reference.exr", "case-001/noise-floor.exr"} <= files
    assert {f"case-001/{r}-{t}.png" for r in ("local", "reference") for t in ("m2", "0", "p2")} <= files
    assert {"case-001/error-abs.png", "case-001/error-flip.png"} <= files
    assert (tmp_path / "rep" / R.MARKER).is_file()
    # the inputs are named (as text) but not linked where they were
    assert not [u for u in files if "in/" in u or u.endswith(("ref.exr", "loc.exr"))]
    assert str(src / "ref.exr") in index.read_text()


def test_previews_are_srgb_of_scaled_radiance(tmp_path):
    import matplotlib.image
    ref = frame(0)
    R.write_case_report(ref, ref, tmp_path / "rep", name="same")
    k = R.auto_exposure(ref.rgb)
    png = matplotlib.image.imread(tmp_path / "rep" / "case-001" / "reference-0.png")[..., :3]
    expect = R.tonemap(ref.rgb, scale=k) / 255.0
    assert np.abs(png - expect).max() < 1e-6
    assert R.tonemap(np.array([[[0.0, 1.0, 4.0]]]))[0, 0].tolist() == [0, 255, 255]
    x = np.array([0.0031308])
    assert abs(12.92 * x[0] - (1.055 * x[0] ** (1 / 2.4) - 0.055)) < 1e-5   # OETF is continuous
    assert R.tonemap(np.full((1, 1, 3), 0.18), stops=-2)[0, 0, 0] < R.tonemap(np.full((1, 1, 3), 0.18))[0, 0, 0]


def test_replace_is_atomic_and_refuses_foreign_folders(tmp_path):
    ref, loc = frame(0), frame(0, bump=0.1)
    out = tmp_path / "rep"
    R.write_case_report(ref, loc, out, name="first")
    (out / "stale.txt").write_text("old")
    R.write_case_report(ref, loc, out, name="second")
    assert not (out / "stale.txt").exists() and "second" in (out / "index.html").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]      # no temporary siblings left
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    with pytest.raises(InputError, match="not a localshade report"):
        R.write_case_report(ref, loc, foreign, name="x")
    assert (foreign / "thesis.tex").read_text() == "precious"


def test_failed_case_and_precomputed_comparison(tmp_path):
    from localshade.measure.compare import compare_frames
    ref, loc = frame(0), frame(0, bump=0.5)
    cmp = compare_frames(ref, loc, noise_floor=frame(3))
    recs = [{"name": "broken", "status": "error", "error": f"scene {EVIL}: no such file"},
            {"name": "given", "reference": ref, "test": loc, "comparison": cmp.to_dict(), "status": "fail",
             "verdicts": [{"metric": "relmse", "limit": 1e-3, "value": cmp.metrics["relmse"], "status": "FAIL"}]}]

    class Result:                       # the shape a check run may hand over
        cases = recs
        suite = "ci.toml"
        status = "fail"

    index = R.write_check_report(Result(), tmp_path / "rep")
    text = index.read_text()
    assert "localshade check: ci.toml" in text and EVIL not in text
    assert 'class="status fail"' in text and 'class="status error"' in text
    assert f"{cmp.metrics['relmse']:.4g}" in text
    check_folder(tmp_path / "rep")


def test_cli_report(tmp_path, capsys):
    ref, loc = frame(0), frame(0, bump=0.2)
    write_exr(tmp_path / "r.exr", ref)
    write_exr(tmp_path / "t.exr", loc)
    assert main(["report", str(tmp_path / "r.exr"), str(tmp_path / "t.exr"), "--out", str(tmp_path / "rep"),
                 "--name", EVIL]) == 0
    text = (tmp_path / "rep" / "index.html").read_text()
    assert EVIL not in text and EVIL_ESCAPED in text
    check_folder(tmp_path / "rep")
    assert main(["report", str(tmp_path / "r.exr"), str(tmp_path / "missing.exr"), "--out",
                 str(tmp_path / "rep2")]) == 2
    assert "missing.exr: no such EXR file" in capsys.readouterr().err
    assert not (tmp_path / "rep2").exists()


@pytest.fixture(scope="module")
def study_report(tmp_path_factory):
    from localshade.report.study import write_study_outputs
    from localshade.study.grid import load_study
    from localshade.study.runner import run_study
    base = tmp_path_factory.mktemp("evil")
    shutil.copy(DATA / "tiny_sphere.xml", base / "tiny_sphere.xml")
    (base / "s.toml").write_text(f'''
[study]
name = "{EVIL}"
description = "{EVIL}"
scenes = ["tiny_sphere.xml"]
spp = 1
resolution = "16x16"
metrics = ["relmse"]
[grid]
"set.ambient_intensity" = [0, 0.5]
''')
    res = run_study(load_study(base / "s.toml"), base / "out", report=write_study_outputs)
    return res, base / "out"


def test_study_report(study_report):
    res, out = study_report
    text = (out / "index.html").read_text()
    assert EVIL not in text and EVIL_ESCAPED in text
    p = check_folder(out)
    urls = [u for _, _, u in p.links]
    assert "results.csv" in urls and "results.json" in urls
    assert any(u.startswith("plots/") for u in urls)
    assert any(u.startswith("cells/") and u.endswith(".exr") for u in urls)   # linked in place
    assert any(u.startswith("references/") for u in urls)
    assert p.imgs >= 2 * 14 + 1        # per cell: 2 × 3 exposures, the stacked 2 × 3, 2 maps; a plot


def test_cli_report_mismatched_sizes_exit_2_no_folder(tmp_path, capsys):
    """#11: sizes that differ are refused in one line before any folder is written."""
    write_exr(tmp_path / "r.exr", frame(0))
    write_exr(tmp_path / "t.exr", frame(0, size=(8, 10)))
    rc = main(["report", str(tmp_path / "r.exr"), str(tmp_path / "t.exr"), "--out", str(tmp_path / "rep")])
    err = capsys.readouterr().err
    print(err)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "cannot be compared" in err
    assert "Traceback" not in err
    assert not (tmp_path / "rep").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]      # no staging left
