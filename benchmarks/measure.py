"""The headline ratios, each measured side by side in this process (see :mod:`benchmarks.timing`).

==================================  ============================================================
``local_over_visibility_floor``     ``mi.render`` of the local integrator (Phong shading, the
                                    physical preset, every layer) over Mitsuba's ``aov``
                                    integrator with only ``depth`` — the cost of primary
                                    visibility — on the same scene, 1 spp.  Target ≤ 1.5.
``drjit_speedup_over_numpy``        the shading alone (:mod:`benchmarks.numpy_shading`): NumPy
                                    over Dr.Jit on the same hit arrays.  Target ≥ 10.
``direct_over_local_equal_spp``     Mitsuba ``direct`` (joint: one emitter sample and one BSDF
                                    sample per pixel sample, as Mitsuba renders) over the local
                                    render, both 1 spp.  Target ≥ 1 (proposed here).
``direct_over_local_converged``     each renderer at the spp it needs for relMSE ≤ 1e-4 against
                                    its own high-spp render (found by doubling), ``direct`` over
                                    local.  Target ≥ 10 (proposed here).
``peak_rss_mib_1080p``              peak resident memory of a 1920×1080 ``render_local`` with
                                    every layer (per-light too), in a subprocess.  Target ≤ 2048.
==================================  ============================================================

relMSE is :func:`localshade.measure.metrics.relmse`'s formula, ε = 1e-2:
:math:`\\frac{1}{3N}\\sum (t-r)^2/(r^2+ε)`.  Its expectation for an unbiased estimator at ``n``
spp against a reference at ``m`` spp is ``c·(1/n + 1/m)``; the search divides the reference's
share out (``relmse_corrected = relmse · (1/n) / (1/n + 1/m)``) and stops at the first doubling
whose corrected value meets the target.  Past ``conv_max_spp`` it extrapolates ``c/target`` to the
next power of two (``extrapolated: true``).  Times at the headline resolution are those of
:func:`localshade.local.render.render_frame`'s pass schedule: ``passes × time of one pass``.
"""
from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

import localshade

mi = localshade.init()
import drjit as dr  # noqa: E402

from localshade.local import config  # noqa: E402
from localshade.local.render import make_local_integrator, pass_schedule, render_frame, render_local  # noqa: E402
from localshade.scene.loading import load_scene  # noqa: E402

from . import numpy_shading as nps  # noqa: E402
from .modes import BenchConfig  # noqa: E402
from .scene import build_scene  # noqa: E402
from .timing import KernelCache, cold_interleaved, interleaved, kernel_stats, median  # noqa: E402

RELMSE_EPS = 1e-2
RUN_PY = Path(__file__).resolve().parent / "run.py"
MODEL = config.PHYSICAL


def entry(value: float, target: float | None, op: str, unit: str, **details) -> dict:
    """One ratio: value, target, comparison, pass/fail, plus whatever explains it."""
    ok = None
    if target is not None and math.isfinite(value):
        ok = bool(value <= target) if op == "<=" else bool(value >= target)
    elif target is not None:
        ok = False
    return {"value": float(value), "target": target, "op": op, "pass": ok, "unit": unit, **details}


def relmse(reference: np.ndarray, test: np.ndarray, eps: float = RELMSE_EPS) -> float:
    r = reference.astype(np.float64)
    return float(np.mean((test.astype(np.float64) - r) ** 2 / (r * r + eps)))


def local_integrator(loaded, model=MODEL, **kw):
    integ = make_local_integrator(model, label="bench", **kw)
    integ.prepare(loaded.scene, loaded.sensor, loaded)
    return integ


def renderer(loaded, integ, spp: int = 1, seed: int = 0):
    """A render to time: ``mi.render`` returns the image *unevaluated*; evaluate it here."""
    def render():
        img = mi.render(loaded.scene, sensor=loaded.sensor, integrator=integ, spp=spp, seed=seed)
        dr.eval(img)
        return img
    return render


def _ms(x: float) -> float:
    return round(1e3 * x, 3)


def _timing(times: list[float]) -> dict:
    return {"median_ms": _ms(median(times)), "min_ms": _ms(min(times)), "max_ms": _ms(max(times)), "n": len(times)}


# ---- 1. the local render over primary visibility ------------------------------------------------

def visibility_floor(cfg: BenchConfig, cache: KernelCache, loaded) -> dict:
    local = local_integrator(loaded)
    floor = mi.load_dict({"type": "aov", "aovs": "dd.y:depth"})

    def local_channels():      # the Dr.Jit side of render_local (render_frame → render_channels)
        return local.render_channels(loaded.scene, loaded.sensor, seed=0, spp=1)

    has_channels = hasattr(local, "render_channels")        # older trees: mi.render only
    fns = {"local": local_channels if has_channels else renderer(loaded, local), "floor": renderer(loaded, floor),
           "local_tensor": renderer(loaded, local)}
    cold = cold_interleaved(fns, cfg.cold_reps, cache)
    warm = interleaved(fns, cfg.warm_reps)
    _, local_kernels = kernel_stats(fns["local"])         # warm: must compile nothing
    ratio = median(warm["local"]) / median(warm["floor"])
    cold_ratio = cold["local"]["median_s"] / cold["floor"]["median_s"]
    # end to end: render_local (scene import, render, Frame) vs render_frame(aov) into a Frame
    floor_names = list(floor.aov_names())         # the aov integrator returns only its AOVs
    e2e = interleaved({"local": lambda: render_local(None, MODEL, loaded=loaded),
                       "floor": lambda: render_frame(loaded, floor, channel_names=floor_names)}, cfg.e2e_reps)
    return entry(ratio, 1.5, "<=", "ratio",
                 warm={"local": _timing(warm["local"]), "floor": _timing(warm["floor"]),
                       "per_round_ratios": [round(a / b, 3) for a, b in zip(warm["local"], warm["floor"])],
                       "local_kernels": local_kernels},
                 cold={"ratio": cold_ratio, "kind": cache.kind,
                       "local_ms": _ms(cold["local"]["median_s"]), "floor_ms": _ms(cold["floor"]["median_s"]),
                       "local_kernels": cold["local"]["kernels"], "floor_kernels": cold["floor"]["kernels"]},
                 via_mi_render={"ratio": median(warm["local_tensor"]) / median(warm["floor"]),
                                "cold_ratio": cold["local_tensor"]["median_s"] / cold["floor"]["median_s"],
                                "local": _timing(warm["local_tensor"]),
                                "what": "the same local render through mi.render, which must return Mitsuba's "
                                        "interleaved H×W×C tensor (27 channels scattered with a stride) instead "
                                        "of one array per channel"},
                 end_to_end={"ratio": median(e2e["local"]) / median(e2e["floor"]),
                             "render_local_ms": _ms(median(e2e["local"])),
                             "render_frame_floor_ms": _ms(median(e2e["floor"])),
                             "what": "render_local (scene import + render + Frame of every layer) over "
                                     "render_frame of the aov integrator into a Frame; scene loading excluded"},
                 channels={"local": 4 + len(local.aov_names()), "floor": len(floor_names)},
                 local_path="render_channels" if has_channels else "mi.render",
                 what="1 spp, evaluated on the device: the local render as render_local runs it "
                      "(local_phong.render_channels: physical preset, Phong shading, every layer, one array "
                      "per channel) / mi.render of the aov integrator with only depth (dd.y:depth)")


# ---- 2. Dr.Jit over NumPy, the shading alone --------------------------------------------------------

def numpy_speedup(cfg: BenchConfig, cache: KernelCache, loaded) -> dict:
    h, desc = nps.extract_hits(loaded, MODEL)
    d = nps.to_drjit(h)
    n = h["P.X"].shape[0]
    lit = float(np.mean(h["lit.Y"] > 0.5))
    # cold (compile) once, then interleaved warm rounds
    cache.make_cold()
    t_cold, cold_kernels = kernel_stats(lambda: nps.run_drjit(d, desc, MODEL))
    times = interleaved({"numpy": lambda: nps.shade_numpy(h, desc, MODEL),
                         "drjit": lambda: nps.run_drjit(d, desc, MODEL)}, cfg.numpy_reps)
    a = nps.as_numpy_rgb(nps.run_drjit(d, desc, MODEL))
    b = nps.shade_numpy(h, desc, MODEL)
    agreement = nps.check_agreement(a, b)
    # the Dr.Jit shading of the probe's data must be the render's own shading (same code)
    frame = render_local(None, MODEL, loaded=loaded)
    beauty = np.stack([frame.channels[c].reshape(-1) for c in "RGB"], axis=1)
    vs_render = float(np.max(np.abs(beauty.astype(np.float64) - a)))
    speedup = median(times["numpy"]) / median(times["drjit"])
    return entry(speedup, 10.0, ">=", "ratio",
                 warm={"numpy": _timing(times["numpy"]), "drjit": _timing(times["drjit"])},
                 cold={"drjit_ms": _ms(t_cold), "kind": cache.kind, "kernels": cold_kernels,
                       "ratio": median(times["numpy"]) / t_cold},
                 agreement=agreement, drjit_vs_render_beauty_max_abs=vs_render,
                 points=n, lit_fraction=round(lit, 4), lights=len(desc.lights),
                 what="ambient + 4 point lights (Lambert + energy-normalised Phong, N·L on the specular), "
                      "physical preset, over the same per-pixel P, N, V, Kd, Ks, n arrays; NumPy float32 "
                      "single-threaded, Dr.Jit LLVM on all threads; inputs resident before the clock starts")


# ---- 3. Mitsuba direct over the local render --------------------------------------------------------

def _rgb(frame) -> np.ndarray:
    return np.stack([frame.channels[c] for c in "RGB"], axis=-1)


def spp_to_converge(render_rgb, *, ref_spp: int, max_spp: int, target: float) -> dict:
    """Smallest power-of-two spp with (reference-noise-corrected) relMSE ≤ ``target``."""
    ref = render_rgb(ref_spp, 7_654_321)
    curve = []
    n = 1
    c = None
    while n <= max_spp:
        m = relmse(ref, render_rgb(n, 1))
        c = m / (1.0 / n + 1.0 / ref_spp)
        curve.append({"spp": n, "relmse": m, "relmse_corrected": c / n})
        if c / n <= target:
            return {"spp": n, "extrapolated": False, "c": c, "curve": curve}
        n *= 2
    need = max(1.0, c / target)
    return {"spp": int(2 ** math.ceil(math.log2(need))), "extrapolated": True, "c": c, "curve": curve}


def direct_vs_local(cfg: BenchConfig, cache: KernelCache, loaded, bench) -> dict:
    local = local_integrator(loaded)
    direct = mi.load_dict({"type": "direct"})
    fns = {"direct": renderer(loaded, direct), "local": renderer(loaded, local)}
    cold = cold_interleaved(fns, cfg.cold_reps, cache)
    warm = interleaved(fns, cfg.warm_reps)
    equal = entry(median(warm["direct"]) / median(warm["local"]), 1.0, ">=", "ratio",
                  warm={"direct": _timing(warm["direct"]), "local": _timing(warm["local"])},
                  cold={"ratio": cold["direct"]["median_s"] / cold["local"]["median_s"], "kind": cache.kind,
                        "direct_ms": _ms(cold["direct"]["median_s"]), "local_ms": _ms(cold["local"]["median_s"])},
                  spp=1, what="mi.render at 1 spp: direct (joint) / local_phong; target proposed here")

    # ---- spp each renderer needs for relMSE <= target (at conv_resolution) ----
    r = cfg.conv_resolution
    conv = load_scene(bench.scene, resolution=(r, r), spp=1, check_memory=False)
    conv_local = local_integrator(conv)
    names_local = ["R", "G", "B", "A"] + conv_local.aov_names()

    def local_rgb(spp, seed):
        return _rgb(render_frame(replace(conv, spp=spp), conv_local, seed=seed, channel_names=names_local))

    def direct_rgb(spp, seed):
        return _rgb(render_frame(replace(conv, spp=spp), direct, seed=seed, channel_names=["R", "G", "B", "A"]))

    kw = dict(ref_spp=cfg.conv_ref_spp, max_spp=cfg.conv_max_spp, target=cfg.conv_target)
    need_direct = spp_to_converge(direct_rgb, **kw)
    need_local = spp_to_converge(local_rgb, **kw)

    # ---- their times at the headline resolution: passes × one pass ----
    res = loaded.resolution
    sched_d, sched_l = pass_schedule(res, need_direct["spp"]), pass_schedule(res, need_local["spp"])
    times = interleaved({"direct": renderer(loaded, direct, spp=sched_d[0]),
                         "local": renderer(loaded, local, spp=sched_l[0])}, cfg.conv_time_reps)
    t_direct = len(sched_d) * median(times["direct"])
    t_local = len(sched_l) * median(times["local"])
    converged = entry(t_direct / t_local, 10.0, ">=", "ratio",
                      spp_direct=need_direct["spp"], spp_local=need_local["spp"],
                      direct_s=round(t_direct, 4), local_s=round(t_local, 4),
                      passes={"direct": [len(sched_d), sched_d[0]], "local": [len(sched_l), sched_l[0]]},
                      pass_ms={"direct": _timing(times["direct"]), "local": _timing(times["local"])},
                      search={"resolution": f"{r}x{r}", "reference_spp": cfg.conv_ref_spp,
                              "max_spp": cfg.conv_max_spp, "target_relmse": cfg.conv_target, "eps": RELMSE_EPS,
                              "direct": need_direct, "local": need_local},
                      direct_converged_over_local_1spp=t_direct / median(warm["local"]),
                      what="time to relMSE <= 1e-4 against each renderer's own high-spp render: direct "
                           "(joint) / local_phong, each at the spp it needs; target proposed here")
    return {"direct_over_local_equal_spp": equal, "direct_over_local_converged": converged}


# ---- 4. peak memory of a 1080p render with every layer ------------------------------------------

def rss_child(resolution: tuple[int, int], triangles: int, lights: int) -> dict:
    """Run in the child: build the scene, render_local with every layer, report VmHWM."""
    import time
    bench = build_scene(triangles=triangles, lights=lights, resolution=resolution, spp=1)
    t0 = time.perf_counter()
    frame = render_local(bench.scene, MODEL, spp=1, per_light=True)
    seconds = time.perf_counter() - t0
    hwm = None
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                hwm = int(line.split()[1]) / 1024.0
    except OSError:
        pass
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"vmhwm_mib": hwm, "ru_maxrss_mib": own, "channels": len(frame.channels),
            "layers": frame.layers(), "seconds": seconds, "resolution": list(resolution)}


def peak_rss(cfg: BenchConfig) -> dict:
    w, h = cfg.rss_resolution
    cmd = [sys.executable, str(RUN_PY), "--rss-child", f"{w}x{h}", "--triangles", str(cfg.triangles),
           "--lights", str(cfg.lights)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=dict(os.environ))
    if p.returncode != 0:
        raise RuntimeError(f"peak-RSS child failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    child = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("{")][-1])
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    value = child["vmhwm_mib"] if child["vmhwm_mib"] is not None else child["ru_maxrss_mib"]
    return entry(value, 2048.0, "<=", "MiB", child=child,
                 rusage_children_max_mib=after if after > before else None,
                 what=f"peak resident set (VmHWM) of a subprocess that builds the scene and runs "
                      f"render_local at {w}x{h}, 1 spp, per_light=True (every layer)")


# ---- 5. a light-parameter sweep must not recompile ------------------------------------------------

def sweep_recompiles(cfg: BenchConfig, loaded) -> dict:
    """Render the scene with ``sweep_values`` different light intensities and attenuations."""
    import copy
    from localshade.local.scene_import import import_scene
    integ = local_integrator(loaded)
    renders = []
    for i in range(cfg.sweep_values):
        desc = copy.copy(import_scene(loaded, MODEL))
        desc.lights = [replace(l, intensity=tuple(x * (1.0 + 0.1 * i) for x in l.intensity),
                               position=tuple(x + 0.01 * i for x in l.position)) for l in desc.lights]
        integ.desc = desc
        integ._prepared_for = loaded.scene
        t, k = kernel_stats(renderer(loaded, integ))
        renders.append({"ms": _ms(t), **k})
    later = renders[1:]
    return {"renders": renders, "compiled_after_first": sum(r["compiled"] for r in later),
            "pass": all(r["compiled"] == 0 for r in later),
            "what": "render the same scene with light intensities and positions changed between renders: "
                    "after the first, no kernel may be compiled (light parameters enter as dr.opaque)"}


# ---- 6. what render_local adds around the render, several passes -------------------------------

def multipass_overhead(cfg: BenchConfig, loaded) -> dict:
    """render_local at ``multipass_spp`` (several passes) over passes × one ``mi.render`` pass."""
    spp = cfg.multipass_spp
    many = replace(loaded, spp=spp)
    sched = pass_schedule(loaded.resolution, spp)
    local = local_integrator(loaded)
    t = interleaved({"render_local": lambda: render_local(None, MODEL, loaded=many),
                     "one_pass": renderer(loaded, local, spp=sched[0])}, cfg.multipass_reps)
    render_s = len(sched) * median(t["one_pass"])
    return {"spp": spp, "passes": len(sched), "render_local_ms": _ms(median(t["render_local"])),
            "passes_x_one_pass_ms": _ms(render_s), "overhead_ratio": median(t["render_local"]) / render_s,
            "what": "render_local end to end (scene import, passes accumulated, Frame of every layer) over "
                    "the render time of its passes alone"}
