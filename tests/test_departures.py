"""No silent departures (issue #10): every object is classified, every departure is named wherever
the numbers go (info, stderr, EXR, comparison JSON, ladder), ``--strict`` refuses them, and a
comparison with nothing in it, or against a path-traced reference, is never a pass or "exact"."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

PROBES = Path(__file__).resolve().parent / "data" / "probes"


def run_cli(*args):
    from localshade.cli import main
    return main([str(a) for a in args])


def err_lines(captured) -> list[str]:
    return [ln for ln in captured.err.splitlines() if ln.strip()]


# ---- the record and the consumed-key helper ---------------------------------------------------

def test_params_records_reads_and_reports_the_rest():
    from localshade.local.departures import Departures, Params
    p = Params(values={"reflectance.value": 0.5, "foo": 1.0, "tex.to_uv": 0, "tex.color0.value": 0.1,
                       "sampling_weight": 1.0, "bsdf.reflectance.value": 0.2}, exclude=("bsdf",))
    assert p.get("reflectance.value") == 0.5
    assert p.is_texture("tex") and not p.is_texture("reflectance")
    assert "foo" in p and p.unused() == ["foo", "tex"]      # `in` does not consume; sampling_weight never counts
    p.consume("tex")
    dep = Departures()
    assert p.record_unused(dep, "bsdf 'm'") == ["foo"]
    assert dep.lines() == ["departure: bsdf 'm': parameter 'foo' not used by the local model "
                           "(the local model does not read it: its effect is not reproduced)"]


def test_departures_round_trip_dedupe_and_status():
    from localshade.local.departures import Departures
    d = Departures()
    d.exact("sensor", "camera")
    d.approximate("bsdf 'm'.alpha", "texture replaced by its mean", "why")
    d.approximate("bsdf 'm'.alpha", "texture replaced by its mean", "why")   # shared BSDF: once
    assert len(d.entries) == 2 and d.status("bsdf 'm'") == "approximate" and d.status("sensor") == "exact"
    back = Departures.from_json(d.to_json())
    assert back.entries == d.entries and back.lines() == d.lines()
    # an object is exact only while nothing about it departs
    d.exact("film", "HDRFilm 16x16")
    d.approximate("film", "crop window not honoured")
    d.exact("film", "HDRFilm 16x16 again")
    assert [e.status for e in d.entries if e.object == "film"] == ["approximate"]


# ---- BSDFs and slots -------------------------------------------------------------------------

def _map(mi, d):
    from localshade.local.departures import Departures
    from localshade.local.materials import map_bsdf
    dep = Departures()
    m = map_bsdf(mi.load_dict(d), shape_id="s", unsupported="mask", departures=dep)
    return m, dep


def test_textured_phong_ks_and_n_are_evaluated_per_hit(mi):
    cb = {"type": "checkerboard", "color0": 5.0, "color1": 80.0}
    m, dep = _map(mi, {"type": "phong", "specular_reflectance": {"type": "checkerboard"}, "exponent": cb})
    assert m.ks_texture is not None and m.exponent_texture is not None
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(0.25, 0.25)
    n = float(np.array(m.exponent_texture.eval_1(si))[0])
    print("exponent texture at uv (0.25, 0.25):", n)
    assert n in (5.0, 80.0)
    assert dep.status("bsdf 's.bsdf'") == "exact" and not dep.lines()


def test_textured_slot_of_a_builtin_is_a_named_mean_never_zero(mi):
    m, dep = _map(mi, {"type": "roughconductor", "alpha": {"type": "checkerboard", "color0": 0.1, "color1": 0.4}})
    # the checkerboard's mean roughness is (0.1 + 0.4)/2 = 0.25 → n = 2/α² − 2 = 30
    print("exponent from the mean alpha:", m.exponent)
    assert m.exponent == pytest.approx(2 / 0.25 ** 2 - 2, rel=1e-5)
    assert any("bsdf 's.bsdf'.alpha: texture replaced by its mean (0.25" in ln for ln in dep.lines()), dep.lines()


@pytest.mark.parametrize("bsdf, needle", [
    ({"type": "plastic"}, "smooth plastic: delta lobe mapped to n = 10000"),
    ({"type": "conductor"}, "smooth conductor: delta lobe mapped to n = 10000"),
    ({"type": "principled", "clearcoat": 0.5}, "clearcoat = 0.5 ignored"),
    ({"type": "twosided", "a": {"type": "diffuse"}, "b": {"type": "diffuse", "reflectance": 0.2}},
     "back side's BRDF (brdf_1) is not used"),
    ({"type": "bumpmap", "t": {"type": "checkerboard"}, "b": {"type": "diffuse"}}, "normal perturbation ignored"),
    ({"type": "dielectric"}, "dielectric has no local Phong equivalent"),
])
def test_every_inexact_mapping_is_named(mi, bsdf, needle):
    _, dep = _map(mi, bsdf)
    assert any(needle in ln for ln in dep.lines()), dep.lines()
    assert dep.status("bsdf 's.bsdf'") != "exact"


@pytest.mark.parametrize("bsdf", [{"type": "diffuse"}, {"type": "diffuse", "reflectance": {"type": "checkerboard"}},
                                  {"type": "phong"}, {"type": "twosided", "b": {"type": "diffuse"}}])
def test_exact_mappings_have_no_departure(mi, bsdf):
    _, dep = _map(mi, bsdf)
    assert dep.lines() == [] and dep.status("bsdf 's.bsdf'") == "exact"


def test_scene_objects_are_all_classified(mi):
    from localshade.local.config import PHYSICAL
    from localshade.local.scene_import import import_scene
    from localshade.scene.loading import load_scene
    dep = import_scene(load_scene(PROBES / "crop_window_small.xml"), PHYSICAL).departures
    objs = {e.object for e in dep.entries}
    assert {"sensor", "film", "sampler", "integrator", "emitter 'lamp'", "shape 'quad'", "bsdf 'm' (shape 'quad')"} <= objs
    # the crop window: honoured (exact, said so) or named — never silent
    film = [e for e in dep.entries if e.object == "film"]
    assert any("crop window 8x8+4+4 of 16x16" in e.detail for e in film), film


# ---- the command line ------------------------------------------------------------------------

def test_info_never_says_exact_for_what_departs(capsys):
    assert run_cli("info", PROBES / "smooth_plastic.xml") == 0
    out = capsys.readouterr().out
    shape_line = next(ln for ln in out.splitlines() if ln.strip().startswith("quad "))
    assert "[APPROXIMATE]" in shape_line and "(exact)" not in out.split("classification")[0]
    assert "departure: bsdf 'shiny' (shape 'quad'): smooth plastic: delta lobe mapped to n = 10000" in out


def test_info_strict_is_one_line_exit_2(capsys):
    assert run_cli("info", PROBES / "smooth_plastic.xml", "--strict") == 2
    lines = err_lines(capsys.readouterr())
    assert len(lines) == 1 and "--strict" in lines[0] and "smooth_plastic.xml" in lines[0], lines
    assert run_cli("info", PROBES / "phong_quad.xml", "--strict") == 0


def test_render_prints_departures_and_strict_writes_nothing(tmp_path, capsys):
    out = tmp_path / "l.exr"
    assert run_cli("render", PROBES / "smooth_plastic.xml", "-o", out) == 0
    lines = err_lines(capsys.readouterr())
    assert any(ln.startswith("departure: bsdf 'shiny'") for ln in lines), lines
    from localshade.io.exr import read_exr
    recs = json.loads(read_exr(out).attributes["departures"])
    assert any(r["status"] == "approximate" and "shiny" in r["object"] for r in recs)
    out.unlink()
    assert run_cli("render", PROBES / "smooth_plastic.xml", "-o", out, "--strict") == 2
    lines = err_lines(capsys.readouterr())
    assert len(lines) == 1 and not out.exists(), lines


def test_path_reference_warns_everywhere(tmp_path, capsys):
    ref, loc, js = tmp_path / "r.exr", tmp_path / "l.exr", tmp_path / "c.json"
    assert run_cli("reference", PROBES / "phong_quad.xml", "-o", ref, "--integrator", "path") == 0
    lines = err_lines(capsys.readouterr())
    assert any(ln.startswith("warning: reference integrator 'path'") for ln in lines), lines
    assert run_cli("reference", PROBES / "phong_quad.xml", "-o", tmp_path / "x.exr", "--integrator", "path",
                   "--strict") == 2
    assert not (tmp_path / "x.exr").exists()
    assert run_cli("render", PROBES / "phong_quad.xml", "-o", loc) == 0
    capsys.readouterr()
    assert run_cli("compare", ref, loc, "--json", js) == 0
    lines = err_lines(capsys.readouterr())
    assert any("reference integrator 'path'" in ln for ln in lines), lines
    data = json.loads(js.read_text())
    assert any("'path'" in w for w in data["warnings"]) and data["vacuous"] is False and data["lit_pixels"] > 0
    assert run_cli("compare", ref, loc, "--strict") == 2
    assert run_cli("ladder", PROBES / "phong_quad.xml", "--integrator", "path", "--expect-exact") == 1
    out = capsys.readouterr().out
    assert "not exact: reference integrator 'path'" in out


def test_compare_of_nothing_is_never_a_pass(tmp_path, capsys):
    ref, loc = tmp_path / "r.exr", tmp_path / "l.exr"
    assert run_cli("reference", PROBES / "plane_from_behind.xml", "-o", ref) == 0
    assert run_cli("render", PROBES / "plane_from_behind.xml", "-o", loc) == 0
    capsys.readouterr()
    assert run_cli("compare", ref, loc, "--fail", "relmse=1") == 1
    out = capsys.readouterr().out
    print(out)
    assert "nothing measured:" in out and "psnr" not in out      # no plausible numbers printed
    assert "FAIL  relmse: nothing measured" in out


def test_compare_warns_on_mismatched_provenance(tmp_path, capsys):
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    assert run_cli("render", PROBES / "phong_quad.xml", "-o", a, "--seed", "1") == 0
    assert run_cli("render", PROBES / "phong_quad.xml", "-o", b, "--seed", "2") == 0
    capsys.readouterr()
    assert run_cli("compare", a, b) == 0
    lines = err_lines(capsys.readouterr())
    assert any(ln.startswith("warning: provenance differs: seed 1 (reference) != 2 (test)") for ln in lines), lines
    assert run_cli("compare", a, b, "--strict") == 2
    assert len(err_lines(capsys.readouterr())) == 1


@pytest.mark.parametrize("probe, needle", [
    ("phong_quad.xml", "exact: the local model reproduces the reference"),
    ("empty_view.xml", "nothing measured"),
    ("plane_from_behind.xml", "nothing measured"),
    ("smooth_plastic.xml", "bsdf 'shiny' (shape 'quad'): smooth plastic: delta lobe mapped to n = 10000"),
    ("textured_roughness.xml", "bsdf 'metal'.alpha: texture replaced by its mean"),
])
def test_ladder_verdicts(tmp_path, capsys, probe, needle):
    js = tmp_path / "l.json"
    rc = run_cli("ladder", PROBES / probe, "--expect-exact", "--json", js)
    out = capsys.readouterr().out
    last = out.strip().splitlines()[-1]
    print(last)
    assert needle in last
    exact = probe == "phong_quad.xml"
    assert rc == (0 if exact else 1)
    data = json.loads(js.read_text())
    assert data["exact"] is exact and data["verdict"]["text"] in last


def test_ladder_with_everything_masked_is_one_line(tmp_path, capsys):
    scene = tmp_path / "glass.xml"
    scene.write_text((PROBES / "phong_quad.xml").read_text().replace(
        '<bsdf type="phong" id="m">', '<bsdf type="dielectric" id="m">').replace(
        '<rgb name="diffuse_reflectance" value="0.5, 0.3, 0.2"/>', "").replace(
        '<rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>', "").replace(
        '<float name="exponent" value="20"/>', ""))
    assert run_cli("ladder", scene, "--unsupported", "mask", "--expect-exact") == 1
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err + cap.out
    assert "nothing measured: all 256 pixels are excluded" in cap.out.strip().splitlines()[-1]
    assert run_cli("ladder", scene) == 2       # refused without --unsupported mask: one line
    assert len(err_lines(capsys.readouterr())) == 1


def test_unknown_parameter_is_refused_in_one_line(capsys):
    assert run_cli("info", PROBES / "unknown_parameter.xml") == 2
    lines = err_lines(capsys.readouterr())
    assert len(lines) == 1 and "unreferenced property" in lines[0] and '"foo"' in lines[0], lines
