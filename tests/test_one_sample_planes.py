"""The 1-spp planar path of render_local: coverage ``A``, ``Z``, the finiteness and empty-layer
checks made in the render kernel (localshade.local.primary.one_sample_planes,
localshade.local.render._render_planar) against the NumPy path through Mitsuba's film, bit for
bit; and the cached opaque kernel inputs (localshade.local.constants)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import ortho_sensor, persp_sensor

ROOT = Path(__file__).resolve().parents[1]


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


def _scene(mi, *, sensor, sky=False, crop=False, glass=False, lamp=(1.0, -1.0, 3.0)):
    T = mi.ScalarTransform4f
    sensor = dict(sensor, film=dict(sensor["film"], height=24))
    if crop:
        sensor["film"].update(crop_offset_x=5, crop_offset_y=7, crop_width=20, crop_height=12)
    s = {"type": "scene", "sensor": sensor,
         "floor": {"type": "rectangle", "to_world": T().scale(1.0),
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.6, 0.5, 0.4]}}},
         "ball": {"type": "sphere", "to_world": T().translate([0, 0, 0.5]).scale(0.5),
                  "bsdf": {"type": "dielectric"} if glass else
                  {"type": "plastic", "diffuse_reflectance": {"type": "rgb", "value": [0.2, 0.6, 0.3]}}},
         "lamp": {"type": "point", "position": list(lamp), "intensity": {"type": "rgb", "value": [20, 18, 16]}}}
    if sky:
        s["sky"] = {"type": "constant", "radiance": {"type": "rgb", "value": [0.1, 0.2, 0.3]}}
    return s


def _numpy_path(loaded, model, *, seed, per_light, unsupported):
    """What render_local made before its 1-spp planes moved into the kernel: the film tensor
    into a Frame, then A and Z (and the empty-layer drops) in NumPy."""
    from localshade.local.primary import world_to_camera
    from localshade.local.render import EMPTY_LAYERS, _compositing_layers, make_local_integrator, render_frame
    integ = make_local_integrator(model, per_light=per_light, unsupported=unsupported)
    integ.bypass_film = False
    integ.render_channels = None                      # render_frame: the film-tensor path
    integ.prepare(loaded.scene, loaded.sensor, loaded)   # (the per-light names need the lights)
    names = ["R", "G", "B", "A"] + integ.aov_names()
    frame = render_frame(loaded, integ, seed=seed, channel_names=names, drop_if_zero=EMPTY_LAYERS)
    assert "depth.Z" in frame.channels and "Z" not in frame.channels
    frame.attributes["layers_sum"] = "R,G,B = ambient + diffuse + specular + emission"   # as render_local
    _compositing_layers(frame, loaded, seed=seed, per_light=per_light, cryptomatte=False,
                        cam=world_to_camera(loaded.sensor))
    return frame


CASES = {"perspective, sky, crop": dict(sky=True, crop=True),
         "orthographic, sky": dict(sky=True, ortho=True),
         "perspective": dict(),
         "glass masked, per light": dict(glass=True, per_light=True)}


@pytest.mark.parametrize("case", list(CASES))
def test_kernel_planes_equal_the_numpy_path_bit_for_bit(mi, case):
    from localshade.local import config
    from localshade.local.render import render_local
    from localshade.scene.loading import load_scene
    kw = dict(CASES[case])
    ortho, per_light = kw.pop("ortho", False), kw.pop("per_light", False)
    sensor = (ortho_sensor(mi, 32, origin=(0, -3, 3), up=(0, 0, 1), scale=1.5) if ortho
              else persp_sensor(mi, 32, origin=(0, -3, 3), up=(0, 0, 1)))
    sensor["sampler"] = {"type": "independent", "sample_count": 1}
    unsupported = "mask" if kw.get("glass") else "error"
    loaded = load_scene(_scene(mi, sensor=sensor, **kw), spp=1)
    fast = render_local(None, config.PHYSICAL, loaded=loaded, seed=3, per_light=per_light, unsupported=unsupported)
    old = _numpy_path(loaded, config.PHYSICAL, seed=3, per_light=per_light, unsupported=unsupported)
    print(case, list(fast.channels))
    assert list(fast.channels) == list(old.channels)
    assert ("emission.R" in fast.channels) == kw.get("sky", False)   # the sky is seen: kept
    assert ("mask.Y" in fast.channels) == kw.get("glass", False)     # the masked glass ball: kept
    for c in ("worldToCamera", "worldToNDC", "layers_sum", "alpha", "depth"):
        assert fast.attributes[c] == old.attributes[c], c
    a, z = fast.channels["A"], fast.channels["Z"]
    print(f"coverage {a.mean():.3f}, Z range {z[a > 0].min():.3f} .. {z[a > 0].max():.3f}")
    assert 0 < a.mean() < 1 and set(np.unique(a)) == {0.0, 1.0}
    assert np.all(z[a == 0] == np.float32(1e10))
    for name, arr in fast.channels.items():
        assert np.array_equal(_bits(arr), _bits(old.channels[name])), (case, name)


def test_camera_z_uses_float32_products_in_numpys_order(mi):
    """Z = ((P.X·r0 + P.Y·r1) + P.Z·r2) + r3 in float32, no FMA: an independent NumPy evaluation
    of the P the render wrote, against the kernel's Z (an FMA would differ in many pixels)."""
    from localshade.local import config
    from localshade.local.primary import world_to_camera
    from localshade.local.render import render_local
    sensor = persp_sensor(mi, 48, origin=(0.3, -3.1, 2.7), up=(0, 0, 1))
    sensor["sampler"] = {"type": "independent", "sample_count": 1}
    scene = _scene(mi, sensor=sensor)
    frame = render_local(scene, config.PHYSICAL, spp=1)
    from localshade.scene.loading import load_scene
    row = world_to_camera(load_scene(scene, spp=1).sensor)[2].astype(np.float32)
    p = [frame.channels[f"P.{c}"] for c in "XYZ"]
    hit = frame.channels["A"] > 0
    z = ((p[0] * row[0] + p[1] * row[1]) + p[2] * row[2]) + row[3]
    fma = (np.float64(p[0]) * row[0] + np.float64(p[1] * row[1])).astype(np.float32)   # fused first step
    print(f"{hit.sum()} hit pixels; fused first step differs in {(fma != p[0] * row[0] + p[1] * row[1]).sum()}")
    assert hit.sum() > 500
    assert np.array_equal(_bits(frame.channels["Z"][hit]), _bits(z[hit]))


def test_overflow_is_refused_by_the_in_kernel_check_as_by_check_finite(mi):
    """The in-kernel bit refuses an overflowing render with check_finite's own message (it runs
    check_finite to name the layers), computed here from the raw channels."""
    from localshade.errors import InputError
    from localshade.io.frame import Frame
    from localshade.local import config
    from localshade.local.render import check_finite, make_local_integrator, render_local
    from localshade.scene.loading import load_scene
    sensor = persp_sensor(mi, 16, origin=(0, -3, 3), up=(0, 0, 1))
    sensor["sampler"] = {"type": "independent", "sample_count": 1}
    model = config.apply_overrides(config.TEXTBOOK, {"attenuation": "1e-50,0,0", "attenuation_clamp": "false"})
    loaded = load_scene(_scene(mi, sensor=sensor), spp=1)
    with pytest.raises(InputError, match="non-finite") as exc:
        render_local(None, model, loaded=loaded)
    integ = make_local_integrator(model)
    integ.prepare(loaded.scene, loaded.sensor, loaded)
    raw = integ.render_channels(loaded.scene, loaded.sensor, seed=0, spp=1)
    names = ["R", "G", "B", "A"] + integ.aov_names()
    frame = Frame({n: np.array(c).reshape(24, 16) for n, c in zip(names, raw)})
    with pytest.raises(InputError) as direct:
        check_finite(frame, loaded.label)
    print(exc.value)
    assert str(exc.value) == str(direct.value)
    assert (~np.isfinite(frame.channels["R"])).sum() > 10


def test_a_repeated_render_makes_no_new_opaque_inputs(mi):
    """The light and camera values of a render are made once (no Memset per render), yet lights
    of equal values stay distinct kernel inputs: making them differ later compiles nothing."""
    import drjit as dr

    from localshade.local import config
    from localshade.local.render import render_local
    from localshade.scene.loading import load_scene
    sensor = persp_sensor(mi, 16, origin=(0, -3, 3), up=(0, 0, 1))
    sensor["sampler"] = {"type": "independent", "sample_count": 1}
    twin = {"type": "point", "position": [1.0, -1.0, 3.0], "intensity": {"type": "rgb", "value": [20, 18, 16]}}

    def history(loaded):
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
            dr.kernel_history_clear()
            render_local(None, config.PHYSICAL, loaded=loaded)
            return dr.kernel_history()

    def compiled(hist):
        return sum(1 for k in hist if str(k.get("type", "")).endswith("JIT") and not k.get("cache_hit")
                   and not k.get("cache_disk") and (k.get("operation_count") or 0) > 200)

    same = load_scene(dict(_scene(mi, sensor=sensor), twin=twin), spp=1)   # two lights of equal values
    history(same)
    again = history(same)
    memsets = [k for k in again if str(k.get("type", "")).endswith("Memset") and k.get("size") == 1]
    moved = load_scene(dict(_scene(mi, sensor=sensor, lamp=(1.5, -0.5, 3.5)), twin=twin), spp=1)
    after = history(moved)
    print(f"repeat: {len(memsets)} size-1 memsets, {compiled(again)} compiled; moved lamp: {compiled(after)} compiled")
    assert compiled(again) == 0 and compiled(after) == 0
    assert len(memsets) <= 4           # was one per light parameter (~14 here); the rest is the scene's


def test_opaque_cache_keys_by_bits_and_never_hands_one_array_out_twice_per_kernel(mi):
    import drjit as dr

    from localshade.local import constants
    constants.new_kernel()
    a, b = constants.opaque(mi.Float, 0.0), constants.opaque(mi.Float, -0.0)
    c = constants.opaque(mi.Float, 0.0)
    print(a, b, c)
    assert np.signbit(np.array(b)[0]) and not np.signbit(np.array(a)[0])
    assert a.index != c.index                     # equal values, one kernel: two inputs
    constants.new_kernel()
    d = constants.opaque(mi.Float, 0.0)
    assert d.index in (a.index, c.index)          # the next kernel reuses the array
    d += 1.0                                       # in place on the returned object only
    assert np.array(constants.opaque(mi.Float, 0.0))[0] == 0.0
    dr.sync_thread()
