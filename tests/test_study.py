"""``localshade study``: study-file validation, a 2×2 grid, resuming, outputs, process pool and Dask.

Renders are tiny (16×16, 4 spp) on ``tests/data/study/tiny_sphere.xml`` (a rough-plastic sphere, one
point light; ``$alpha``, ``$light_x``).
"""
from __future__ import annotations

import csv
import json
import shutil
import textwrap
from pathlib import Path

import pytest

from localshade.report.study import write_study_outputs
from localshade.reference.cache import ReferenceCache
from localshade.study import grid, runner
from localshade.cli import main
from localshade.errors import InputError

DATA = Path(__file__).resolve().parent / "data" / "study"
SCENE = DATA / "tiny_sphere.xml"
TINY = DATA / "tiny.toml"


def write_study(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    shutil.copy(SCENE, tmp_path / SCENE.name)
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


BASE = """
[study]
name = "t"
scenes = ["tiny_sphere.xml"]
spp = 4
resolution = "16x16"
"""


# ---- parsing ---------------------------------------------------------------------------------

PARSE_ERRORS = [
    ("[studdy]\nname='x'\n", ["top level key 'studdy'", "did you mean 'study'"]),
    ("[study]\nscenes=['tiny_sphere.xml']\n", ["[study] key 'name'", "is required"]),
    ("[study]\nname='x'\n", ["key 'scenes'", "required"]),
    ("[study]\nname='x'\nscenes=['nope.xml']\n", ["key 'scenes'", "'nope.xml' not found"]),
    (BASE + "resolutoin = '8x8'\n", ["[study] key 'resolutoin'", "did you mean 'resolution'"]),
    (BASE.replace("spp = 4", "spp = 0"), ["[study] key 'spp'", "integer in 1 … 1048576"]),
    (BASE.replace("spp = 4", "spp = 4294967295"), ["[study] key 'spp'", "1048576"]),
    (BASE + "seed = 4294967296\n", ["[study] key 'seed'", "2147483647"]),
    (BASE + "[set]\nattenuation = [true, false, false]\n", ["[set] key 'attenuation'", "no booleans inside"]),
    (BASE.replace("spp = 4", "spp = 'four'"), ["[study] key 'spp'", "must be an integer"]),
    (BASE.replace('"16x16"', '"16by16"'), ["[study] key 'resolution'", "WIDTHxHEIGHT"]),
    (BASE + "reference = 'drect'\n", ["[study] key 'reference'", "did you mean 'direct'"]),
    (BASE + "metrics = ['relmes']\n", ["key 'metrics'", "did you mean 'relmse'"]),
    (BASE + "[grid]\nshadng = ['flat']\n", ["[grid] key 'shadng'", "did you mean 'shading'"]),
    (BASE + "[grid]\nspecular = ['blinn']\n", ["[grid] key 'specular'", "did you mean 'set.specular'"]),
    (BASE + "[grid]\nset.specluar = ['blinn']\n", ["[grid] key 'set.specluar'", "did you mean 'specular'"]),
    (BASE + "[grid]\n'set.shading' = ['phongg']\n", ["[grid] key 'set.shading'", "'phongg'"]),
    (BASE + "[grid]\nmodel = ['texbook']\n", ["[grid] key 'model'", "did you mean 'textbook'"]),
    (BASE + "[grid]\nshading = ['flat', 'flat']\n", ["[grid] key 'shading'", "twice"]),
    (BASE + "[grid]\nshading = []\n", ["[grid] key 'shading'", "at least one value"]),
    (BASE + "[grid]\nshading = 'flat'\n", ["[grid] key 'shading'", "must be an array"]),
    (BASE + "[grid]\nparam.alpah = [0.1, 0.2]\n", ["[grid] key 'param.alpah'", "has no $alpah",
                                                   "did you mean 'alpha'"]),
    (BASE + "[grid]\nparam = [1]\n", ["[grid] key 'param'", "needs a name"]),
    (BASE + "[set]\nshadows = 'maybe'\n", ["[set] key 'shadows'", "true/false"]),
    (BASE + "[grid]\nshading = ['flat']\n'set.shading' = ['phong']\n", ["'set.shading'", "give one"]),
    (BASE + "[study2]\n", ["top level key 'study2'", "did you mean 'study'"]),
    ("[study\nname=1", ["malformed TOML at line 1"]),
]


@pytest.mark.parametrize("text, expect", PARSE_ERRORS, ids=[e[0] for _, e in PARSE_ERRORS])
def test_parse_errors_name_file_and_key(tmp_path, text, expect):
    p = write_study(tmp_path, text)
    with pytest.raises(InputError) as ei:
        grid.load_study(p)
    msg = str(ei.value)
    assert msg.startswith(str(p)), msg
    assert "\n" not in msg, msg
    for e in expect:
        assert e in msg, f"{e!r} not in {msg!r}"


def test_parse_grid_forms(tmp_path):
    p = write_study(tmp_path, BASE + """
        metrics = ["relmse", "psnr"]
        [grid]
        model = ["textbook", "physical"]
        set.specular = ["phong", "blinn"]
        "set.attenuation" = [[1, 0, 0.1], "physical"]
        param.alpha = [0.1, 0.3, 1]
        [params]
        light_x = 0.5
    """)
    st = grid.load_study(p)
    assert [a.key for a in st.axes] == ["model", "set.specular", "set.attenuation", "param.alpha"]
    assert [a.numeric for a in st.axes] == [False, False, False, True]
    assert st.metrics == ("relmse", "psnr")
    cells = grid.expand(st)
    assert len(cells) == 2 * 2 * 2 * 3
    c = cells[0]
    assert c.model.normalisation == "none" and c.model.attenuation == (1.0, 0.0, 0.1)
    assert dict(c.params) == {"alpha": "0.1", "light_x": "0.5"}
    # references are shared by everything but the scene parameters
    assert len({c.reference_key for c in cells}) == 3
    assert len({c.hash for c in cells}) == len(cells)


def test_cell_hash_is_content_not_names(tmp_path):
    a = grid.expand(grid.load_study(write_study(tmp_path, BASE + "[grid]\nshading = ['flat', 'phong']\n", "a.toml")))
    b = grid.expand(grid.load_study(write_study(tmp_path, BASE.replace('"t"', '"other"')
                                          + "[grid]\n'set.shading' = ['phong', 'flat']\n", "b.toml")))
    assert {c.hash for c in a} == {c.hash for c in b}
    # the scene's content is part of the hash
    (tmp_path / SCENE.name).write_text(SCENE.read_text().replace('value="10"', 'value="11"'))
    c = grid.expand(grid.load_study(tmp_path / "a.toml"))
    assert not {x.hash for x in a} & {x.hash for x in c}


def test_cli_bad_study_exits_2(tmp_path, capsys):
    p = write_study(tmp_path, BASE + "[grid]\nshadng = ['flat']\n")
    assert main(["study", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "did you mean 'shading'" in err


# ---- running ---------------------------------------------------------------------------------

class Counter:
    """Counts local and reference renders by wrapping the render functions."""

    def __init__(self, monkeypatch):
        import localshade.reference.direct as ref_mod
        import localshade.local.render as render_mod
        self.local = self.reference = 0
        real_local, real_ref = render_mod.render_local, ref_mod.render_reference

        def local(*a, **k):
            self.local += 1
            return real_local(*a, **k)

        def reference(*a, **k):
            self.reference += 1
            return real_ref(*a, **k)
        monkeypatch.setattr(render_mod, "render_local", local)
        monkeypatch.setattr(ref_mod, "render_reference", reference)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "out"
    res = runner.run_study(grid.load_study(TINY), out, report=write_study_outputs)
    return res, out


def _values(out: Path) -> dict:
    with open(out / "results.csv", newline="") as f:
        return {(r["model"], r["param.alpha"], r["metric"]): float(r["value"]) for r in csv.DictReader(f)}


def test_grid_2x2_outputs(tiny_run):
    res, out = tiny_run
    assert len(res.cells) == 4 and res.rendered == {"references": 2, "cells": 4, "ladders": 0}
    # tidy CSV: one row per cell × layer × metric
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["study", "cell", "scene", "model", "param.alpha", "layer", "metric", "value",
                             "noise_floor", "better"]
    assert len(rows) == 4 * 3
    assert {r["metric"] for r in rows} == {"relmse", "rmse", "flip"}
    assert {(r["model"], r["param.alpha"]) for r in rows} == {(m, a) for m in ("textbook", "physical")
                                                              for a in ("0.1", "0.3")}
    for r in rows:
        assert float(r["value"]) > 0 and float(r["noise_floor"]) >= 0
    doc = json.loads((out / "results.json").read_text())
    assert doc["columns"] == list(rows[0]) and len(doc["rows"]) == len(rows)
    assert doc["study"]["axes"] == {"model": ["textbook", "physical"], "param.alpha": [0.1, 0.3]}
    # one JSON (and EXR) per cell, one reference (and noise twin) per $alpha
    assert len(list((out / "cells").glob("*.json"))) == 4
    assert len(list((out / "cells").glob("*.exr"))) == 4
    assert len(list(ReferenceCache(out / "references").entries())) == 4   # 2 references + 2 noise twins
    rec = json.loads(next((out / "cells").glob("*.json")).read_text())
    assert rec["format"] == grid.FORMAT and rec["comparison"]["metrics"]["relmse"] == rec["metrics"]["relmse"]
    # plots: each metric against the one numeric axis
    names = sorted(p.name for p in (out / "plots").glob("*.png"))
    assert names == ["flip_vs_param-alpha.png", "relmse_vs_param-alpha.png", "rmse_vs_param-alpha.png"]
    assert all(p.stat().st_size > 1000 for p in (out / "plots").glob("*.png"))
    assert (out / "index.html").is_file() and (out / "report").is_dir()
    assert not list(out.glob(".*tmp*")) and not list(out.glob(".report-*")) and not list(out.glob(".plots-*"))


def test_resume_skips_finished_cells(tiny_run, tmp_path, monkeypatch):
    res0, out0 = tiny_run
    out = tmp_path / "out"
    shutil.copytree(out0, out)
    count = Counter(monkeypatch)
    st = grid.load_study(TINY)
    res = runner.run_study(st, out, report=False)
    assert (count.local, count.reference) == (0, 0)
    assert res.resumed == 4 and res.rendered["cells"] == 0
    assert _values(out) == _values(out0)
    # one cell lost: only it is rendered again, against the reference kept on disk
    victim = sorted((out / "cells").glob("*.json"))[0]
    victim.unlink()
    res = runner.run_study(st, out, report=False)
    assert (count.local, count.reference) == (1, 0)
    assert res.resumed == 3 and res.rendered == {"references": 0, "cells": 1, "ladders": 0}
    assert victim.is_file()
    assert _values(out) == _values(out0)
    # a corrupt cell file is not trusted
    victim.write_text("{ not json")
    runner.run_study(st, out, report=False)
    assert count.local == 2
    # a damaged reference is rendered again (with its noise twin), then the cells that need it
    key = json.loads(victim.read_text())["reference_key"]
    victim.unlink()
    (ReferenceCache(out / "references").folder(key) / "reference.exr").write_bytes(b"not an exr")
    count.local = count.reference = 0
    runner.run_study(st, out, report=False)
    assert (count.local, count.reference) == (1, 2)
    assert _values(out) == _values(out0)
    # --no-resume recomputes everything, each reference once (plus its noise twin)
    count.local = count.reference = 0
    runner.run_study(st, out, resume=False, report=False)
    assert (count.local, count.reference) == (4, 4)


def test_cli_study(tiny_run, tmp_path, capsys):
    _, out0 = tiny_run
    out = tmp_path / "o"
    shutil.copytree(out0, out)
    assert main(["study", str(TINY), "--out", str(out), "--no-progress", "--no-report"]) == 0
    assert "0 rendered, 4 resumed" in capsys.readouterr().out
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "mine.txt").write_text("x")
    assert main(["study", str(TINY), "--out", str(tmp_path / "junk")]) == 2
    assert "not a localshade study folder" in capsys.readouterr().err


def test_failing_cell_is_recorded_and_others_finish(tmp_path):
    # a scene parameter Mitsuba cannot parse fails that cell's reference (and so the cell) at render time
    p = write_study(tmp_path, BASE + """
        [grid]
        param.light_x = [0.5, "nan-not-a-number"]
    """)
    st = grid.load_study(p)
    with pytest.raises(InputError) as ei:
        runner.run_study(st, tmp_path / "out", report=False)
    assert "1 of 4 render task(s) failed" in str(ei.value)
    fails = json.loads((tmp_path / "out" / "failures.json").read_text())
    assert fails and all("light_x" in f["task"] for f in fails)
    rows = list(csv.DictReader(open(tmp_path / "out" / "results.csv", newline="")))
    assert {r["param.light_x"] for r in rows} == {"0.5"}


def _same_pixels(out: Path, out0: Path) -> None:
    """Every cell's local render is bit-identical between two runs (metrics equal is not enough:
    a difference of 1e-38 in one layer does not move them)."""
    from localshade.io.exr import read_exr
    cells = sorted(p.name for p in (out0 / "cells").glob("*.exr"))
    assert cells and cells == sorted(p.name for p in (out / "cells").glob("*.exr"))
    for name in cells:
        a, b = read_exr(out0 / "cells" / name), read_exr(out / "cells" / name)
        assert a.channels.keys() == b.channels.keys()
        for c in a.channels:
            assert a.channels[c].tobytes() == b.channels[c].tobytes(), (name, c)


def test_process_pool_matches_in_process(tiny_run, tmp_path):
    _, out0 = tiny_run
    out = tmp_path / "pool"
    res = runner.run_study(grid.load_study(TINY), out, jobs=2, report=False)
    assert res.rendered == {"references": 2, "cells": 4, "ladders": 0}
    assert _values(out) == _values(out0)
    _same_pixels(out, out0)


def test_dask_local_cluster(tiny_run, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed "
                                                            "(pip install 'localshade[dask]')")
    _, out0 = tiny_run
    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        res = runner.run_study(grid.load_study(TINY), out, scheduler=cluster.scheduler_address, report=False)
        assert res.rendered == {"references": 2, "cells": 4, "ladders": 0}
        assert _values(out) == _values(out0)
        _same_pixels(out, out0)
        # resuming through the cluster renders nothing
        res = runner.run_study(grid.load_study(TINY), out, scheduler=cluster.scheduler_address, report=False)
        assert res.resumed == 4 and res.rendered["cells"] == 0


def test_ladder_and_categorical_bars(tmp_path):
    p = write_study(tmp_path, BASE.replace("spp = 4", "spp = 1") + """
        ladder = true
        metrics = ["relmse"]
        noise_floor = false
        [grid]
        "set.specular" = ["phong", "blinn"]
    """)
    res = runner.run_study(grid.load_study(p), tmp_path / "out", report=lambda r: write_study_outputs(r, html=False))
    assert res.rendered == {"references": 1, "cells": 2, "ladders": 1}
    names = sorted(x.name for x in (tmp_path / "out" / "plots").glob("*.png"))
    assert names == ["ladder_00.png", "relmse_by_cell.png"]
    lad = json.loads(next((tmp_path / "out" / "ladders").glob("*.json")).read_text())
    assert lad["rungs"][0]["name"] == "textbook" and lad["rungs"][-1]["name"] == "+ shadows"
    rows = list(csv.DictReader(open(tmp_path / "out" / "results.csv", newline="")))
    assert all(r["noise_floor"] == "" for r in rows)


# ---- one reference service: study and check agree ---------------------------------------------

def test_study_and_check_share_the_reference_of_a_tessellated_sphere(tmp_path, capsys):
    """The same settings give the same reference key and the same relMSE in a study cell and in a
    check case — with the sphere tessellated, where the study's reference used to be the analytic
    sphere (relMSE 0.089 against check's 2.5e-15)."""
    from localshade.ci.check import run_case
    from localshade.ci.suite import load_suite, reference_request
    from localshade.reference.service import request_key
    p = write_study(tmp_path, BASE + 'model = "physical"\n[set]\ntessellate = 8\nshadows = true\n')
    study = grid.load_study(p)
    (cell,) = grid.expand(study)
    suite = tmp_path / "suite.toml"
    suite.write_text('[[case]]\nname = "ball"\nscene = "tiny_sphere.xml"\nspp = 4\nresolution = "16x16"\n'
                     'shadows = true\nset = { tessellate = 8 }\n[case.fail]\nrelmse = 1\n')
    (case,) = load_suite(suite).cases
    assert cell.request == reference_request(case) and cell.request.tessellate == 8
    assert cell.reference_key == request_key(reference_request(case))
    cache = tmp_path / "cache"
    res = runner.run_study(study, tmp_path / "out", cache=cache)
    checked = run_case(case, cache=cache)
    assert checked.status == "pass", checked.error
    assert [u.status for u in checked.references] == ["hit", "hit"]      # the study's references
    study_relmse = res.records[cell.hash]["metrics"]["relmse"]
    check_relmse = checked.comparison["metrics"]["relmse"]
    print(f"study relMSE {study_relmse!r}, check relMSE {check_relmse!r}")
    assert study_relmse == check_relmse
    # the key sees the tessellation: the analytic sphere's reference is another entry
    import dataclasses
    assert request_key(dataclasses.replace(cell.request, tessellate=0)) != cell.reference_key


def test_unreachable_scheduler_leaves_no_folder(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")

    def refuse(*a, **k):
        raise OSError("Timed out trying to connect to tcp://127.0.0.1:1")

    monkeypatch.setattr(distributed, "Client", refuse)
    out = tmp_path / "out"
    with pytest.raises(InputError) as ei:
        runner.run_study(grid.load_study(TINY), out, scheduler="tcp://127.0.0.1:1")
    assert str(ei.value).startswith("--scheduler: cannot connect") and not out.exists()


def test_fit_axis_reports_mapped_and_fitted_side_by_side(tmp_path):
    """``fit = true``: every cell also fits Kd, Ks, n (localshade.fit); the tidy table gets a
    ``parameters`` column (mapped | fitted) and the fitted relMSE is the lower."""
    study = tmp_path / "fit.toml"
    shutil.copy(TINY.parent / "tiny_sphere.xml", tmp_path / "tiny_sphere.xml")
    study.write_text(textwrap.dedent("""\
        [study]
        name = "fit"
        scenes = ["tiny_sphere.xml"]
        spp = 1
        resolution = "16x16"
        metrics = ["relmse"]
        noise_floor = false
        fit = true
        [set]
        shadows = true
        [grid]
        "param.alpha" = [0.15]
        """))
    res = runner.run_study(grid.load_study(study), tmp_path / "out")
    with open(tmp_path / "out" / "results.csv", newline="") as f:
        rows = {r["parameters"]: float(r["value"]) for r in csv.DictReader(f) if r["metric"] == "relmse"}
    print(rows)
    assert set(rows) == {"mapped", "fitted"}
    assert rows["fitted"] < 0.5 * rows["mapped"]
    rec = next(iter(res.records.values()))
    assert rec["fit"]["relmse"]["fitted"] == pytest.approx(rows["fitted"], rel=1e-6)


def test_cli_study_progress_lines_in_a_log_and_quiet(tmp_path, capsys):
    """#15 item 6: stdout not a terminal -> one ``NAME VERDICT SECONDS s`` line per finished task
    (the references, then the 4 cells); ``--quiet`` -> only the result line."""
    import re
    out = tmp_path / "o"
    assert main(["study", str(TINY), "--out", str(out), "--no-report"]) == 0
    o, err = capsys.readouterr()
    lines = o.strip().splitlines()
    cells = [l for l in lines if l.startswith("cell ")]
    assert len(cells) == 4 and all(re.fullmatch(r"cell .+ done \d+\.\d\d s", l) for l in cells)
    assert any(re.fullmatch(r"reference .+ done \d+\.\d\d s", l) for l in lines)
    assert main(["study", str(TINY), "--out", str(out), "--no-report", "--quiet", "--no-resume"]) == 0
    o, err = capsys.readouterr()
    assert err == "" and len(o.strip().splitlines()) == 1 and "4 rendered" in o


def test_study_page_lists_fixed_set_and_no_preset_when_model_is_an_axis(tmp_path):
    """#15 item 8: the page lists the fixed ``[set]`` values and, with ``model`` a grid axis,
    says so instead of showing the default preset ("physical")."""
    import re
    st = write_study(tmp_path, BASE.replace("spp = 4", "spp = 1").replace("16x16", "8x8")
                     + '[set]\nspecular_cosine = false\n[grid]\nmodel = ["textbook", "physical"]\n')
    res = runner.run_study(grid.load_study(st), tmp_path / "out", report=write_study_outputs)
    html = (tmp_path / "out" / "index.html").read_text()
    head = html[:html.index("<h2>")]
    print(re.findall(r"<tr><th>[^<]+</th><td>[^<]*</td></tr>", head))
    assert "<th>fixed [set]</th><td>specular_cosine = false</td>" in head
    assert "<th>preset</th><td>grid axis</td>" in head and "<td>physical</td>" not in head
    assert len(res.cells) == 2
