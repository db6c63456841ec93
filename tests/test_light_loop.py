"""Lights as data (``localshade.local.light_loop``) against the unrolled path (``shading.light_terms``
plus ``local_phong``'s visibility and material factors), on the same shading points.

Every light kind and option (point, spot with each falloff law, directional, attenuation constants,
flaps, area-point normals, shared sources), flat/Phong (one point) and Gouraud-like three-point
evaluation, with and without shadows; diffuse, specular and the per-source sums must agree to
float precision (the numbers are printed).  Then: a new light set, of another size, compiles
nothing.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

TOL = 2e-6          # relative to the peak: float precision of a few dozen operations


def _lights():
    from localshade.local.description import Light
    return [
        Light("p0", "point", (3.0, 2.0, 1.0), position=(1.5, 2.0, 2.5), source="a"),
        Light("p1", "point", (1.0, 1.5, 2.0), position=(-2.0, 1.0, 1.5), source="b", attenuation=(1.0, 0.2, 0.05)),
        Light("s0", "spot", (6.0, 5.0, 4.0), position=(0.0, 3.0, 1.0), direction=(0.0, -0.95, -0.31),
              cutoff_deg=30.0, beam_width_deg=20.0, source="c"),
        Light("s1", "spot", (2.0, 2.0, 2.0), position=(1.0, 2.5, -1.0), direction=(-0.3, -0.9, 0.3),
              cutoff_deg=40.0, beam_width_deg=40.0, source="c", attenuation=(0.5, 0.1, 0.02)),
        Light("d0", "directional", (0.8, 0.9, 1.0), direction=(0.3, -0.8, -0.52), source="d"),
        Light("f0", "point", (2.0, 1.0, 1.0), position=(0.5, 1.5, 2.0), source="a",
              flaps=((1.0, 0.0, 0.0, 0.2), (0.0, 0.0, 1.0, 0.1))),
        Light("n0", "point", (4.0, 4.0, 3.0), position=(-1.0, 2.0, 0.5), normal=(0.2, -0.95, 0.24), source="e"),
    ]


def _scene(mi):
    from tests.conftest import persp_sensor
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene", "sensor": persp_sensor(mi, 24, origin=(0.5, 2.5, 5.0), fov=50),
        "ball": {"type": "sphere", "radius": 0.7, "bsdf": {"type": "diffuse"}},
        "box": {"type": "cube", "to_world": T().translate([0.9, -0.3, 0.4]).scale(0.3), "bsdf": {"type": "diffuse"}},
        "floor": {"type": "rectangle", "to_world": T().translate([0, -0.7, 0]).rotate([1, 0, 0], -90).scale(4),
                  "bsdf": {"type": "diffuse"}}})


def _points(mi, scene, three: bool):
    """Camera rays → hits; one evaluation point (Phong) or three perturbed ones (Gouraud-like)."""
    import drjit as dr
    from localshade.local.shading import EvalPoint
    sensor = scene.sensors()[0]
    res = 24
    idx = dr.arange(mi.UInt32, res * res)
    pos = mi.Point2f(mi.Float(idx % res) + 0.5, mi.Float(idx // res) + 0.5) / res
    ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
    si = scene.ray_intersect(ray)
    lit = si.is_valid()
    n = si.sh_frame.n
    if not three:
        pts = [EvalPoint(mi.Float(1.0), si.p, n, -ray.d)]
    else:
        w = [mi.Float(0.2), mi.Float(0.3), mi.Float(0.5)]
        off = [mi.Vector3f(0.05, 0, 0), mi.Vector3f(0, 0.04, 0), mi.Vector3f(0, 0, -0.03)]
        pts = [EvalPoint(w[c], si.p + off[c], dr.normalize(n + off[c]), -ray.d) for c in range(3)]
    return si, lit, pts


def _unrolled(mi, points, desc, exponent, model, kd, ks, lit, si, scene, sources):
    """local_phong's direct stage, as written there (light_terms, then visibility and Kd/Ks)."""
    import drjit as dr
    from localshade.local.shading import light_terms
    inv_pi = 1.0 / math.pi
    diffuse, specular, per = mi.Color3f(0.0), mi.Color3f(0.0), []
    for light, (d_l, s_l) in zip(desc.lights, light_terms(points, desc, exponent, model)):
        vis = mi.Bool(lit)
        if model.shadows:
            if light.kind == "directional":
                r = si.spawn_ray(-dr.opaque(mi.Vector3f, light.direction))
            else:
                r = si.spawn_ray_to(dr.opaque(mi.Point3f, light.position))
            vis &= ~scene.ray_test(r, lit)
        c_d = dr.select(vis, inv_pi * kd * d_l, 0.0)
        c_s = dr.select(vis, inv_pi * ks * s_l, 0.0)
        diffuse += c_d
        specular += c_s
        per.append((light.source, c_d + c_s))
    out = []
    for src in sources:
        acc = mi.Color3f(0.0)
        for s, c in per:
            if s == src:
                acc += c
        out.append(acc)
    return diffuse, specular, out


def _np(c):
    return np.stack([np.array(c[i]) for i in range(3)], -1).astype(np.float64)


@pytest.mark.parametrize("preset, shading, falloff, shadows", [
    ("physical", "phong", "mitsuba", False), ("physical", "gouraud", "mitsuba", True),
    ("textbook", "phong", "cone", True), ("textbook", "gouraud", "warn", False)])
def test_loop_equals_unrolled(mi, shading, falloff, shadows, preset):
    from localshade.local import config
    from localshade.local.light_loop import light_loop, pack_lights
    model = replace(config.preset(preset), spot_falloff=falloff, shadows=shadows)
    scene = _scene(mi)
    si, lit, pts = _points(mi, scene, shading == "gouraud")
    lights = _lights()

    class Desc:
        pass
    desc = Desc()
    desc.lights = lights
    sources = list(dict.fromkeys(l.source for l in lights))
    exponent = mi.Float(24.0)
    kd, ks = mi.Color3f(0.6, 0.5, 0.4), mi.Color3f(0.3, 0.3, 0.3)
    ref = _unrolled(mi, pts, desc, exponent, model, kd, ks, lit, si, scene, sources)
    got = light_loop(pts, model, pack_lights(lights), exponent, kd=kd, ks=ks, lit=lit, si=si, scene=scene,
                     per_source=True)
    peak = max(float(np.max(_np(ref[0]))), float(np.max(_np(ref[1]))))
    assert peak > 0
    pairs = [("diffuse", ref[0], got.diffuse), ("specular", ref[1], got.specular)]
    pairs += [(f"source {s}", a, b) for s, a, b in zip(sources, ref[2], got.per_source)]
    assert len(got.per_source) == len(sources)
    for name, a, b in pairs:
        a, b = _np(a), _np(b)
        err = float(np.max(np.abs(a - b))) / peak
        print(f"{preset}/{shading}/{falloff}/shadows={shadows} {name}: max|Δ|/peak = {err:.2e} (peak {peak:.4g}, "
              f"sum {a.sum():.6g} vs {b.sum():.6g})")
        assert err <= TOL, name
        if name.startswith("source"):
            assert a.sum() > 0, f"{name}: an empty light proves nothing"


def test_new_light_set_compiles_nothing(mi):
    """The kernel does not depend on the lights: another set, of another size, reuses it."""
    import drjit as dr
    from localshade.local import config
    from localshade.local.description import Light
    from localshade.local.light_loop import light_loop, pack_lights
    model = replace(config.PHYSICAL, shadows=True)
    scene = _scene(mi)
    si, lit, pts = _points(mi, scene, False)
    # evaluated first: otherwise the first kernel also computes the hits (and stores them)
    dr.eval(si, lit, pts[0].p, pts[0].n, pts[0].to_viewer)
    sets = [_lights(), _lights()[:3],
            [Light(f"q{i}", "point", (1.0, 1.0, 1.0), position=(math.cos(i), 2.0, math.sin(i)), source="q")
             for i in range(40)]]
    compiled = []
    for lights in sets:
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
            dr.kernel_history_clear()
            r = light_loop(pts, model, pack_lights(lights), mi.Float(16.0), kd=mi.Color3f(0.5), ks=mi.Color3f(0.2),
                           lit=lit, si=si, scene=scene)
            dr.eval(r.diffuse, r.specular)
            dr.sync_thread()
            hist = [k for k in dr.kernel_history() if str(k.get("type", "")).endswith("JIT")]
        compiled.append(sum(1 for k in hist if not k.get("cache_hit")))
    print("kernels compiled per light set (7, 3, 40 lights):", compiled)
    assert compiled[1] == 0 and compiled[2] == 0


@pytest.mark.parametrize("scene", ["coloured_lights.xml", "spot_cone_flaps.xml", "attenuation.xml"])
def test_integrator_paths_give_the_same_pixels(mi, scene):
    """``local_phong``'s ``light_loop = loop`` and ``unrolled`` render the same image and per-light
    layers (physical preset + shadows, every light kind of the project's scenes)."""
    from pathlib import Path

    from localshade.local.config import PHYSICAL
    from localshade.scene.loading import load_scene
    loaded = load_scene(Path(__file__).resolve().parents[1] / "mitsuba_scenes" / scene, resolution=(48, 48), spp=1)
    out = {}
    for path in ("loop", "unrolled"):
        integ = mi.load_dict({"type": "local_phong", "light_loop": path, "bypass_film": True})
        integ.configure(replace(PHYSICAL, shadows=True), per_light=True)
        integ.prepare(loaded.scene, loaded.sensor, loaded)
        assert (integ._packed is not None) == (path == "loop")
        out[path] = np.array([np.array(c) for c in integ.render_channels(loaded.scene, loaded.sensor, seed=0, spp=1)])
    worst = float(np.max(np.abs(out["loop"] - out["unrolled"])))
    print(f"{scene}: max |loop - unrolled| = {worst:.3g} over {out['loop'].shape[0]} channels")
    assert worst <= 1e-6 * max(1.0, float(np.max(np.abs(out["unrolled"]))))
