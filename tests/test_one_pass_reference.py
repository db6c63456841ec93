"""The one-pass delta-light reference equals the per-emitter ``direct`` sum (the audit path).

Every delta-lit scene of ``mitsuba_scenes/`` and of the shared third-party scenes, plus a
generated scene with many mixed delta emitters (point, spot, directional, occluders), rendered
both ways at the same sample positions: relMSE ≤ 1e-6 on the beauty and on every per-light
layer (the numbers are printed).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RELMSE_MAX = 1e-6
RES = (16, 16)


def _relmse(ref, test, eps=1e-2):
    r = np.asarray(ref, np.float64)
    return float(np.mean((np.asarray(test, np.float64) - r) ** 2 / (r * r + eps)))


def _delta_scenes(paths, spp=2):
    from localshade.errors import InputError
    from localshade.reference.direct import is_delta
    from localshade.scene.loading import load_scene
    out = []
    for p in paths:
        if "include" in p.parts or "fragments" in p.parts:      # pieces of scenes, not scenes
            continue
        try:
            loaded = load_scene(str(p), resolution=RES, spp=spp)
        except InputError:
            continue
        em = list(loaded.scene.emitters())
        if em and all(is_delta(e) for e in em):
            out.append((p, loaded))
    return out


def _compare(loaded, label):
    from localshade.reference.direct import render_reference
    a = render_reference(None, loaded=loaded, mode="per_light")
    b = render_reference(None, loaded=loaded, mode="one_pass")

    rel = _relmse(a.rgb, b.rgb)
    print(f"{label}: relMSE(one_pass, per_light) = {rel:.3e}; peak {float(np.max(a.rgb)):.4g} vs {float(np.max(b.rgb)):.4g}")
    assert float(np.max(a.rgb)) > 0.0, f"{label}: a black reference proves nothing"
    assert rel <= RELMSE_MAX
    np.testing.assert_array_equal(a.alpha, b.alpha)
    for layer in a.layers():
        if layer.startswith("light_"):
            r = _relmse(a.layer(layer), b.layer(layer))
            print(f"  {layer}: relMSE {r:.3e}")
            assert r <= RELMSE_MAX
    va, vb = a.layer("variance"), b.layer("variance")
    assert np.max(np.abs(va - vb)) <= 1e-4 * max(1.0, float(np.max(va))), (np.max(va), np.max(vb))
    return rel


# 1 spp: every lane stores each light's value (0 included) and sums its square in the kernel;
# 2 spp: atomic per-pixel sums, the squares summed after the render
@pytest.mark.parametrize("spp", [1, 2])
def test_project_delta_scenes(mi, spp):
    scenes = _delta_scenes(sorted((ROOT / "mitsuba_scenes").glob("*.xml")), spp)
    assert len(scenes) >= 5, [str(p) for p, _ in scenes]
    for p, loaded in scenes:
        _compare(loaded, p.name)


@pytest.mark.parametrize("spp", [1, 2])
def test_shared_delta_scenes(mi, shared_scenes, spp):
    scenes = _delta_scenes(sorted(shared_scenes.rglob("*.xml")), spp)
    assert scenes, "no delta-lit shared scene found"
    for p, loaded in scenes:
        _compare(loaded, str(p.relative_to(shared_scenes)))


def _many_lights_scene(mi, count=13):
    from tests.conftest import persp_sensor
    T = mi.ScalarTransform4f
    d = {"type": "scene", "sensor": persp_sensor(mi, 16, origin=(0, 2, 6), fov=45),
         "ball": {"type": "sphere", "radius": 0.8,
                  "bsdf": {"type": "roughplastic", "alpha": 0.3,
                           "diffuse_reflectance": {"type": "rgb", "value": [0.6, 0.4, 0.3]}}},
         "box": {"type": "cube", "to_world": T().translate([1.2, -0.4, 0.5]).scale(0.35),
                 "bsdf": {"type": "diffuse"}},
         "floor": {"type": "rectangle", "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90).scale(5),
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.6, 0.5]}}}}
    for i in range(count):
        a = 2 * np.pi * i / count
        p = [3 * np.cos(a), 1.5 + 0.5 * np.sin(3 * a), 3 * np.sin(a)]
        col = {"type": "rgb", "value": [1.0 + (i % 3), 1.0 + (i % 2), 2.0]}
        if i % 4 == 3:
            d[f"sun{i}"] = {"type": "directional", "direction": [-p[0], -1.0, -p[2]], "irradiance": col}
        elif i % 4 == 1:
            d[f"spot{i}"] = {"type": "spot", "to_world": T().look_at(origin=p, target=[0, 0, 0], up=[0, 1, 0]),
                             "cutoff_angle": 25.0, "beam_width": 15.0, "intensity": col}
        else:
            d[f"lamp{i}"] = {"type": "point", "position": p, "intensity": col}
    return d


@pytest.mark.parametrize("spp", [1, 4])    # 1: plain per-pixel stores; 4: atomic per-pixel sums
def test_many_mixed_delta_lights(mi, spp):
    from localshade.scene.loading import load_scene
    loaded = load_scene(_many_lights_scene(mi), spp=spp)
    assert len(list(loaded.scene.emitters())) == 13
    _compare(loaded, f"13 mixed delta lights, {spp} spp")


def test_unequal_passes(mi):
    """Passes of unequal sample counts: each light's layer is their sample-weighted mean, as
    ``render_frame`` weights the film's passes (the beauty is the sum of the layers)."""
    from localshade.local.render import pass_schedule
    from localshade.scene.loading import load_scene
    loaded = load_scene(_many_lights_scene(mi, 5), spp=100)
    schedule = pass_schedule(loaded.resolution, 100, sampler=loaded.sensor.sampler().class_name())
    print("passes", schedule)
    assert len(set(schedule)) > 1, schedule
    _compare(loaded, f"5 mixed delta lights, passes {schedule}")


def test_equal_passes(mi, monkeypatch):
    """Several passes of equal sample counts (forced by a small pass size): each layer is their
    mean, summed pass by pass on the device, as ``render_frame`` averages the film's."""
    import localshade.local.render as render
    from localshade.scene.loading import load_scene
    monkeypatch.setattr(render, "SAMPLES_PER_PASS", 4 * 16 * 16)
    loaded = load_scene(_many_lights_scene(mi, 5), spp=12)
    schedule = render.pass_schedule(loaded.resolution, 12, sampler=loaded.sensor.sampler().class_name())
    print("passes", schedule)
    assert len(schedule) > 1 and len(set(schedule)) == 1, schedule
    _compare(loaded, f"5 mixed delta lights, passes {schedule}")


def test_auto_picks_one_pass_and_refuses_non_delta(mi):
    from localshade.errors import InputError
    from localshade.reference.direct import render_reference
    from localshade.scene.loading import load_scene
    loaded = load_scene(_many_lights_scene(mi, 3), spp=1)
    f = render_reference(None, loaded=loaded)
    assert "one_pass" in repr(f.attributes), f.attributes
    area = load_scene(str(ROOT / "mitsuba_scenes" / "area_room.xml"), resolution=RES, spp=1)
    with pytest.raises(InputError):
        render_reference(None, loaded=area, mode="one_pass")
