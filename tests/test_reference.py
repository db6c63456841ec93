"""The reference renderer, registration with the local model, the ladder, the shared scenes."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import persp_sensor


def phong(kd, ks, n):
    return {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": list(kd)},
            "specular_reflectance": {"type": "rgb", "value": list(ks)}, "exponent": float(n)}


def three_light_scene(mi, size=40, jitter=True):
    T = mi.ScalarTransform4f
    s = persp_sensor(mi, size, origin=(0, -4, 3), fov=45)
    s["sampler"] = {"type": "stratified", "sample_count": 4, "jitter": jitter}
    return {"type": "scene", "sensor": s,
            "floor": {"type": "rectangle", "to_world": T().scale(3), "bsdf": phong((0.5, 0.5, 0.5), (0.2, 0.2, 0.2), 20)},
            "ball": {"type": "sphere", "to_world": T().translate([0, 0, 1]) @ T().scale(0.8),
                     "bsdf": phong((0.2, 0.4, 0.6), (0.3, 0.3, 0.3), 120)},
            "bulb": {"type": "point", "position": [2, -1, 3], "intensity": {"type": "rgb", "value": [20, 15, 10]}},
            "sun": {"type": "directional", "direction": [-1, 0.5, -1], "irradiance": {"type": "rgb", "value": 0.7}},
            "spot": {"type": "spot", "cutoff_angle": 25, "beam_width": 15, "intensity": {"type": "rgb", "value": 40},
                     "to_world": T().look_at(origin=[-2, -2, 4], target=[0, 0, 1], up=[0, 0, 1])}}


def test_per_light_reference_sums_and_is_deterministic(mi):
    from localshade.reference.direct import render_reference
    from localshade.scene.loading import load_scene
    loaded = load_scene(three_light_scene(mi))
    a = render_reference(None, loaded=loaded, seed=3)
    b = render_reference(None, loaded=loaded, seed=3)
    assert np.array_equal(a.rgb, b.rgb)
    parts = sum(a.layer(f"light_{k}") for k in ("bulb", "sun", "spot"))
    np.testing.assert_allclose(parts, a.rgb, rtol=1e-6, atol=1e-7)
    # the scene's own sampling weights are restored
    p = mi.traverse(loaded.scene)
    assert all(float(p[f"{k}.sampling_weight"]) == 1.0 for k in ("bulb", "sun", "spot"))
    assert np.all(a.layer("variance") >= 0)


def test_joint_reference_agrees_in_expectation(mi):
    from localshade.reference.direct import render_reference
    from localshade.scene.loading import load_scene
    loaded = load_scene(three_light_scene(mi, size=24), spp=256)
    per = render_reference(None, loaded=loaded, mode="per_light")
    joint = render_reference(None, loaded=loaded, mode="joint")
    rel = abs(joint.rgb.mean() - per.rgb.mean()) / per.rgb.mean()
    print("mean radiance per-light vs joint:", per.rgb.mean(), joint.rgb.mean(), "rel", rel)
    assert rel < 0.02
    # the per-light estimate has less noise than Mitsuba's one-emitter-per-sample estimate
    assert per.layer("variance").mean() < joint.layer("variance").mean()


@pytest.mark.parametrize("shading", ["phong"])
def test_exactness_ladder_on_phong_materials(mi, shading):
    from localshade.measure.ladder import EXACT_RELMSE, format_table, run_ladder
    rungs, ref = run_ladder(three_light_scene(mi), seed=1, shading=shading)
    print(format_table(rungs))
    names = [r.name for r in rungs]
    assert names[0] == "textbook" and names[-1] == "+ shadows" and "+ Mitsuba spot falloff" in names
    assert rungs[0].metrics["relmse"] > 1e-2
    assert rungs[-1].metrics["relmse"] <= EXACT_RELMSE
    # every textbook departure present in this scene costs something
    for prev, cur in zip(rungs, rungs[1:]):
        assert cur.metrics["relmse"] <= prev.metrics["relmse"] * 1.0001 or cur.name == "+ energy-normalised lobe", cur.name


def test_registration_sample_for_sample(mi):
    """Equal spp and seed: the physical+shadows local image equals the reference per pixel."""
    from localshade.local.config import PHYSICAL
    from dataclasses import replace
    from localshade.reference.direct import render_reference
    from localshade.local.render import render_local
    from localshade.scene.loading import load_scene
    loaded = load_scene(three_light_scene(mi, jitter=True))
    for seed in (0, 5):
        ref = render_reference(None, loaded=loaded, seed=seed)
        loc = render_local(None, replace(PHYSICAL, shadows=True), loaded=loaded, seed=seed)
        err = np.abs(ref.rgb - loc.rgb).max()
        print(f"seed {seed}: max |ref − local| = {err:.2e}")
        assert err <= 1e-5 * max(1.0, float(ref.rgb.max()))


# ---- the third-party scenes -------------------------------------------------------------------

SHARED = {
    "tutorials_simple": "simple.xml",
    "tutorials_cbox": "cbox.xml",
    "data_spot": "docs/scenes/emitter_spot_no_texture.xml",
    "data_directional": "tests/scenes/floating_sphere/test_directional_direct.xml",
    "data_veach_mis": "docs/scenes/integrator_direct_both.xml",
    "blender_test1": "test1.xml",
}


@pytest.mark.parametrize("name", sorted(SHARED))
def test_shared_scene_renders_through_both_paths(name, shared_scenes, mi):
    from localshade.local.config import TEXTBOOK
    from localshade.reference.direct import render_reference
    from localshade.local.render import render_local
    from localshade.scene.loading import load_scene
    path = shared_scenes / name / SHARED[name]
    loaded = load_scene(path, spp=1, resolution=(24, 18))
    ref = render_reference(None, loaded=loaded)
    loc = render_local(None, TEXTBOOK, loaded=loaded, unsupported="mask")
    for f in (ref, loc):
        for k, v in f.channels.items():
            assert np.all(np.isfinite(v)), (name, k)
    assert ref.rgb.max() > 0 and loc.rgb.max() > 0
    if name == "tutorials_cbox":
        assert "mask.Y" in loc.channels and loc.channels["mask.Y"].max() > 0  # the glass sphere


def test_tutorials_simple_ladder_is_exact(shared_scenes, mi):
    from localshade.measure.ladder import run_ladder
    rungs, _ = run_ladder(shared_scenes / "tutorials_simple/simple.xml", spp=2, resolution=(48, 48))
    print([(r.name, r.metrics["relmse"]) for r in rungs])
    assert rungs[-1].metrics["relmse"] <= 1e-6
