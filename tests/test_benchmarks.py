"""The benchmark harness at tiny sizes (schema, no timing assertions), and the renderer fast paths
the benchmark numbers asked for (bit-identical to Mitsuba's own film; no recompiles on light sweeps)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RATIO_KEYS = ("local_over_visibility_floor", "drjit_speedup_over_numpy", "direct_over_local_equal_spp",
              "direct_over_local_converged", "peak_rss_mib_1080p",
              "end_to_end_over_floor", "mi_render_over_floor", "reference_256_over_4_lights",
              "cli_over_mitsuba_executable", "cold_compile_256_over_4_lights")
RSS_KEYS = ("peak_rss_mib_1080p", "rss_1m_tris_over_mitsuba")      # child processes: off in-process


def _check_schema(doc):
    assert doc["schema"] == "localshade-bench/1"
    for key in ("cpu_model", "cores_logical", "variant", "versions"):
        assert key in doc["machine"], key
    assert set(RATIO_KEYS) <= set(doc["ratios"]), sorted(doc["ratios"])
    for key in RATIO_KEYS + tuple(k for k in RSS_KEYS if k in doc["ratios"] and k not in RATIO_KEYS):
        e = doc["ratios"][key]
        assert isinstance(e["value"], float) and math.isfinite(e["value"]) and e["value"] > 0, (key, e["value"])
        assert e["op"] in ("<=", ">=") and isinstance(e["target"], float), (key, e)
        assert isinstance(e["pass"], bool), (key, e["pass"])
    for key in ("local_over_visibility_floor", "direct_over_local_equal_spp"):
        assert math.isfinite(doc["ratios"][key]["cold"]["ratio"]), key
    assert doc["checks"]["no_recompile_on_light_sweep"]["pass"] in (True, False)
    json.dumps(doc, allow_nan=False)


def test_run_py_tiny_writes_json_and_table(tmp_path):
    out = tmp_path / "bench" / "latest.json"
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--tiny", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode in (0, 1), p.stderr[-3000:]           # 1 = a target failed (tiny sizes)
    doc = json.loads(out.read_text())
    _check_schema(doc)
    assert doc["mode"] == "tiny"
    assert doc["machine"]["kernel_cache"]["private"] is True  # cold = compiled, in a temp cache
    assert "local_over_visibility_floor" in p.stdout and "PASS" in p.stdout + "FAIL"
    assert "rss_1m_tris_over_mitsuba" in doc["ratios"]
    # the one-pass reference is what auto renders for the benchmark's delta lights
    assert doc["ratios"]["reference_256_over_4_lights"]["mode"] == "one_pass"
    e = doc["ratios"]["cli_over_mitsuba_executable"]
    assert e["channels"]["localshade"] == e["channels"]["mitsuba"], e["channels"]   # as many channels
    assert doc["checks"]["exr_writers"]["winner"] in doc["checks"]["exr_writers"]["ms"]
    assert "value" in doc["ratios"]["cold_compile_256_over_4_lights"]["light_loop"]
    _check_big_mesh(doc["ratios"]["rss_1m_tris_over_mitsuba"])
    assert not list(out.parent.glob(".latest.json.*")), "temporary file left behind"


def _check_big_mesh(e):
    """rss_1m_tris_over_mitsuba compares like with like: 23 float32 channels on both sides."""
    kids = e["children"]
    assert e["channels"] == 23 == kids["local"]["channels"] == kids["mitsuba_aov_23"]["channels"], e["channels"]
    assert kids["mitsuba_aov_tensor_23"]["channels"] == 23 and kids["mitsuba_aov"]["channels"] == 1
    assert kids["mitsuba_aov_23"]["dtypes"] == kids["mitsuba_aov_tensor_23"]["dtypes"] == ["float32"]
    print("same channels", e["value"], "via render_frame", e["over_mitsuba_via_render_frame"],
          "depth only", e["over_depth_only"])
    assert math.isclose(e["value"], kids["local"]["vmhwm_mib"] / kids["mitsuba_aov_tensor_23"]["vmhwm_mib"])
    assert math.isclose(e["over_mitsuba_via_render_frame"],
                        kids["local"]["vmhwm_mib"] / kids["mitsuba_aov_23"]["vmhwm_mib"])
    assert math.isclose(e["over_depth_only"], kids["local"]["vmhwm_mib"] / kids["mitsuba_aov"]["vmhwm_mib"])
    w, h = (int(x) for x in e["resolution"].split("x"))
    op = e["output_planes"]
    assert op["bytes"] == 23 * w * h * 4 and math.isclose(op["mib"], op["bytes"] / 2**20), op
    assert math.isclose(op["frame_planes_mib"], op["mib"]), op          # the Frame holds exactly these planes
    # the benchmark's model builds no local mesh tables; built, they are 2 x 3 float32 per vertex
    # (positions, normals) and 2 x 3 four-byte words per face (faces, face normals)
    t = e["mesh_tables"]
    assert t["copies_mesh_for_this_scene"] is False
    b = t["tables_if_built"]
    closed = (b["vertices"] * 24 + b["faces"] * 24) / 2**20
    print("mesh tables", b["mib"], "closed form", closed)
    assert math.isclose(b["mib"], closed) and b["faces"] >= e["triangles"]


def test_aov_list_makes_that_many_float32_channels(mi):
    """The aov integrator alone writes exactly the channels _aov_list asks for (no R,G,B,A)."""
    from benchmarks.scale import _aov_list
    from benchmarks.scene import build_scene
    b = build_scene(triangles=500, lights=1, resolution=(8, 6), spp=1)
    for n in (1, 19, 23):
        integ = mi.load_dict({"type": "aov", "aovs": _aov_list(n)})
        img = np.array(mi.render(mi.load_dict(b.scene), integrator=integ, spp=1))
        assert img.shape == (6, 8, n) and img.dtype == np.float32, (n, img.shape, img.dtype)
        assert len(integ.aov_names()) == n


def test_harness_functions_tiny(mi, tmp_path):
    from dataclasses import replace

    from benchmarks import harness
    from benchmarks.modes import TINY
    doc = harness.run(replace(TINY, rss=False), ROOT)
    assert "peak_rss_mib_1080p" not in doc["ratios"] and "rss_1m_tris_over_mitsuba" not in doc["ratios"]
    doc["ratios"]["peak_rss_mib_1080p"] = {"value": 1.0, "target": 2048.0, "op": "<=", "pass": True, "unit": "MiB"}
    _check_schema(doc)
    assert doc["machine"]["kernel_cache"]["private"] is False   # never deletes ~/.drjit from tests
    # the probe's data shaded by Dr.Jit is the render's own beauty, and NumPy agrees with it
    e = doc["ratios"]["drjit_speedup_over_numpy"]
    assert e["drjit_vs_render_beauty_max_abs"] <= 1e-6
    assert e["agreement"]["max_diff_over_peak"] <= 1e-4
    assert doc["checks"]["no_recompile_on_light_sweep"]["compiled_after_first"] == 0
    table = harness.format_table(doc)
    assert all(k in table for k in RATIO_KEYS)


def test_spp_search_doubles_then_extrapolates():
    from benchmarks.measure import spp_to_converge
    truth = np.full((32, 32, 3), 0.5)

    def render(spp, seed):   # unbiased, variance 0.04/spp per pixel: relMSE ≈ 0.04/(0.25+0.01)/spp
        r = np.random.default_rng(seed + spp)
        return truth + r.normal(0.0, 0.2 / math.sqrt(spp), truth.shape)

    found = spp_to_converge(render, ref_spp=1 << 16, max_spp=4096, target=1e-3)
    assert not found["extrapolated"] and found["spp"] in (128, 256)
    capped = spp_to_converge(render, ref_spp=1 << 16, max_spp=8, target=1e-3)
    assert capped["extrapolated"] and capped["spp"] in (128, 256)


def test_numpy_baseline_matches_drjit_on_random_points(mi):
    from benchmarks import numpy_shading as nps
    from localshade.local import config
    from localshade.local.description import Light, LocalScene
    rng = np.random.default_rng(1)
    n = 4096
    p = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    nrm = rng.normal(size=(n, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    h = {}
    for name, arr in (("P", p), ("N", nrm), ("V", v)):
        for c, axis in enumerate("XYZ"):
            h[f"{name}.{axis}"] = np.ascontiguousarray(arr[:, c], dtype=np.float32)
    for c, ch in enumerate("RGB"):
        h[f"kd.{ch}"] = rng.uniform(0, 0.8, n).astype(np.float32)
        h[f"ks.{ch}"] = rng.uniform(0, 0.2, n).astype(np.float32)
    h["n.Y"] = rng.uniform(1, 200, n).astype(np.float32)
    h["lit.Y"] = (rng.uniform(size=n) > 0.2).astype(np.float32)
    lights = [Light(id="a", kind="point", intensity=(5.0, 4.0, 3.0), position=(2.0, 3.0, 1.0)),
              Light(id="b", kind="point", intensity=(1.0, 1.0, 1.0), position=(-2.0, 1.0, 3.0), attenuation=(1.0, 0.1, 0.5))]
    desc = LocalScene(lights=lights, materials=[], shapes=[], mesh=None, ambient=(0.1, 0.2, 0.3))
    for model in (config.PHYSICAL, config.TEXTBOOK):
        a = nps.as_numpy_rgb(nps.run_drjit(nps.to_drjit(h), desc, model))
        b = nps.shade_numpy(h, desc, model)
        nps.check_agreement(a, b)


# ---- the renderer fast paths --------------------------------------------------------------------

def _bits(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32)).view(np.uint32)


def _scenes(shared_dir):
    from benchmarks.scene import build_scene
    bench = build_scene(triangles=3000, resolution=(40, 24))
    yield "bench", bench.scene, {}
    spot = shared_dir / "data_spot" / "docs" / "scenes" / "emitter_spot_no_texture.xml"
    if spot.is_file():   # spots, a constant environment (emission layer), a texture, shadows
        yield "spot", str(spot), {"shadows": "true", "two_sided": "true"}
    twosided = shared_dir / "blender_test1" / "test1.xml"
    if twosided.is_file():
        yield "twosided", str(twosided), {"shading": "phong"}


def test_film_bypass_is_bit_identical_to_mitsubas_film(mi):
    """bypass_film and render_channels give Mitsuba's own 1-spp film output, bit for bit."""
    import drjit as dr

    from localshade.local import config
    from localshade.local.render import make_local_integrator, render_frame, render_local
    from localshade.scene.loading import load_scene
    from conftest import SHARED_SCENES
    for name, scene, sets in _scenes(SHARED_SCENES):
        model = config.apply_overrides(config.PHYSICAL, sets)
        loaded = load_scene(scene, resolution=(40, 24), spp=1)
        for per_light in (False, True):
            via_film = make_local_integrator(model, per_light=per_light)
            via_film.bypass_film = False
            fast = make_local_integrator(model, per_light=per_light)
            assert fast.bypass_film
            ref = np.array(mi.render(loaded.scene, sensor=loaded.sensor, integrator=via_film, spp=1, seed=3))
            out = np.array(mi.render(loaded.scene, sensor=loaded.sensor, integrator=fast, spp=1, seed=3))
            assert ref.shape == out.shape
            assert np.array_equal(_bits(ref), _bits(out)), (name, per_light, np.abs(ref - out).max())
            planes = fast.render_channels(loaded.scene, loaded.sensor, seed=3, spp=1)
            assert len(planes) == ref.shape[2]
            for k, p in enumerate(planes):
                assert np.array_equal(_bits(np.array(p).reshape(ref.shape[:2])), _bits(ref[..., k])), (name, k)
        # the Frame of render_local (planar path) equals one made from Mitsuba's film tensor
        frame = render_local(None, model, loaded=loaded, seed=5)
        via_film = make_local_integrator(model)     # as render_local's (no per-light layers)
        via_film.bypass_film = False
        names = ["R", "G", "B", "A"] + via_film.aov_names()
        via_film.render_channels = None            # render_frame: take the film-tensor path
        from localshade.local.primary import world_to_camera
        from localshade.local.render import EMPTY_LAYERS, _compositing_layers
        old = render_frame(loaded, via_film, seed=5, channel_names=names, drop_if_zero=EMPTY_LAYERS)
        # render_local's post-processing (A, Z, unit N, P: docs/exr-layers.md), here in NumPy
        # (render_local makes A and Z in the render kernel and its checks there)
        assert "depth.Z" in old.channels and "Z" not in old.channels
        _compositing_layers(old, loaded, seed=5, per_light=False, cryptomatte=False,
                            cam=world_to_camera(loaded.sensor))
        assert list(frame.channels) == list(old.channels), name
        assert frame.attributes["worldToNDC"] == old.attributes["worldToNDC"]
        for ch, arr in frame.channels.items():
            assert np.array_equal(_bits(arr), _bits(old.channels[ch])), (name, ch)
        dr.sync_thread()


def test_spp_above_one_still_goes_through_the_film(mi):
    from localshade.local import config
    from localshade.local.render import make_local_integrator
    from localshade.scene.loading import load_scene
    from benchmarks.scene import build_scene
    bench = build_scene(triangles=2000, resolution=(24, 16))      # keeps its PLY folder alive
    loaded = load_scene(bench.scene, spp=4)
    integ = make_local_integrator(config.PHYSICAL)
    assert integ.render_channels(loaded.scene, loaded.sensor, seed=0, spp=4) is None
    assert not integ._film_bypass_applies(loaded.sensor, 4)
    assert integ._film_bypass_applies(loaded.sensor, 1)


def test_light_parameter_sweep_reuses_the_kernel(mi):
    """Light intensity, position and attenuation enter the kernel as opaque values."""
    import drjit as dr

    from localshade.local import config
    from localshade.local.render import render_local
    from benchmarks.scene import build_scene
    bench = build_scene(triangles=2000, resolution=(24, 16))
    model = config.apply_overrides(config.TEXTBOOK, {"attenuation": "1,0.1,0.02"})
    render_local(bench.scene, model, spp=1)
    compiled = 0
    for i in range(1, 3):
        scene = dict(bench.scene)
        scene["light0"] = {"type": "point", "position": [3.0 + i, 4.0, 2.0],
                           "intensity": {"type": "rgb", "value": [10.0 * i, 9.0, 8.0]}}
        m = config.apply_overrides(model, {"attenuation": f"1,0.1,{0.02 * (i + 1)}"})
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
            dr.kernel_history_clear()
            render_local(scene, m, spp=1)
            hist = dr.kernel_history()
        compiled += sum(1 for k in hist if str(k.get("type", "")).endswith("JIT")
                        and not k.get("cache_hit") and not k.get("cache_disk") and (k.get("operation_count") or 0) > 200)
    assert compiled == 0


def test_scaling_curves_and_plot_tiny(mi, tmp_path):
    from dataclasses import replace

    from benchmarks import scaling
    from benchmarks.modes import TINY
    from benchmarks.timing import KernelCache
    out = scaling.run_all(replace(TINY, check=False), KernelCache(), ROOT)
    for key, axis in (("resolution", "resolution"), ("lights", "lights"), ("triangles", "triangles"),
                      ("shading", "shading")):
        assert len(out[key]) >= 2 and all(axis in r and r["local"] > 0 and r["floor"] > 0 for r in out[key]), key
    # the light axis: both paths of light_loop=auto, cold and compile times, what was measured
    ls = out["lights"]
    assert [r["lights"] for r in ls] == list(TINY.scaling_lights)
    assert {r["path"] for r in ls} == {"unrolled", "loop"}, [r["path"] for r in ls]
    assert all(r["local_cold"] > 0 and 0 <= r["local_compile"] and r["resolution"] == TINY.scaling_lights_resolution
               for r in ls)
    assert [r["reps"] for r in ls] == [TINY.scaling_reps if k <= TINY.scaling_lights_heavy
                                       else TINY.scaling_lights_heavy_reps for k in TINY.scaling_lights]
    setup = out["lights_setup"]
    assert setup["counts"] == list(TINY.scaling_lights) and setup["cold_kind"] == "disk"   # tests never flush ~/.drjit
    # the reference against the light count: one-pass from 2 lights on, one layer per light
    rl = out["reference_lights"]
    assert [r["lights"] for r in rl] == list(TINY.scaling_lights)
    assert all(r["reference"] > 0 and r["reference_cold"] > 0 for r in rl)
    assert [r["mode"] for r in rl] == ["joint" if k == 1 else "one_pass" for k in TINY.scaling_lights]
    assert [r["light_layers"] for r in rl] == [0 if k == 1 else k for k in TINY.scaling_lights]
    assert "skipped" in out["check"]
    png = tmp_path / "scaling.png"
    scaling.plot(out, png, "test")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_benchmark_runs_write_only_ignored_files():
    """A benchmark run must not rewrite tracked files: its default outputs are git-ignored."""
    paths = ["reports/bench/latest.json", "reports/bench/runs/quick.json", "reports/bench/runs/scaling.png"]
    p = subprocess.run(["git", "check-ignore", *paths], cwd=ROOT, capture_output=True, text=True)
    if p.returncode == 128:
        import pytest
        pytest.skip("not a git checkout")
    assert sorted(p.stdout.split()) == sorted(paths), p.stdout


def test_scene_xml_renders_as_the_dict(mi, tmp_path):
    """The XML written for the mitsuba executable is the benchmark scene itself."""
    from benchmarks.scene import build_scene, write_xml
    b = build_scene(triangles=2_000, lights=3, resolution=(24, 24), spp=1)
    xml = write_xml(b, str(tmp_path))
    direct = mi.load_dict({"type": "direct"})
    a = np.array(mi.render(mi.load_dict(b.scene), integrator=direct, spp=1, seed=3))
    c = np.array(mi.render(mi.load_file(xml), integrator=direct, spp=1, seed=3))
    assert float(a.max()) > 0
    np.testing.assert_array_equal(a, c)
