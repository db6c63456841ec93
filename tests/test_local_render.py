"""The local renderer against closed forms, hand values and Mitsuba's own emitters."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import ortho_sensor, persp_sensor, uv_sphere_mesh

RHO = (0.8, 0.5, 0.2)


def diffuse(rgb=RHO):
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(rgb)}}


def render(mi, scene, model="physical", sets=(), **kw):
    from localshade.local.config import apply_overrides, preset
    from localshade.local.render import render_local
    return render_local(scene, apply_overrides(preset(model), list(sets)), **kw)


def covered(frame):
    return frame.alpha > 0.999


def rel_err(got, want, mask):
    return float(np.max(np.abs(got[mask] - want[mask]) / np.maximum(np.abs(want[mask]), 1e-12)))


# ---- closed forms: Lambert sphere -----------------------------------------------------------

def test_lambert_sphere_directional_closed_form(mi):
    E = 2.0
    scene = {"type": "scene", "sensor": ortho_sensor(mi, 48), "ball": {"type": "sphere", "bsdf": diffuse()},
             "sun": {"type": "directional", "direction": [-1, -1, -2], "irradiance": {"type": "rgb", "value": E}}}
    f = render(mi, scene)
    P = f.layer("P")
    with np.errstate(invalid="ignore"):  # background pixels have P = 0
        n = P / np.linalg.norm(P, axis=-1, keepdims=True)
    to_light = -np.array([-1, -1, -2]) / math.sqrt(6)
    cos = np.maximum(n @ to_light, 0)
    m = covered(f) & (cos > 0.05)  # below, float32 normals dominate the relative error
    for c in range(3):
        want = RHO[c] / math.pi * E * cos
        err = rel_err(f.rgb[..., c], want, m)
        print(f"directional channel {c}: max relative error {err:.2e} over {m.sum()} pixels")
        assert err <= 1e-5
    assert np.all(f.rgb[covered(f) & (cos <= 0)] == 0)


def test_lambert_sphere_point_closed_form(mi):
    I, L = 30.0, np.array([2.0, 1.0, 3.0])
    scene = {"type": "scene", "sensor": ortho_sensor(mi, 48), "ball": {"type": "sphere", "bsdf": diffuse()},
             "bulb": {"type": "point", "position": L.tolist(), "intensity": {"type": "rgb", "value": I}}}
    f = render(mi, scene)
    P = f.layer("P").astype(np.float64)
    with np.errstate(invalid="ignore"):  # background pixels have P = 0
        n = P / np.linalg.norm(P, axis=-1, keepdims=True)
    d = L - P
    dist = np.linalg.norm(d, axis=-1)
    cos = np.maximum(np.einsum("ijk,ijk->ij", n, d / dist[..., None]), 0)
    m = covered(f) & (cos > 0.05)  # below, float32 normals dominate the relative error
    for c in range(3):
        want = RHO[c] / math.pi * I / dist**2 * cos
        err = rel_err(f.rgb[..., c], want, m)
        print(f"point channel {c}: max relative error {err:.2e}")
        assert err <= 1e-5


# ---- every light type and attenuation against hand values -------------------------------------

def plane_scene(mi, light, size=16):
    """A unit-albedo diffuse plane z=0 (2×2 m) seen from above, one light."""
    return {"type": "scene", "sensor": ortho_sensor(mi, size, scale=1.0),
            "floor": {"type": "rectangle", "bsdf": diffuse((1, 1, 1))}, "lamp": light}


def centre_value(frame):
    h, w = frame.rgb.shape[:2]
    P = frame.layer("P")
    on_floor = np.abs(P[..., 2]) < 1e-5
    i = np.argmin(np.where(on_floor, np.linalg.norm(P[..., :2], axis=-1), np.inf))
    return frame.rgb.reshape(-1, 3)[i], P.reshape(-1, 3)[i]


@pytest.mark.parametrize("consts,clamp", [((1.0, 0.5, 0.25), True), ((0.0, 0.0, 1.0), True), ((0.1, 0.0, 0.0), True),
                                         ((0.1, 0.0, 0.0), False)])
def test_attenuation_hand_values(mi, consts, clamp):
    h, I = 2.0, 5.0
    scene = plane_scene(mi, {"type": "point", "position": [0, 0, h], "intensity": {"type": "rgb", "value": I}})
    c = ",".join(str(x) for x in consts)
    f = render(mi, scene, sets=[f"attenuation={c}", f"attenuation_clamp={clamp}"])
    v, p = centre_value(f)
    d = math.sqrt(h * h + p[0] ** 2 + p[1] ** 2)
    fatt = 1.0 / (consts[0] + consts[1] * d + consts[2] * d * d)
    if clamp:
        fatt = min(fatt, 1.0)
    want = I * fatt * (h / d) / math.pi
    print(f"c={consts} clamp={clamp}: got {v[0]:.6f}, hand value {want:.6f}")
    assert v[0] == pytest.approx(want, rel=1e-5)


@pytest.mark.parametrize("spp", [1, 4])
def test_overflow_is_refused_at_any_spp(mi, spp):
    """Mitsuba's film drops non-finite samples without a word (those pixels develop to 0), so
    at more than 1 spp an overflowing setting once gave a black image with exit 0.  Every sample
    of the plane overflows here (1/(1e-50 d²) is inf in float32): the render is refused, and
    through the film the count is of samples, all of them."""
    from localshade.errors import InputError
    scene = plane_scene(mi, {"type": "point", "position": [0, 0, 2], "intensity": {"type": "rgb", "value": 4.0}})
    scene["sensor"]["sampler"] = {"type": "independent", "sample_count": spp}
    with pytest.raises(InputError, match="non-finite") as exc:
        render(mi, scene, sets=["attenuation=1e-50,0,0", "attenuation_clamp=false"], spp=spp)
    print(exc.value)
    if spp > 1:     # the ortho camera sees only the plane: every sample of every pixel is inf
        assert f"in {16 * 16 * spp} sample(s)" in str(exc.value)
    ok = render(mi, scene, sets=["attenuation=1e-50,0,0"], spp=spp)      # clamped: finite, lit
    assert np.isfinite(ok.rgb).all() and ok.rgb.min() > 0


def test_attenuation_per_light_id(mi):
    scene = plane_scene(mi, {"type": "point", "position": [0, 0, 2], "intensity": {"type": "rgb", "value": 4.0}})
    a = render(mi, scene, sets=["attenuation.lamp=1,0,0"])
    v, p = centre_value(a)
    d = math.sqrt(4 + p[0] ** 2 + p[1] ** 2)
    assert v[0] == pytest.approx(4.0 * (2 / d) / math.pi, rel=1e-5)
    from localshade.errors import InputError
    with pytest.raises(InputError, match="nolight"):
        render(mi, scene, sets=["attenuation.nolight=1,0,0"])


def test_directional_hand_value(mi):
    scene = plane_scene(mi, {"type": "directional", "direction": [0, -1, -1], "irradiance": {"type": "rgb", "value": 3.0}})
    f = render(mi, scene, model="textbook")
    v, _ = centre_value(f)
    assert v[0] == pytest.approx(3.0 * math.cos(math.pi / 4) / math.pi, rel=1e-5)


def spot(mi, cutoff=30.0, beam=20.0, I=10.0, h=2.0):
    T = mi.ScalarTransform4f
    return {"type": "spot", "cutoff_angle": cutoff, "beam_width": beam,
            "to_world": T().look_at(origin=[0, 0, h], target=[0, 0, 0], up=[0, 1, 0]),
            "intensity": {"type": "rgb", "value": I}}


@pytest.mark.parametrize("falloff", ["mitsuba", "cone", "warn"])
def test_spot_falloff_hand_values(mi, falloff):
    h, I, cutoff, beam = 1.0, 10.0, 40.0, 20.0
    scene = plane_scene(mi, spot(mi, cutoff, beam, I, h), size=33)
    f = render(mi, scene, sets=[f"spot_falloff={falloff}", "warn_exponent=4"])
    P = f.layer("P").reshape(-1, 3).astype(np.float64)
    got = f.rgb.reshape(-1, 3)[:, 0]
    r = np.linalg.norm(P[:, :2], axis=1)
    d = np.sqrt(h * h + r * r)
    theta = np.degrees(np.arctan2(r, h))
    cos = h / d
    if falloff == "mitsuba":
        fall = np.where(theta <= beam, 1.0, (cutoff - theta) / (cutoff - beam))
    elif falloff == "cone":
        fall = np.ones_like(theta)
    else:
        fall = cos**4
    fall = np.where(theta < cutoff, fall, 0.0)
    want = I * fall / d**2 * cos / math.pi
    keep = np.abs(theta - cutoff) > 0.5  # pixels right on the cone edge may fall either side
    print(f"{falloff}: max abs error {np.max(np.abs(got - want)[keep]):.2e}")
    np.testing.assert_allclose(got[keep], want[keep], rtol=1e-4, atol=1e-6)


def test_spot_matches_mitsuba_spot_emitter(mi):
    """Local spot (Mitsuba falloff, shadows) == Mitsuba's direct with its own spot emitter."""
    from localshade.reference.direct import render_reference
    from localshade.scene.loading import load_scene
    scene = {"type": "scene", "sensor": persp_sensor(mi, 48, origin=(0, -3, 3)),
             "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(2), "bsdf": diffuse((0.7, 0.7, 0.7))},
             "lamp": spot(mi, 35.0, 15.0, 20.0, 1.5)}
    loaded = load_scene(scene)
    ref = render_reference(None, loaded=loaded)
    loc = render(mi, None, sets=["shadows=true"], loaded=loaded)
    diff = np.abs(loc.rgb - ref.rgb).max()
    print(f"max |local − Mitsuba spot| = {diff:.2e} (peak {ref.rgb.max():.3f})")
    assert diff <= 1e-5 * max(1.0, float(ref.rgb.max()))
    assert ref.rgb.max() > 0.1


def test_flaps_confine_light(mi):
    scene = plane_scene(mi, {"type": "point", "position": [0, 0, 2], "intensity": {"type": "rgb", "value": 4.0}})
    f = render(mi, scene, sets=["flaps.lamp=1,0,0,0"])  # only x >= 0 is lit
    P = f.layer("P")
    lit = f.rgb[..., 0] > 0
    cov = covered(f)
    assert np.all(P[..., 0][lit] >= -1e-6)
    assert np.all(lit[cov & (P[..., 0] > 0.05)])
    assert not np.any(lit[cov & (P[..., 0] < -0.05)])


def test_area_light_point_approximation(mi):
    """One rectangle emitter → a point I(θ) = L·A·cosθ at its centre (k = 1)."""
    T = mi.ScalarTransform4f
    L, h = 3.0, 2.0
    emitter = {"type": "rectangle", "to_world": T().translate([0, 0, h]) @ T().rotate([1, 0, 0], 180) @ T().scale(0.1),
               "emitter": {"type": "area", "radiance": {"type": "rgb", "value": L}}}
    scene = plane_scene(mi, emitter)
    f = render(mi, scene, sets=["area_light_points=1"])
    v, p = centre_value(f)
    d = math.sqrt(h * h + p[0] ** 2 + p[1] ** 2)
    A = 0.2 * 0.2
    want = L * A * (h / d) / d**2 * (h / d) / math.pi
    assert v[0] == pytest.approx(want, rel=1e-4)
    k4 = render(mi, scene, sets=["area_light_points=4"])
    v4, _ = centre_value(k4)
    assert v4[0] == pytest.approx(want, rel=2e-2)


# ---- textbook terms ------------------------------------------------------------------------

def phong_bsdf(kd, ks, n):
    return {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": list(kd)},
            "specular_reflectance": {"type": "rgb", "value": list(ks)}, "exponent": n}


def test_specular_models_hand_values(mi):
    """Mirror configuration at the plane centre: R·V = N·H = 1, N·L = cos 45° → closed forms."""
    n = 20.0
    T = mi.ScalarTransform4f
    cam = {"type": "perspective", "fov": 1.0, "to_world": T().look_at(origin=[0, -2, 2], target=[0, 0, 0], up=[0, 0, 1]),
           "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"}},
           "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}}
    scene = {"type": "scene", "sensor": cam, "floor": {"type": "rectangle", "bsdf": phong_bsdf((0, 0, 0), (0.5, 0.5, 0.5), n)},
             "lamp": {"type": "directional", "direction": [0, -1, -1], "irradiance": {"type": "rgb", "value": 1.0}}}
    c45 = math.cos(math.pi / 4)
    cases = {
        ("textbook", ()): 0.5 / math.pi,
        ("physical", ()): 0.5 * (n + 2) / (2 * math.pi) * c45,
        ("physical", ("specular=blinn",)): 0.5 * (n + 2) * (n + 4) / (8 * math.pi * (2 ** (-n / 2) + n)) * c45,
        ("physical", ("specular=blinn", "normalisation=energy_approx")): 0.5 * (n + 8) / (8 * math.pi) * c45,
        ("textbook", ("specular_cosine=true",)): 0.5 / math.pi * c45,
    }
    for (model, sets), want in cases.items():
        f = render(mi, scene, model=model, sets=list(sets) + ["ambient=none"])
        got = float(f.layer("specular")[0, 0, 0])
        print(model, sets, got, want)
        assert got == pytest.approx(want, rel=2e-3)


def test_negative_cosine_gives_zero_and_metal_plastic_tint(mi):
    scene = {"type": "scene", "sensor": ortho_sensor(mi, 24), "ball": {"type": "sphere", "bsdf": phong_bsdf((0.05, 0.05, 0.0), (0.9, 0.6, 0.1), 30)},
             "sun": {"type": "directional", "direction": [0, 0, 1], "irradiance": {"type": "rgb", "value": 1.0}}}
    f = render(mi, scene)  # light from behind the sphere as seen from the camera
    assert np.all(f.layer("diffuse") == 0) and np.all(f.layer("specular") == 0)
    from localshade.local.materials import map_bsdf
    metal = map_bsdf(mi.load_dict({"type": "roughconductor", "material": "Au", "alpha": 0.2}), shape_id="m")
    plastic = map_bsdf(mi.load_dict({"type": "roughplastic", "alpha": 0.2}), shape_id="p")
    assert metal.ks[0] > metal.ks[2] * 1.5 and metal.kd == (0, 0, 0)   # metal: tinted specular
    assert plastic.ks[0] == plastic.ks[1] == plastic.ks[2]               # plastic: white specular
    assert metal.exponent == pytest.approx(2 / 0.04 - 2)


def test_ambient_counted_once(mi):
    Lenv = 0.25

    def scene(nlights):
        d = {"type": "scene", "sensor": ortho_sensor(mi, 16), "ball": {"type": "sphere", "bsdf": diffuse()},
             "sky": {"type": "constant", "radiance": {"type": "rgb", "value": Lenv}}}
        for i in range(nlights):
            d[f"l{i}"] = {"type": "point", "position": [i - 1.0, 2.0, 3.0], "intensity": {"type": "rgb", "value": 5.0}}
        return d
    one, three = render(mi, scene(1), model="textbook"), render(mi, scene(3), model="textbook")
    m = one.channels["A"] > 0  # A = coverage: 0 over the sky (docs/exr-layers.md)
    for c in range(3):
        np.testing.assert_allclose(one.layer("ambient")[..., c][m], RHO[c] * Lenv, rtol=1e-6)
    np.testing.assert_array_equal(one.layer("ambient"), three.layer("ambient"))
    assert three.layer("diffuse").sum() > 2.5 * one.layer("diffuse").sum()


def test_layers_sum_to_beauty(mi, shared_scenes):
    f = render(mi, str(shared_scenes / "data_spot/docs/scenes/emitter_spot_no_texture.xml"), model="textbook",
               spp=2, resolution=(48, 36), sets=["tessellate=12", "shading=gouraud"])
    total = f.layer("ambient") + f.layer("diffuse") + f.layer("specular")
    if f.has_layer("emission"):
        total = total + f.layer("emission")
    err = np.abs(total - f.rgb).max()
    print("max |ambient+diffuse+specular+emission − beauty| =", err)
    assert err <= 1e-6 * max(1.0, float(f.rgb.max()))
    assert f.layer("ambient").max() > 0 and f.layer("diffuse").max() > 0


# ---- shading models on a tessellated sphere --------------------------------------------------

def test_flat_shading_constant_per_face(mi):
    mesh, pos, faces = uv_sphere_mesh(mi, 8, bsdf=phong_bsdf((0.6, 0.6, 0.6), (0.3, 0.3, 0.3), 10))
    scene = {"type": "scene", "sensor": persp_sensor(mi, 64, fov=30), "ball": mesh,
             "bulb": {"type": "point", "position": [2, 3, 4], "intensity": {"type": "rgb", "value": 30.0}}}
    f = render(mi, scene, sets=["shading=flat"])
    P = f.layer("P").reshape(-1, 3).astype(np.float64)
    rgb = f.rgb.reshape(-1, 3)
    m = covered(f).reshape(-1)
    # the face of each pixel: the plane through the face that the hit point lies on, inside it
    v0, v1, v2 = pos[faces[:, 0]], pos[faces[:, 1]], pos[faces[:, 2]]
    fn = np.cross(v1 - v0, v2 - v0)
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    # the face of each pixel: the one whose triangle contains the hit point
    rel = P[:, None, :] - v0[None]
    on_plane = np.abs(np.einsum("pfk,fk->pf", rel, fn)) < 1e-4
    e1, e2 = v1 - v0, v2 - v0
    d00, d01, d11 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    d20, d21 = np.einsum("pfk,fk->pf", rel, e1), np.einsum("pfk,fk->pf", rel, e2)
    den = d00 * d11 - d01 * d01
    b1, b2 = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
    inside = on_plane & (b1 > 1e-3) & (b2 > 1e-3) & (b1 + b2 < 1 - 1e-3)
    face = np.where(inside.sum(1) == 1, np.argmax(inside, axis=1), -1)
    m &= face >= 0
    checked = 0
    for fid in np.unique(face[m]):
        sel = m & (face == fid)
        if sel.sum() >= 3:
            spread = rgb[sel].max(axis=0) - rgb[sel].min(axis=0)
            assert np.all(spread <= 1e-6 * max(1.0, rgb[sel].max())), (fid, spread)
            checked += 1
    print(f"{checked} faces checked constant")
    assert checked >= 10


def test_gouraud_misses_highlight_phong_shows(mi):
    """A small highlight in the middle of a face: Phong shading shows it, Gouraud interpolates it away."""
    mesh, pos, faces = uv_sphere_mesh(mi, 12, bsdf=phong_bsdf((0.1, 0.1, 0.1), (0.8, 0.8, 0.8), 400))
    # aim the mirror direction at a face centroid near the view axis
    cent = pos[faces].mean(axis=1)
    fc = cent[np.argmax(cent[:, 2] / np.linalg.norm(cent, axis=1))]
    n = fc / np.linalg.norm(fc)
    eye = np.array([0, 0, 6.0])
    v = eye - n
    v /= np.linalg.norm(v)
    l = 2 * np.dot(n, v) * n - v
    scene = {"type": "scene", "sensor": persp_sensor(mi, 96, origin=tuple(eye), fov=22), "ball": mesh,
             "sun": {"type": "directional", "direction": (-l).tolist(), "irradiance": {"type": "rgb", "value": 2.0}}}
    ph = render(mi, scene, sets=["shading=phong", "vertex_normals=mesh"])
    go = render(mi, scene, sets=["shading=gouraud"])
    sp, sg = float(ph.layer("specular").max()), float(go.layer("specular").max())
    print(f"peak specular: Phong shading {sp:.3f}, Gouraud {sg:.3f}")
    assert sp > 0.5
    assert sg < 0.3 * sp


def test_affine_interpolation_differs_under_perspective_only(mi):
    mesh, _, _ = uv_sphere_mesh(mi, 6, bsdf=diffuse())
    light = {"type": "point", "position": [1, 2, 3], "intensity": {"type": "rgb", "value": 20.0}}
    for sensor, differs in ((persp_sensor(mi, 48, origin=(0, 0, 2.5), fov=60), True), (ortho_sensor(mi, 48), False)):
        scene = {"type": "scene", "sensor": sensor, "ball": mesh, "bulb": light}
        a = render(mi, scene, sets=["shading=gouraud", "interpolation=perspective"])
        b = render(mi, scene, sets=["shading=gouraud", "interpolation=affine"])
        d = float(np.abs(a.rgb - b.rgb).max())
        print("perspective camera" if differs else "orthographic camera", "max difference", d)
        assert (d > 1e-3) if differs else (d < 1e-5)


def test_vertex_normal_rules(mi):
    from localshade.local.scene_import import vertex_normals
    # a corner of a cube: three faces, one of twice the area
    P = np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2]])
    u = vertex_normals(P, F, "uniform")[0]
    a = vertex_normals(P, F, "area")[0]
    np.testing.assert_allclose(u, -np.ones(3) / math.sqrt(3), atol=1e-12)
    assert abs(a[2]) > abs(a[0])  # the two large faces (normals −z, −y) weigh more
    g = vertex_normals(P, F, "angle")[0]
    np.testing.assert_allclose(g, u, atol=1e-12)  # all corner angles are 90°


def test_analytic_sphere_needs_tessellation_for_gouraud(mi):
    from localshade.errors import InputError
    scene = {"type": "scene", "sensor": ortho_sensor(mi, 16), "ball": {"type": "sphere", "bsdf": diffuse()},
             "sun": {"type": "directional", "direction": [0, 0, -1], "irradiance": {"type": "rgb", "value": 1.0}}}
    with pytest.raises(InputError, match="tessellate"):
        render(mi, scene, sets=["shading=gouraud"])
    f = render(mi, scene, sets=["shading=gouraud", "tessellate=24"])
    assert f.rgb.max() > 0.1


def test_unlit_is_albedo(mi):
    scene = {"type": "scene", "sensor": ortho_sensor(mi, 16), "ball": {"type": "sphere", "bsdf": diffuse()},
             "sun": {"type": "directional", "direction": [0, 0, -1], "irradiance": {"type": "rgb", "value": 1.0}}}
    f = render(mi, scene, sets=["shading=unlit"])
    m = covered(f)
    np.testing.assert_allclose(f.rgb[m], np.broadcast_to(RHO, f.rgb[m].shape), rtol=1e-6)


def test_plugin_from_properties_matches_reference(mi):
    """``<integrator type="local_phong">`` with string properties, rendered by plain mi.render."""
    T = mi.ScalarTransform4f
    scene = mi.load_dict({"type": "scene", "sensor": persp_sensor(mi, 24),
                          "ball": {"type": "sphere", "bsdf": phong_bsdf((0.4, 0.4, 0.4), (0.3, 0.3, 0.3), 30)},
                          "floor": {"type": "rectangle", "to_world": T().translate([0, 0, -1]) @ T().scale(3),
                                    "bsdf": diffuse()},
                          "bulb": {"type": "point", "position": [1, 2, 4], "intensity": {"type": "rgb", "value": 30.0}}})
    local = mi.load_dict({"type": "local_phong", "model": "physical", "shadows": "true"})
    assert local.model.shadows is True and local.model.normalisation == "energy"
    ref = np.array(mi.render(scene, integrator=mi.load_dict({"type": "direct"}), spp=1))[..., :3]
    loc = np.array(mi.render(scene, integrator=local, spp=1))[..., :3]
    assert np.abs(ref - loc).max() <= 1e-5 * max(1.0, float(ref.max()))
    textbook = mi.load_dict({"type": "local_phong", "model": "textbook", "attenuation": "1,0,0"})
    assert textbook.model.attenuation == (1.0, 0.0, 0.0) and textbook.model.normalisation == "none"
    from localshade.errors import InputError
    with pytest.raises(Exception, match="shadow"):
        mi.load_dict({"type": "local_phong", "shadow": "true"})
    with pytest.raises(InputError):
        from localshade.local.config import apply_overrides, PHYSICAL
        apply_overrides(PHYSICAL, {"shading": "gooraud"})
