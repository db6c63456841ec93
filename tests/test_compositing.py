"""EXR layers for compositors (docs/exr-layers.md): coverage, Z, unit N, camera matrices,
Cryptomatte against the specification's own images, what OpenImageIO reads, error by object."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from localshade.io import cryptomatte as C

DATA = Path(__file__).parent / "data" / "cryptomatte"
SAMPLES = {"multichannel.exr": ("crypto_asset", "crypto_material", "crypto_object"),
           "sidecar_manifest.exr": ("crypto_asset",),
           "special_chars.exr": ("special_chars",)}


# ---- Hash and conversion: the specification's worked examples -----------------------------------
def test_murmurhash3_and_conversion_match_the_specification_examples():
    # Cryptomatte spec 1.2.0, "Example code and conversions"
    for name, unsigned, converted in (("torus", 4053562365, -1.54943624832e+30),
                                      ("равнина", 2518896926, -1.31926312124e-25)):
        h = C.murmurhash3_32(name)
        f = C.uint32_to_float32(h)
        print(name, h, unsigned, f, converted)
        assert h == unsigned
        assert math.isclose(f, converted, rel_tol=1e-11)


def test_uint32_to_float32_never_gives_nan_inf_or_denormals():
    for h in (0, 1, 0x007FFFFF, 0x7F800000, 0x7FFFFFFF, 0xFF800001, 0x80000000, 0xFFFFFFFF):
        f = np.float32(C.uint32_to_float32(h))
        print(hex(h), f)
        assert np.isfinite(f) and (f == 0 or abs(f) >= np.finfo(np.float32).tiny) and f != 0
    assert C.float32_bits(C.uint32_to_float32(0x3F800000)) == 0x3F800000   # normal values untouched


# ---- Decoder against the specification's sample images -------------------------------------------
def _sample(name):
    from localshade.io.exr import read_exr
    return read_exr(DATA / name)


@pytest.mark.parametrize("fname", sorted(SAMPLES))
def test_decoder_reads_the_specification_sample_images(fname):
    frame = _sample(fname)
    types = C.find_types(frame.channels, frame.attributes, exr_path=DATA / fname)
    assert sorted(types) == sorted(SAMPLES[fname])
    for name, t in types.items():
        # the key is the first 7 hex digits of the type name's hash (the spec's suggestion)
        assert t.key == C.type_key(name), (name, t.key, C.type_key(name))
        assert len(t.ranks) == 6                                      # 3 layers, 6 ranks
        # every manifest entry is the hash of its own name: our MurmurHash3 + conversion agree
        wrong = {n: (h, C.manifest_hex(n)) for n, h in t.manifest.items() if C.manifest_hex(n) != h}
        print(fname, name, len(t.manifest), "manifest entries; wrong:", wrong)
        assert t.manifest and not wrong
        mattes = C.decode(frame, name, exr_path=DATA / fname)
        unknown = [n for n in mattes if n not in t.manifest]
        total = sum(mattes.values())
        print("  ids in pixels", len(mattes), "unknown", unknown, "coverage sum max", total.max())
        assert mattes and not unknown
        assert total.max() <= 1 + 1e-5 and total.min() >= 0
        # ranking filter: coverage never increases with rank
        covs = np.stack([frame.channels[c] for _, c in t.ranks])
        assert np.all(covs[:-1] + 1e-6 >= covs[1:])


def test_decoder_special_characters_and_sidecar_manifest():
    frame = _sample("special_chars.exr")
    mattes = C.decode(frame, "special_chars")
    want = {'name containing a "quote"  ', "name_containing/slash", "равнина", "name, with, comma"}
    print(sorted(mattes), {n: float(m.sum()) for n, m in mattes.items()})
    assert set(mattes) == want and all(m.sum() > 1 for m in mattes.values())
    side = _sample("sidecar_manifest.exr")
    t = C.find_types(side.channels, side.attributes, exr_path=DATA / "sidecar_manifest.exr")["crypto_asset"]
    assert t.manifest == json.loads((DATA / "sidecar_manifest.crypto_asset.json").read_text())
    # without the file's folder the ids still decode, named by their hex bits
    anon = C.decode(side, "crypto_asset")
    assert anon and all(len(n) == 8 for n in anon)


# ---- Local renders -------------------------------------------------------------------------------
def _scene(mi, *, size=(24, 16), spp=4, sampler="independent", env=False, ortho=False, jitter=True):
    T = mi.ScalarTransform4f
    smp = {"type": sampler, "sample_count": spp}
    if sampler == "stratified":
        smp["jitter"] = jitter
    film = {"type": "hdrfilm", "width": size[0], "height": size[1], "rfilter": {"type": "box"}}
    if ortho:
        sensor = {"type": "orthographic", "film": film, "sampler": smp,
                  "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]) @ T().scale([1.2, 1.2, 1])}
    else:
        sensor = {"type": "perspective", "fov": 40, "film": film, "sampler": smp,
                  "to_world": T().look_at(origin=[1, 2, 5], target=[0, 0, 0], up=[0, 1, 0])}
    d = {"type": "scene", "sensor": sensor,
         "red": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.7, 0.2, 0.2]}},
         "ball": {"type": "sphere", "radius": 0.5, "bsdf": {"type": "ref", "id": "red"}},
         "ball2": {"type": "sphere", "center": [0.9, 0.3, -0.5], "radius": 0.4, "bsdf": {"type": "ref", "id": "red"}},
         "floor": {"type": "rectangle", "to_world": T().translate([0, -0.8, 0]) @ T().rotate([1, 0, 0], -90) @ T().scale(2)},
         "bulb": {"type": "point", "position": [2, 3, 2], "intensity": 10},
         "sun": {"type": "directional", "direction": [0, -1, -1], "irradiance": 0.5}}
    if ortho:
        del d["ball2"], d["floor"]
    if env:
        d["sky"] = {"type": "constant", "radiance": 0.2}
    return d


def _render(mi, scene, **kw):
    from localshade.local.config import preset
    from localshade.local.render import render_local
    return render_local(scene, preset("physical"), **kw)


def test_primary_samples_are_the_renders_own(mi):
    """The id pass reproduces the render's rays: its mean ray length equals the integrator's
    film-averaged depth to float rounding, for the seed used, and not for another seed."""
    from localshade.local import primary
    from localshade.local.config import preset
    from localshade.local.render import PASS_SEED_STRIDE, pass_schedule, render_frame, make_local_integrator
    from localshade.local.scene_import import import_scene
    from localshade.scene.loading import load_scene
    for sampler in ("independent", "stratified", "multijitter"):
        loaded = load_scene(_scene(mi, sampler=sampler))
        model = preset("physical")
        integ = make_local_integrator(model)
        integ.desc = import_scene(loaded, model)
        integ._build_tables()
        integ._prepared_for = loaded.scene
        raw = render_frame(loaded, integ, seed=3, channel_names=["R", "G", "B", "A"] + integ.aov_names())
        sched = pass_schedule(loaded.resolution, loaded.spp)
        same = primary.primary_samples(loaded, seed=3, schedule=sched, seed_stride=PASS_SEED_STRIDE)
        other = primary.primary_samples(loaded, seed=4, schedule=sched, seed_stride=PASS_SEED_STRIDE)
        d = raw.channels["depth.Z"]
        e_same = np.abs(same.t_sum / same.spp - d).max()
        e_other = np.abs(other.t_sum / other.spp - d).max()
        print(sampler, "max |mean t - depth.Z|: same seed", e_same, "other seed", e_other)
        assert e_same < 1e-5 * d.max() and e_other > 1e-2
        # no environment: the film's alpha is the hit fraction, sample for sample
        assert np.array_equal(same.coverage, raw.channels["A"])
        # the raw film normal is not unit length at silhouettes (what this module fixes)
        n = np.linalg.norm(raw.layer("N"), axis=-1)
        print("  raw |N| on covered pixels: min", n[same.hits > 0].min())
        assert n[same.hits > 0].min() < 0.9
        with pytest.raises(RuntimeError, match="does not reproduce"):
            primary.check_registered(other, d)


def test_one_sample_shortcut_equals_the_traced_pass(mi):
    """At 1 spp (no Cryptomatte) render_local reads coverage and Z off the film instead of
    tracing again: the same hits, and Z within float rounding of the traced camera z."""
    from localshade.local import primary
    from localshade.local.render import PASS_SEED_STRIDE
    from localshade.scene.loading import load_scene
    loaded = load_scene(_scene(mi, spp=1, env=True))
    f = _render(mi, None, loaded=loaded, seed=9)
    ps = primary.primary_samples(loaded, seed=9, schedule=[1], seed_stride=PASS_SEED_STRIDE, ids=False)
    hit = ps.hits > 0
    print("hits", int(hit.sum()), "max |Z - traced z|", np.abs(f.channels["Z"][hit] - ps.z_near[hit]).max())
    assert np.array_equal(f.channels["A"], ps.coverage)
    assert np.abs(f.channels["Z"][hit] - ps.z_near[hit]).max() <= 1e-5 * ps.z_near[hit].max()


def test_normal_is_unit_length_and_alpha_is_coverage_over_a_visible_sky(mi):
    f = _render(mi, _scene(mi, env=True), seed=1)
    a = f.channels["A"]
    covered = a > 0
    n = np.linalg.norm(f.layer("N").astype(np.float64), axis=-1)
    partial = (a > 0) & (a < 1)
    print("partial pixels", int(partial.sum()), "|N| on covered: min", n[covered].min(), "max", n[covered].max())
    assert partial.sum() > 10
    assert np.abs(n[covered] - 1).max() <= 1e-6
    assert np.all(n[~covered] == 0)
    sky = a == 0
    print("sky pixels", int(sky.sum()), "beauty there", f.rgb[sky].mean(axis=0))
    assert sky.sum() > 10 and np.allclose(f.rgb[sky], 0.2, rtol=1e-6)   # radiance kept, A = 0
    assert set(np.unique(a)) <= {0, 0.25, 0.5, 0.75, 1.0}
    assert "depth.Z" not in f.channels and "Z" in f.channels


def test_z_is_nearest_camera_space_depth_and_background_is_far(mi):
    from localshade.local.primary import BACKGROUND_DEPTH
    T = mi.ScalarTransform4f
    # a wall facing a perspective camera at distance 4: camera-space z = 4 everywhere on it,
    # while the ray length t = 4 / cos(angle) grows towards the corners
    scene = {"type": "scene",
             "sensor": {"type": "perspective", "fov": 60,
                        "to_world": T().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
                        "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}},
                        "sampler": {"type": "independent", "sample_count": 4}},
             "wall": {"type": "rectangle", "to_world": T().translate([0.8, 0, 0])},
             "bulb": {"type": "point", "position": [0, 0, 3], "intensity": 5}}
    f = _render(mi, scene)
    z, a = f.channels["Z"], f.channels["A"]
    hit = a > 0
    print("Z on the wall: min", z[hit].min(), "max", z[hit].max(), "background", np.unique(z[~hit]))
    assert hit.sum() > 20 and (~hit).sum() > 20
    assert np.abs(z[hit] - 4).max() < 1e-5
    assert np.all(z[~hit] == np.float32(BACKGROUND_DEPTH))
    # P is the mean of the hitting samples: on the wall's plane even in partly covered pixels
    assert np.abs(f.channels["P.Z"][hit]).max() < 1e-5


def test_nearest_depth_at_a_silhouette(mi):
    from localshade.local import primary
    from localshade.local.render import PASS_SEED_STRIDE, pass_schedule
    from localshade.scene.loading import load_scene
    loaded = load_scene(_scene(mi))
    f = _render(mi, None, loaded=loaded, seed=2)
    ps = primary.primary_samples(loaded, seed=2, schedule=pass_schedule(loaded.resolution, loaded.spp),
                                 seed_stride=PASS_SEED_STRIDE)
    # Z is the minimum over samples: never above the mean of the hitting samples' z
    cam = primary.world_to_camera(loaded.sensor)
    p = f.layer("P").astype(np.float64)
    z_of_mean_p = p @ cam[2, :3] + cam[2, 3]
    hit = f.channels["A"] > 0
    print("max (Z - z(mean P)) on covered pixels", (f.channels["Z"] - z_of_mean_p)[hit].max())
    assert np.all(f.channels["Z"][hit] <= z_of_mean_p[hit] + 1e-4)
    assert np.array_equal(f.channels["Z"][hit], ps.z_near[hit])


@pytest.mark.parametrize("ortho", [False, True])
def test_world_to_camera_and_ndc_put_each_sample_in_its_pixel(mi, ortho, tmp_path):
    """At 1 spp, P is the sample's hit point: worldToNDC (row vectors, divide by w) must map it
    into its own pixel, and worldToCamera's z must be Z (OpenEXR's standard attributes)."""
    from localshade.io.exr import read_exr, write_exr
    f = _render(mi, _scene(mi, size=(20, 12), spp=1, ortho=ortho), seed=5)
    write_exr(tmp_path / "m.exr", f)
    g = read_exr(tmp_path / "m.exr")
    cam = np.asarray(g.attributes["worldToCamera"], np.float64)
    ndc = np.asarray(g.attributes["worldToNDC"], np.float64)
    assert cam.shape == ndc.shape == (4, 4)
    hit = g.channels["A"] > 0
    p = np.concatenate([g.layer("P").astype(np.float64), np.ones(hit.shape + (1,))], axis=-1)[hit]
    q = p @ ndc
    u, v = q[:, 0] / q[:, 3], q[:, 1] / q[:, 3]
    rows, cols = np.nonzero(hit)
    w, h = g.size
    du, dv = u * w - cols, v * h - rows
    print("ortho" if ortho else "persp", "sample offsets in pixel: u", du.min(), du.max(), "v", dv.min(), dv.max())
    assert du.min() > -1e-3 and du.max() < 1 + 1e-3 and dv.min() > -1e-3 and dv.max() < 1 + 1e-3
    zc = (p @ cam)[:, 2]
    print("  max |z_cam - Z|", np.abs(zc - g.channels["Z"][hit]).max())
    assert np.abs(zc - g.channels["Z"][hit]).max() < 1e-4
    # +x of camera space is image-right: the rightmost hit column has the largest camera x
    xc = (p @ cam)[:, 0]
    assert xc[cols == cols.max()].mean() > xc[cols == cols.min()].mean()


def test_light_layers_add_up_to_the_beauty(mi):
    f = _render(mi, _scene(mi), per_light=True)
    lights = [l for l in f.layers() if l.startswith("light_")]
    total = f.layer("ambient") + sum(f.layer(l) for l in lights)
    if f.has_layer("emission"):
        total = total + f.layer("emission")
    err = np.abs(total - f.rgb).max()
    print(lights, "max |ambient + emission + sum light_* - beauty|", err, "beauty max", f.rgb.max())
    assert len(lights) == 2 and err <= 1e-6 * max(1.0, f.rgb.max())
    assert "sum of light_*" in f.attributes["layers_sum"]


# ---- Cryptomatte encoder, decoded -----------------------------------------------------------------
def test_cryptomatte_of_a_render_decodes_to_its_coverage(mi, tmp_path):
    from localshade.io.exr import read_exr, write_exr
    f = _render(mi, _scene(mi, env=True), cryptomatte=True, seed=7)
    write_exr(tmp_path / "c.exr", f)
    g = read_exr(tmp_path / "c.exr")
    types = C.find_types(g.channels, g.attributes)
    assert sorted(types) == ["CryptoMaterial", "CryptoObject"]
    obj = C.decode(g, "CryptoObject")
    mat = C.decode(g, "CryptoMaterial")
    print("objects", {n: float(m.sum()) for n, m in obj.items()}, "materials", sorted(mat))
    assert set(obj) == {"ball", "ball2", "floor"} and set(mat) == {"red", "floor.bsdf"}
    a = g.channels["A"]
    for mattes in (obj, mat):
        s = sum(mattes.values())
        print("  max |sum of coverage - A|", np.abs(s - a).max())
        assert np.abs(s - a).max() <= 1e-6                  # coverage sums to the hit fraction
    assert np.allclose(mat["red"], obj["ball"] + obj["ball2"], atol=1e-6)
    assert np.array_equal(mat["floor.bsdf"], obj["floor"])
    for t in types.values():
        assert set(t.manifest) and all(C.manifest_hex(n) == h for n, h in t.manifest.items())
        assert len(t.ranks) == 6 and t.key == C.type_key(t.name)
    # a compositor's matte is a fraction of the pixel: quarter steps at 4 spp
    assert set(np.unique(obj["ball"])) <= {0, 0.25, 0.5, 0.75, 1}


def test_cryptomatte_area_of_a_sphere_matches_pi_r2(mi):
    """Orthographic view of a sphere of radius 0.5 (2.4 × 2.4 scene units over 48² pixels):
    the summed matte × pixel area is the disk area π r² (closed form), to sampling error."""
    f = _render(mi, _scene(mi, size=(48, 48), spp=16, ortho=True), cryptomatte=True, seed=11)
    ball = C.matte(f, "ball")
    area = ball.sum() * (2.4 / 48) ** 2
    print("matte area", area, "pi r^2", math.pi * 0.25)
    assert abs(area / (math.pi * 0.25) - 1) < 0.01


def test_cryptomatte_ranks_by_coverage_and_drops_past_levels():
    # one pixel, four ids with weights 1, 3, 2, 2 of 8 samples; two levels kept
    ch, attrs = C.encode("T", ["a", "b", "c", "d"], [0, 0, 0, 0], [0, 1, 2, 3], [1, 3, 2, 2],
                         width=1, height=1, total_weight=8, levels=2)
    assert sorted(ch) == ["T00.A", "T00.B", "T00.G", "T00.R"]
    assert ch["T00.R"][0, 0] == np.float32(C.name_id("b")) and ch["T00.G"][0, 0] == 3 / 8
    assert ch["T00.B"][0, 0] == np.float32(C.name_id("c")) and ch["T00.A"][0, 0] == 2 / 8  # tie: lower index
    key = C.type_key("T")
    assert attrs[f"cryptomatte/{key}/hash"] == "MurmurHash3_32"
    assert json.loads(attrs[f"cryptomatte/{key}/manifest"])["a"] == C.manifest_hex("a")


# ---- What OpenImageIO reads ----------------------------------------------------------------------
def test_openimageio_takes_A_for_alpha_and_Z_for_depth(mi, tmp_path):
    oiio = pytest.importorskip("OpenImageIO")
    from localshade.io.exr import write_exr
    from localshade.measure.compare import write_error_exr
    from localshade.reference.direct import render_reference
    scene = _scene(mi, env=True)
    local = _render(mi, scene, per_light=True, cryptomatte=True)
    outputs = {"local": local, "reference": render_reference(scene)}
    for name, frame in outputs.items():
        write_exr(tmp_path / f"{name}.exr", frame)
    write_error_exr(tmp_path / "error.exr", np.zeros((16, 24), np.float32), excluded=np.zeros((16, 24)))
    for name in ("local", "reference", "error"):
        inp = oiio.ImageInput.open(str(tmp_path / f"{name}.exr"))
        spec = inp.spec()
        names = list(spec.channelnames)
        alpha = names[spec.alpha_channel] if spec.alpha_channel >= 0 else None
        depth = names[spec.z_channel] if spec.z_channel >= 0 else None
        print(name, "OIIO alpha:", alpha, "depth:", depth, "channels:", len(names))
        if name == "error":
            assert alpha is None and depth is None
            continue
        assert alpha == "A"
        assert depth == ("Z" if name == "local" else None)
        if name == "local":
            pixels = inp.read_image(format="float")           # H×W×C in OIIO's channel order
            assert np.array_equal(pixels[..., spec.z_channel], local.channels["Z"])
            assert np.array_equal(pixels[..., spec.alpha_channel], local.channels["A"])
            m = spec.getattribute("worldToCamera")
            assert spec.getattribute("worldToNDC") is not None
            assert np.allclose(np.reshape(m, (4, 4)), local.attributes["worldToCamera"])
            types = {p.name: str(p.type) for p in spec.extra_attribs}
            assert types["worldToCamera"] == types["worldToNDC"] == "matrix"   # M44f
        inp.close()


# ---- Error by object -----------------------------------------------------------------------------
def test_error_by_object_on_synthetic_mattes():
    from localshade.io.frame import Frame
    from localshade.measure.objects import error_by_object
    h, w = 4, 6
    ref = Frame({c: np.full((h, w), 1.0, np.float32) for c in "RGB"})
    tst = ref.copy()
    left = np.zeros((h, w), np.float32)
    left[:, :3] = 1.0
    right = 1.0 - left
    left[0, 3], right[0, 3] = 0.4, 0.4                          # a mixed pixel nobody dominates
    for c in "RGB":
        tst.channels[c][:, :3] += 0.5                            # error only on the left object
    out = error_by_object(ref, tst, {"left": left, "right": right})
    o = out["objects"]
    print(json.dumps(out, indent=1))
    assert o["left"]["pixels"] == 12 and o["right"]["pixels"] == 11 and out["unassigned_pixels"] == 1
    assert o["left"]["mae"] == pytest.approx(0.5) and o["right"]["mae"] == 0
    assert o["left"]["relmse"] == pytest.approx(0.25 / (1 + 1e-2))
    empty = error_by_object(ref, tst, {"none": np.zeros((h, w))})
    assert empty["objects"]["none"]["pixels"] == 0 and empty["objects"]["none"]["mae"] is None


def test_error_by_object_from_a_rendered_cryptomatte(mi):
    from localshade.local.config import apply_overrides, preset
    from localshade.local.render import render_local
    from localshade.measure.objects import error_by_object
    scene = _scene(mi)
    # the shadow departure: ball2 and the balls shadow the floor, nothing shadows a ball's lit side
    physical = render_local(scene, apply_overrides(preset("physical"), ["shadows=true"]), cryptomatte=True)
    textbook = render_local(scene, preset("physical"))
    out = error_by_object(physical, textbook, physical)
    o = out["objects"]
    print({n: (r["pixels"], r["relmse"], r["mae"]) for n, r in o.items()}, "unassigned", out["unassigned_pixels"])
    assert set(o) == {"ball", "ball2", "floor"} and all(r["pixels"] > 0 for r in o.values())
    assert o["floor"]["relmse"] > 1e-3
    assert sum(r["pixels"] for r in o.values()) + out["unassigned_pixels"] == int((physical.channels["A"] > 0).sum())
    # each object's MAE is the image metric restricted to its pixels
    from localshade.measure import metrics
    from localshade.io.cryptomatte import decode
    from localshade.measure.objects import object_pixels
    masks, _ = object_pixels(decode(physical))
    for n, m in masks.items():
        assert o[n]["mae"] == pytest.approx(float(metrics.compute("mae", physical.rgb, textbook.rgb, mask=m).value))


def test_cli_render_cryptomatte_flag(tmp_path, mi):
    from localshade.cli import main
    from localshade.io.exr import read_exr
    xml = tmp_path / "s.xml"
    xml.write_text("""<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,4" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="12"/><integer name="height" value="8"/></film>
  </sensor>
  <shape type="sphere" id="ball"><bsdf type="diffuse" id="chalk"/></shape>
  <emitter type="point"><point name="position" x="1" y="2" z="3"/><rgb name="intensity" value="5"/></emitter>
</scene>""")
    out = tmp_path / "o.exr"
    assert main(["render", str(xml), "-o", str(out), "--spp", "2", "--cryptomatte"]) == 0
    f = read_exr(out)
    assert "CryptoObject00.R" in f.channels and "CryptoMaterial02.A" in f.channels
    assert set(C.decode(f)) == {"ball"} and set(C.decode(f, "CryptoMaterial")) == {"chalk"}


def test_cryptomatte_utf8_names_round_trip_through_the_exr_header(tmp_path):
    from localshade.io.exr import read_exr, write_exr
    from localshade.io.frame import Frame
    ch, attrs = C.encode(C.OBJECT, ["равнина", 'a "quoted", name'], [0, 1], [0, 1], [2, 1],
                         width=2, height=1, total_weight=2)
    write_exr(tmp_path / "u.exr", Frame({"R": np.zeros((1, 2)), **ch}, attrs))
    g = read_exr(tmp_path / "u.exr")
    mattes = C.decode(g)
    print({n: m.tolist() for n, m in mattes.items()})
    assert mattes["равнина"].tolist() == [[1.0, 0.0]] and mattes['a "quoted", name'].tolist() == [[0.0, 0.5]]
    # the specification's own manifest value for this name (special_chars.exr)
    assert json.loads(g.attributes[f"cryptomatte/{C.type_key(C.OBJECT)}/manifest"])["равнина"] == "9623511e"


@pytest.mark.parametrize("sampler", ["independent", "stratified"])
def test_registration_holds_over_several_passes(mi, monkeypatch, sampler):
    """Long renders run as several passes (seed + i·stride): the id pass follows the render's
    schedule (the stratified sampler's included: its passes are split differently)."""
    import localshade.local.render as R
    from localshade.local.config import preset
    from localshade.scene.loading import load_scene
    monkeypatch.setattr(R, "SAMPLES_PER_PASS", 24 * 16 * 2)        # 2 spp per pass
    loaded = load_scene(_scene(mi, spp=8 if sampler == "independent" else 16, sampler=sampler))
    sched = R.pass_schedule(loaded.resolution, loaded.spp, sampler=loaded.sensor.sampler().class_name())
    f = R.render_local(None, preset("physical"), loaded=loaded, cryptomatte=True, seed=4)
    s = sum(C.decode(f).values())
    print("schedule", sched, "max |sum of coverage - A|", np.abs(s - f.channels["A"]).max(),
          "mismatch", f.attributes.get("primary_mismatch_pixels", 0))
    assert len(sched) > 1 and sum(sched) == loaded.spp
    assert "primary_mismatch_pixels" not in f.attributes
    n = loaded.spp
    assert np.abs(s - f.channels["A"]).max() <= 1e-6 and set(np.unique(f.channels["A"])) <= {k / n for k in range(n + 1)}


@pytest.mark.parametrize("sampler", ["independent", "stratified", "multijitter"])
def test_render_collects_the_traced_pass_bit_for_bit(mi, monkeypatch, sampler):
    """Above 1 spp (no Cryptomatte) the render kernel itself keeps each pixel's hit count,
    nearest camera z and summed ray length (``local_phong.collect_primary``) instead of a second
    pass tracing the camera samples again: over several passes, a crop window and a visible sky,
    the values equal that independent pass exactly, and so do A and Z of render_local."""
    import localshade.local.render as R
    from localshade.local import primary
    from localshade.local.config import preset
    from localshade.scene.loading import load_scene
    monkeypatch.setattr(R, "SAMPLES_PER_PASS", 24 * 16 * 4)        # 4 spp per pass
    d = _scene(mi, spp=16, sampler=sampler, env=True)
    d["sensor"]["film"].update({"crop_offset_x": 3, "crop_offset_y": 2, "crop_width": 17, "crop_height": 11})
    loaded = load_scene(d)
    sched = R.pass_schedule(loaded.resolution, loaded.spp, sampler=loaded.sensor.sampler().class_name())
    integ = R.make_local_integrator(preset("physical"))
    integ.prepare(loaded.scene, loaded.sensor, loaded)
    cam = primary.world_to_camera(loaded.sensor)
    w, h = loaded.resolution
    integ.collect_primary(w * h, cam[2])
    R.render_frame(loaded, integ, seed=5, channel_names=["R", "G", "B", "A"] + integ.aov_names())
    hits, z_near, t_sum = integ.take_primary()
    traced = primary.primary_samples(loaded, seed=5, schedule=sched, seed_stride=R.PASS_SEED_STRIDE, ids=False)
    print(sampler, "schedule", sched, "hits", int(hits.sum()), "of", w * h * loaded.spp,
          "max |t_sum - traced|", np.abs(t_sum.reshape(h, w) - traced.t_sum).max())
    assert len(sched) > 1 and 0 < hits.sum() < w * h * loaded.spp
    assert np.array_equal(hits.reshape(h, w), traced.hits)
    assert np.array_equal(z_near.reshape(h, w).view(np.uint32), traced.z_near.view(np.uint32))
    assert np.allclose(t_sum.reshape(h, w), traced.t_sum, rtol=1e-12, atol=0)    # float64 sums, any order
    assert integ.take_primary() is None                                          # collecting stopped
    f = R.render_local(None, preset("physical"), loaded=loaded, seed=5)
    assert np.array_equal(f.channels["A"], traced.coverage)
    z = np.where(traced.hits > 0, traced.z_near, np.float32(primary.BACKGROUND_DEPTH))
    assert np.array_equal(f.channels["Z"].view(np.uint32), z.view(np.uint32))
