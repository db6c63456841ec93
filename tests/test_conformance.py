"""The conformance corpus: every third-party scene, every scene of ``mitsuba_scenes/`` and every probe through ``info``, ``render``,
``reference`` and ``ladder``, each with its outcome written down in :data:`TABLE`; and
``docs/scene-support.md`` checked against Mitsuba's plugin registry so that it cannot go stale.

Outcomes:

``exact``
    ``ladder --expect-exact`` exits 0 (last rung relMSE ≤ 1e-6, no departure, no warning);
    ``render`` prints no ``departure:`` line.
``approximate``
    every listed substring appears in a ``departure:`` line of ``render`` and in ``info``;
    ``ladder --expect-exact`` exits 1 and its verdict names them.
``vacuous``
    nothing is measured: ``ladder --expect-exact`` exits 1 with ``nothing measured``.
``refused``
    ``info``, ``render`` and ``ladder`` exit 2 with one stderr line containing the substring.

No command may print a traceback.  Renders are 16×16 at 1 spp.
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PROBES = Path(__file__).resolve().parent / "data" / "probes"
DOC = ROOT / "docs" / "scene-support.md"

#: scene (relative to ../shared/scenes, or ``probes/<name>``) → (options, outcome, substrings, xfail reason, slow)
TABLE: dict[str, tuple[tuple[str, ...], str, tuple[str, ...], str, bool]] = {
    # ---- third-party scenes ----
    "tutorials_simple/simple.xml": ((), "exact", (), "", False),
    "tutorials_cbox/cbox.xml": (("--unsupported", "mask"), "approximate",
                                ("emitter 'light'", "bsdf 'mirror' (shape 'mirrorsphere'): smooth conductor: delta lobe "
                                 "mapped to n = 10000", "bsdf 'glass' (shape 'glasssphere'): dielectric has no local "
                                 "Phong equivalent"), "", False),
    "blender_test1/test1.xml": ((), "approximate", ("bsdf 'mat-Material' (shape 'shape0')",
                                                    "Disney principled is not a Phong lobe"), "", False),
    "data_directional/tests/scenes/floating_sphere/test_directional_direct.xml": ((), "exact", (), "", True),
    "data_spot/docs/scenes/emitter_spot_no_texture.xml": ((), "approximate", (
        "emitter 'emitter0': constant environment as an unoccluded ambient term",), "", False),
    "data_spot/docs/scenes/include/emitter_scene.xml": ((), "refused", ("not found",), "", False),
    "data_veach_mis/docs/scenes/integrator_direct_both.xml": ((), "approximate", (
        "emitter 'emitter0'", "bsdf 'shape5.bsdf' (shape 'shape5'): microfacet lobe (α=0.005)"), "", False),
    "data_veach_mis/docs/scenes/include/veach_mis.xml": ((), "refused", ("not found",), "", False),
    "mitsuba_data_tests/tests/scenes/bsdf_spheres/fragments/single_sphere.xml": ((), "refused", ("not found",), "", False),
    "mitsuba_data_tests/tests/scenes/bsdf_spheres/fragments/sphere_grid.xml": ((), "refused", ("not found",), "", False),
    "mitsuba_data_tests/tests/scenes/bsdf_spheres/test_pointlight_path.xml": (("--unsupported", "mask"), "approximate", (
        "dielectric has no local Phong equivalent", "smooth plastic: delta lobe mapped to n = 10000",
        "smooth conductor: delta lobe mapped to n = 10000"), "", True),
    "mitsuba_data_tests/tests/scenes/floating_sphere/test_directional_direct.xml": ((), "exact", (), "", True),
    "mitsuba_data_tests/tests/scenes/instancing/test_instancing_path.xml": (
        (), "exact", (), "", True),
    "mitsuba_data_tests/tests/scenes/mesh_attributes/test_mesh_attributes_1_face_direct.xml": (
        (), "refused", ("blendbsdf",), "", False),
    "mitsuba_data_tests/tests/scenes/mesh_attributes/test_mesh_attributes_3_face_direct.xml": ((), "exact", (), "", False),
    "mitsuba_data_tests/tests/scenes/mesh_attributes/test_mesh_attributes_3_vertex_direct.xml": ((), "exact", (), "", False),
    "mitsuba_data_tests/tests/scenes/projector/test_projector_constant_direct.xml": ((), "refused", ("Projector",), "", False),
    "mitsuba_data_tests/tests/scenes/projector/test_projector_textured_direct.xml": ((), "refused", ("Projector",), "", False),
    "mitsuba_data_tests/tests/scenes/spot_light/test_spot_direct.xml": ((), "approximate", (
        "emitter 'light_0': constant environment as an unoccluded ambient term",), "", False),
    "mitsuba_data_tests/tests/scenes/texture_interp/test_texture_interp_direct.xml": ((), "exact", (), "", True),
    "mitsuba_data_tests/tests/scenes/various_emitters/test_various_emitters_ptracer.xml": ((), "refused", ("Projector",), "", False),
    # ---- the project's own scenes (mitsuba_scenes/) ----
    "mitsuba_scenes/ambient_occlusion.xml": ((), "approximate", (
        "emitter 'sky': constant environment as an unoccluded ambient term",), "", False),
    "mitsuba_scenes/area_room.xml": ((), "approximate", ("emitter 'ceiling_light'",), "", False),
    "mitsuba_scenes/attenuation.xml": ((), "exact", (), "", True),
    "mitsuba_scenes/coloured_lights.xml": ((), "exact", (), "", False),
    "mitsuba_scenes/corrugated.xml": ((), "exact", (), "", True),
    "mitsuba_scenes/glossy_sphere.xml": ((), "exact", (), "", False),
    "mitsuba_scenes/grazing_plane.xml": ((), "exact", (), "", True),
    "mitsuba_scenes/lambert_sphere.xml": ((), "exact", (), "", True),
    "mitsuba_scenes/lambert_sphere_analytic.xml": ((), "exact", (), "", True),
    "mitsuba_scenes/spot_cone_flaps.xml": ((), "exact", (), "", False),
    "mitsuba_scenes/t_junction.xml": ((), "exact", (), "", True),
    "mitsuba_scenes/tessellated_sphere.xml": ((), "exact", (), "", True),
    # ---- probes (tests/data/probes) ----
    "probes/phong_quad.xml": ((), "exact", (), "", False),
    "probes/empty_view.xml": ((), "vacuous", (), "", False),
    "probes/plane_from_behind.xml": ((), "vacuous", (), "", False),
    "probes/smooth_plastic.xml": ((), "approximate", ("bsdf 'shiny' (shape 'quad'): smooth plastic: delta lobe mapped "
                                                      "to n = 10000",), "", False),
    "probes/textured_roughness.xml": ((), "approximate", ("bsdf 'metal'.alpha: texture replaced by its mean (0.25",),
                                      "", False),
    "probes/unknown_parameter.xml": ((), "refused", ("unreferenced property",), "", False),
    "probes/textured_phong.xml": ((), "exact", (), "", False),
    # ---- probes of the geometry and light fixes (mitsuba_scenes/probes) ----
    "mitsuba_scenes/probes/instanced_group.xml": ((), "exact", (), "", False),
    "mitsuba_scenes/probes/projector_spot.xml": ((), "exact", (), "", False),
    "mitsuba_scenes/probes/crop_window.xml": ((), "exact", (), "", False),
    "probes/crop_window_small.xml": ((), "exact", (), "", False),
    "mitsuba_scenes/probes/quad_light_obj.xml": ((), "approximate", ("area light",), "", False),
    "mitsuba_scenes/probes/quad_light_rectangle.xml": ((), "approximate", ("area light",), "", False),
    "mitsuba_scenes/probes/sphere_light.xml": ((), "approximate", ("π",), "", False),
    "mitsuba_scenes/probes/nan_light.xml": ((), "refused", ("nan",), "", False),
}

SHARED = Path(os.environ.get("LOCALSHADE_SHARED_SCENES", ROOT.parent / "shared" / "scenes"))


def _path(name: str) -> Path:
    if name.startswith("probes/"):
        return PROBES / name.removeprefix("probes/")
    if name.startswith("mitsuba_scenes/"):
        return ROOT / name
    return SHARED / name


def _params():
    out = []
    for name, (opts, outcome, subs, xfail, slow) in TABLE.items():
        marks = []
        if xfail:
            marks.append(pytest.mark.xfail(strict=True, reason=xfail))
        if slow:
            marks.append(pytest.mark.slow)
        out.append(pytest.param(name, opts, outcome, subs, id=name.rsplit("/", 1)[-1], marks=marks))
    return out


def _run(capsys, *args) -> tuple[int, str, str]:
    from localshade.cli import main
    rc = main([str(a) for a in args])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.out + cap.err, cap.out + cap.err
    return rc, cap.out, cap.err


def _departures(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("departure:")]


def test_table_covers_the_corpus():
    """Every scene XML under ../shared/scenes and every probe has a row."""
    if not SHARED.is_dir():
        pytest.skip(f"third-party scenes not found at {SHARED}")
    found = {str(p.relative_to(SHARED)) for p in SHARED.rglob("*.xml")}
    found |= {f"probes/{p.name}" for p in PROBES.glob("*.xml")}
    found |= {f"mitsuba_scenes/{p.name}" for p in (ROOT / "mitsuba_scenes").glob("*.xml")}
    found |= {f"mitsuba_scenes/probes/{p.name}" for p in (ROOT / "mitsuba_scenes" / "probes").glob("*.xml")}
    assert found == set(TABLE), f"missing rows: {sorted(found - set(TABLE))}; stale rows: {sorted(set(TABLE) - found)}"


@pytest.mark.parametrize("name, opts, outcome, subs", _params())
def test_conformance(mi, tmp_path, capsys, name, opts, outcome, subs):
    scene = _path(name)
    if not scene.is_file():
        pytest.skip(f"{scene} not found (third-party scenes are read from ../shared/scenes)")
    size = () if "probes/" in name else ("--resolution", "16x16", "--spp", "1")
    rc_info, out_info, err_info = _run(capsys, "info", scene, *(opts or ("--unsupported", "error")))
    rc_r, _, err_r = _run(capsys, "render", scene, "-o", tmp_path / "l.exr", *size, *opts)
    rc_ref, _, err_ref = _run(capsys, "reference", scene, "-o", tmp_path / "r.exr", *size)
    js = tmp_path / "ladder.json"
    rc_l, out_l, err_l = _run(capsys, "ladder", scene, *size, *opts, "--expect-exact", "--json", js)
    verdict = out_l.strip().splitlines()[-1] if out_l.strip() else ""
    print(f"{name}: info {rc_info}, render {rc_r}, reference {rc_ref}, ladder {rc_l}: {verdict or err_l.strip()}")
    if outcome == "refused":
        for rc, err in ((rc_info, err_info), (rc_r, err_r), (rc_l, err_l)):
            lines = [ln for ln in err.splitlines() if ln.strip()]
            assert rc == 2 and len(lines) == 1, (rc, lines)
            assert all(s in lines[0] for s in subs), lines
        assert not (tmp_path / "l.exr").exists()
        return
    assert rc_info == 0 and rc_r == 0 and rc_ref == 0, (err_info, err_r, err_ref)
    data = json.loads(js.read_text())
    deps = _departures(err_r)
    if outcome == "exact":
        assert deps == [], deps
        assert "nothing departs" in out_info
        assert rc_l == 0 and data["exact"] is True, verdict
        assert data["rungs"][-1]["metrics"]["relmse"] <= 1e-6
    elif outcome == "approximate":
        for s in subs:
            assert any(s in d for d in deps), (s, deps)
            assert s in out_info, s
            assert s in verdict, (s, verdict)
        assert rc_l == 1 and data["exact"] is False
        assert data["departures"], "the ladder JSON carries the departures"
    elif outcome == "vacuous":
        assert rc_l == 1 and data["vacuous"] is True and "nothing measured" in verdict, verdict
    else:  # pragma: no cover - a typo in the table
        raise AssertionError(outcome)


# ---- docs/scene-support.md against the plugin registry ------------------------------------------

#: section heading → Mitsuba ObjectType names listed under it
SECTIONS = {
    "Shapes": ("Shape",), "BSDFs": ("BSDF",), "Emitters": ("Emitter",), "Textures": ("Texture",),
    "Sensors": ("Sensor",), "Films": ("Film",), "Reconstruction filters": ("ReconstructionFilter",),
    "Samplers": ("Sampler",), "Integrators": ("Integrator",),
    "Media, phase functions, volumes": ("Medium", "PhaseFunction", "Volume"),
}
STATUSES = ("exact", "approximate", "refused")


def _doc_table() -> dict[str, dict[str, str]]:
    section, out = None, {}
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if line.startswith("## "):
            section = line[3:].strip()
            out.setdefault(section, {})
            continue
        m = re.match(r"\|\s*`([\w]+)`( \(localshade\))?\s*\|\s*(\w+)\s*\|", line)
        if m and section:
            name = m.group(1) + (" (localshade)" if m.group(2) else "")
            out[section][name] = m.group(3)
    return out


def _registry(mi) -> dict[str, set[str]]:
    """Mitsuba's compiled plugins by kind (the plugin folder of the installed package)."""
    import mitsuba
    folder = Path(mitsuba.__file__).parent / "plugins"
    pm = mi.PluginManager.instance()
    kinds: dict[str, set[str]] = {}
    for f in folder.iterdir():
        if f.suffix in (".so", ".dll", ".dylib"):
            kind = str(pm.plugin_type(f.stem)).rsplit(".", 1)[-1]
            kinds.setdefault(kind, set()).add(f.stem)
    return kinds


def test_scene_support_lists_every_plugin(mi):
    table, reg = _doc_table(), _registry(mi)
    assert sum(len(v) for v in reg.values()) >= 90, "plugin folder not found or nearly empty"
    unknown = {k for k in reg if k not in {t for ts in SECTIONS.values() for t in ts}}
    assert not unknown, f"plugin kinds the doc has no section for: {unknown}"
    for section, kinds in SECTIONS.items():
        assert section in table, f"docs/scene-support.md has no section '## {section}'"
        listed = {n for n in table[section] if not n.endswith("(localshade)")}
        expected = set().union(*(reg.get(k, set()) for k in kinds))
        assert listed == expected, (f"{section}: missing {sorted(expected - listed)}, "
                                    f"not Mitsuba plugins {sorted(listed - expected)}")
        bad = {n: s for n, s in table[section].items() if s not in STATUSES}
        assert not bad, f"{section}: statuses must be one of {STATUSES}: {bad}"


def test_scene_support_bsdf_rows_match_the_mapping(mi):
    """Each BSDF that loads with its defaults behaves as its row says: exact (no departure),
    approximate (a departure), refused (UnsupportedError)."""
    from localshade.errors import UnsupportedError
    from localshade.local.departures import Departures
    from localshade.local.materials import map_bsdf
    nested = {"twosided": {"b": {"type": "diffuse"}}, "bumpmap": {"t": {"type": "checkerboard"}, "b": {"type": "diffuse"}},
              "normalmap": {"normalmap": {"type": "bitmap", "raw": True,
                                          "bitmap": mi.Bitmap(np.full((2, 2, 3), 0.5, dtype=np.float32))},
                            "b": {"type": "diffuse"}},
              "mask": {"b": {"type": "diffuse"}},
              "blendbsdf": {"weight": 0.5, "a": {"type": "diffuse"}, "b": {"type": "diffuse"}}}
    checked = 0
    for name, status in _doc_table()["BSDFs"].items():
        plugin = name.split(" ")[0]
        try:
            bsdf = mi.load_dict({"type": plugin, **nested.get(plugin, {})})
        except Exception as exc:   # needs a file (measured) or a polarised variant
            print(f"skip {plugin}: {str(exc)[-80:]}")
            continue
        dep = Departures()
        try:
            map_bsdf(bsdf, shape_id="s", departures=dep)
            got = "approximate" if dep.departures else "exact"
        except UnsupportedError:
            got = "refused"
        print(f"{plugin:<18} doc {status:<12} mapping {got}")
        assert got == status, (plugin, status, got, dep.lines())
        checked += 1
    assert checked >= 15
