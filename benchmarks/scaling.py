"""Scaling curves (``make bench`` only): how the local render's cost grows, next to the visibility floor.

=============  ===========================================================================
resolution     256² → 2048², 100k triangles, 4 lights: local and floor, warm ("local" is the
               render as render_local runs it, planar channels; "local_tensor" through mi.render)
lights         1 → 1024 point lights (total intensity fixed), 100k triangles, at
               ``scaling_lights_resolution`` (1024² in ``make bench``): local warm (render_channels,
               as render_local runs it), the floor, and cold (compiled from scratch) with its
               compile share (LLVM backend + codegen): ``light_loop = auto`` unrolls up to ``UNROLL_MAX_LIGHTS`` lights
               and loops symbolically above, so compile time stops growing with the light count.
               Counts above ``scaling_lights_heavy`` get ``scaling_lights_heavy_reps`` warm rounds
reference      the one-pass delta-light reference (``render_reference(None, loaded=...)``, auto
               mode, per-light layers on as by default) over the same light counts at
               ``scaling_ref_resolution`` (256²): cold (first render, compiled) and warm
triangles      1k → 1M, 1024², 4 lights: local and floor, warm
shading        flat / Gouraud / Phong, 1024², 100k triangles: local warm and cold
check          ``localshade check`` on ``mitsuba_scenes/ci_suite.toml`` with a warm reference
               cache (run once to fill it, then timed), when both exist
=============  ===========================================================================

Plotted with matplotlib (Agg) into ``reports/bench/scaling.png``.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import localshade

mi = localshade.init()

from localshade.local import config  # noqa: E402
from localshade.io.atomic import atomic_path  # noqa: E402
from localshade.scene.loading import load_scene  # noqa: E402

from .measure import local_integrator, renderer  # noqa: E402
from .modes import BenchConfig  # noqa: E402
from .scene import build_scene  # noqa: E402
from .timing import KernelCache, cold_interleaved, interleaved, median  # noqa: E402


def _local_fns(loaded, model):
    """The local render as render_local runs it (planar channels) and through mi.render."""
    local = local_integrator(loaded, model)
    fns = {"local_tensor": renderer(loaded, local)}
    if hasattr(local, "render_channels"):
        fns["local"] = lambda: local.render_channels(loaded.scene, loaded.sensor, seed=0, spp=1)
    else:
        fns["local"] = fns["local_tensor"]
    return fns


def _pair(loaded, reps, model=config.PHYSICAL, *, floor=True) -> dict:
    fns = _local_fns(loaded, model)
    if floor:
        fns["floor"] = renderer(loaded, mi.load_dict({"type": "aov", "aovs": "dd.y:depth"}))
    t = interleaved(fns, reps)
    out = {k: round(1e3 * median(v), 3) for k, v in t.items()}
    if floor:
        out["ratio"] = out["local"] / out["floor"]
    return out


def _cold(loaded, cache, model=config.PHYSICAL) -> float:
    c = cold_interleaved({"local": _local_fns(loaded, model)["local"]}, 1, cache)
    return round(1e3 * c["local"]["median_s"], 3)


def resolution_curve(cfg: BenchConfig) -> list[dict]:
    bench = build_scene(triangles=cfg.triangles, lights=cfg.lights, resolution=(256, 256))
    out = []
    for r in cfg.scaling_resolutions:
        loaded = load_scene(bench.scene, resolution=(r, r), spp=1)
        out.append({"resolution": r, "pixels": r * r, **_pair(loaded, cfg.scaling_reps)})
    return out


def _light_counts_reps(cfg: BenchConfig, k: int) -> int:
    return cfg.scaling_lights_heavy_reps if k > cfg.scaling_lights_heavy else cfg.scaling_reps


def lights_curve(cfg: BenchConfig, cache: KernelCache) -> list[dict]:
    """Local render vs light count (see the module notes): warm, floor, cold and its compile time (ms)."""
    from localshade.local.integrator import UNROLL_MAX_LIGHTS
    out = []
    r = cfg.scaling_lights_resolution
    floor_integ = mi.load_dict({"type": "aov", "aovs": "dd.y:depth"})
    for k in cfg.scaling_lights:
        bench = build_scene(triangles=cfg.triangles, lights=k, resolution=(r, r))
        loaded = load_scene(bench.scene, spp=1)
        t0 = time.perf_counter()
        local = local_integrator(loaded, config.PHYSICAL)
        prepare_ms = 1e3 * (time.perf_counter() - t0)
        path = "loop" if getattr(local, "_packed", None) is not None else "unrolled"
        fn = lambda i=local, l=loaded: i.render_channels(l.scene, l.sensor, seed=0, spp=1)  # noqa: E731
        cold = cold_interleaved({"local": fn}, 1, cache)["local"]
        reps = _light_counts_reps(cfg, k)
        t = interleaved({"local": fn, "floor": renderer(loaded, floor_integ)}, reps)
        ms = {n: round(1e3 * median(v), 3) for n, v in t.items()}
        kern = cold["kernels"]
        mpix = r * r / 1e6
        out.append({"lights": k, "path": path, "unrolled_up_to": UNROLL_MAX_LIGHTS, "resolution": r,
                    "reps": reps, **ms, "ratio": ms["local"] / ms["floor"],
                    "local_cold": round(1e3 * cold["median_s"], 3),
                    "local_compile": round((kern.get("backend_ms") or 0.0) + (kern.get("codegen_ms") or 0.0), 3),
                    "kernels_compiled": kern.get("compiled"), "largest_kernel_ops": kern.get("largest_kernel_ops"),
                    "prepare_ms": round(prepare_ms, 3),
                    "ms_per_light_per_mpix": round((ms["local"] - ms["floor"]) / k / mpix, 4)})
        local = loaded = bench = None
    return out


def reference_lights_curve(cfg: BenchConfig, cache: KernelCache) -> list[dict]:
    """The one-pass delta-light reference (auto mode, per-light layers) vs light count: cold, warm (ms)."""
    import json

    from localshade.reference.direct import render_reference
    from .timing import kernel_stats
    out = []
    r = cfg.scaling_ref_resolution
    for k in cfg.scaling_lights:
        bench = build_scene(triangles=cfg.triangles, lights=k, resolution=(r, r))
        loaded = load_scene(bench.scene, spp=1)
        fn = lambda l=loaded: render_reference(None, loaded=l)  # noqa: E731
        cache.make_cold()
        first = {}
        cold_s, kern = kernel_stats(lambda: first.update(frame=fn()))   # compiles; warms up the rest
        frame = first.pop("frame")
        mode = json.loads(frame.attributes["settings"])["mode"]
        layers = sum(1 for c in frame.channels if c.startswith("light_")) // 3
        frame = None
        reps = _light_counts_reps(cfg, k)
        t = interleaved({"reference": fn}, reps, warmup=0)["reference"]
        out.append({"lights": k, "mode": mode, "resolution": r, "reps": reps, "light_layers": layers,
                    "reference": round(1e3 * median(t), 3), "reference_cold": round(1e3 * cold_s, 3),
                    "reference_compile": round((kern.get("backend_ms") or 0.0) + (kern.get("codegen_ms") or 0.0), 3),
                    "kernels_compiled": kern.get("compiled")})
        loaded = bench = None
    return out


def lights_setup(cfg: BenchConfig, cache: KernelCache) -> dict:
    """What the two light axes measured (stored beside them in the JSON)."""
    return {"counts": list(cfg.scaling_lights), "triangles": cfg.triangles, "spp": 1, "cold_kind": cache.kind,
            "local_resolution": f"{cfg.scaling_lights_resolution}x{cfg.scaling_lights_resolution}",
            "reference_resolution": f"{cfg.scaling_ref_resolution}x{cfg.scaling_ref_resolution}",
            "warm_reps": cfg.scaling_reps, "warm_reps_above": {"lights": cfg.scaling_lights_heavy,
                                                               "reps": cfg.scaling_lights_heavy_reps},
            "what": "lights: local_phong (physical preset, light_loop=auto) render_channels as render_local runs "
                    "it, warm median ms; floor: aov depth; local_cold: one render compiled from scratch "
                    "(KernelCache.make_cold), local_compile: its LLVM backend + codegen ms (dr.kernel_history); "
                    "path: unrolled (<= unrolled_up_to lights) or the symbolic light loop; "
                    "ms_per_light_per_mpix = (local - floor) / lights / megapixels. reference_lights: "
                    "render_reference(None, loaded=...) in auto mode (the one-pass delta-light reference, "
                    "per-light layers on), reference_cold: the first render (compiled from scratch), reference: "
                    "warm median ms (auto renders one emitter with Mitsuba's direct integrator: mode 'joint')"}


def triangles_curve(cfg: BenchConfig) -> list[dict]:
    out = []
    r = cfg.resolution
    for n in cfg.scaling_triangles:
        bench = build_scene(triangles=n, lights=cfg.lights, resolution=(r, r))
        loaded = load_scene(bench.scene, spp=1)
        out.append({"triangles": bench.triangles, **_pair(loaded, cfg.scaling_reps)})
    return out


def shading_curve(cfg: BenchConfig, cache: KernelCache) -> list[dict]:
    r = cfg.resolution
    bench = build_scene(triangles=cfg.triangles, lights=cfg.lights, resolution=(r, r))
    loaded = load_scene(bench.scene, spp=1)
    out = []
    for mode in cfg.scaling_shading:
        model = config.apply_overrides(config.PHYSICAL, {"shading": mode})
        cold = _cold(loaded, cache, model)
        out.append({"shading": mode, "local_cold": cold, **_pair(loaded, cfg.scaling_reps, model)})
    return out


def check_wall_time(repo: Path) -> dict:
    """``localshade check`` on the default suite, reference cache warm (filled by a first run)."""
    suite = repo / "mitsuba_scenes" / "ci_suite.toml"
    exe = Path(sys.executable).with_name("localshade")
    has_check = (repo / "localshade" / "cli" / "check.py").is_file()
    if not (suite.is_file() and has_check):
        return {"skipped": f"needs {suite.relative_to(repo)} and the check command "
                           f"(present: suite={suite.is_file()}, check={has_check})"}
    cmd = [str(exe) if exe.is_file() else sys.executable, *([] if exe.is_file() else ["-m", "localshade"]),
           "check", str(suite), "--no-progress"]
    env = dict(os.environ)
    runs = []
    for label in ("fill reference cache", "warm"):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=repo, capture_output=True, text=True, timeout=3600, env=env)
        runs.append({"run": label, "seconds": round(time.perf_counter() - t0, 3), "exit": p.returncode,
                     "tail": (p.stdout + p.stderr).strip().splitlines()[-3:]})
    return {"command": " ".join(["localshade", "check", str(suite.relative_to(repo))]),
            "warm_seconds": runs[-1]["seconds"], "runs": runs,
            "note": "exit 1 means thresholds failed (a verdict); the wall time counts either way"}


def run_all(cfg: BenchConfig, cache: KernelCache, repo: Path) -> dict:
    out = {}
    out["lights_setup"] = lights_setup(cfg, cache)
    for name, fn in (("resolution", lambda: resolution_curve(cfg)), ("lights", lambda: lights_curve(cfg, cache)),
                     ("reference_lights", lambda: reference_lights_curve(cfg, cache)),
                     ("triangles", lambda: triangles_curve(cfg)), ("shading", lambda: shading_curve(cfg, cache))):
        t0 = time.perf_counter()
        out[name] = fn()
        print(f"  scaling: {name} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    out["check"] = check_wall_time(repo) if cfg.check else {"skipped": "not in this mode"}
    return out


def plot(scaling: dict, path: Path, machine: str) -> None:
    """Six panels into ``path`` (PNG, atomically): resolution, lights (warm), lights (cold and
    compile), triangles, shading, and the one-pass reference vs the light count."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(16, 8.5))
    ax = axes[0][0]
    rs = scaling["resolution"]
    ax.loglog([r["pixels"] for r in rs], [r["local"] for r in rs], "o-", label="local_phong (every layer)")
    ax.loglog([r["pixels"] for r in rs], [r["local_tensor"] for r in rs], "o:", label="local via mi.render (tensor)")
    ax.loglog([r["pixels"] for r in rs], [r["floor"] for r in rs], "s--", label="visibility floor (aov depth)")
    ax.set_xlabel("pixels (1 spp)")
    ax.set_ylabel("ms (warm, median)")
    ax.set_title("resolution (4 lights)")
    ax.legend(fontsize=8)

    ls = scaling["lights"]
    x = [r["lights"] for r in ls]
    res = f"{ls[0]['resolution']}²" if ls and "resolution" in ls[0] else ""
    tris = (scaling.get("lights_setup") or {}).get("triangles")
    tris = f", {tris:,} triangles" if tris else ""
    unroll = ls[0].get("unrolled_up_to") if ls else None
    ax = axes[0][1]
    ax.loglog(x, [r["local"] for r in ls], "o-", label="local warm")
    ax.loglog(x, [r["floor"] for r in ls], "s--", label="visibility floor (aov depth)")
    ax.set_xlabel("point lights")
    ax.set_ylabel("ms (warm, median)")
    ax.set_title(f"lights: render time ({res}{tris})")
    ax = axes[0][2]
    ax.loglog(x, [r["local_cold"] for r in ls], "^-", label="local cold (compile + first render)")
    if ls and "local_compile" in ls[0]:
        ax.loglog(x, [max(r["local_compile"], 1e-3) for r in ls], "v-", label="of which compile (LLVM backend + codegen)")
    ax.set_xlabel("point lights")
    ax.set_ylabel("ms")
    ax.set_title(f"lights: cold render and compile time ({res})")
    for a in (axes[0][1], axes[0][2]):
        if unroll:
            a.axvline(unroll, color="0.6", lw=0.8, ls=":")
            a.text(unroll, 0.02, f" ≤{unroll} unrolled | loop ", transform=a.get_xaxis_transform(),
                   ha="center", va="bottom", fontsize=7, color="0.35")
        a.legend(fontsize=8, loc="upper left")

    ax = axes[1][0]
    ts = scaling["triangles"]
    ax.semilogx([r["triangles"] for r in ts], [r["local"] for r in ts], "o-", label="local warm")
    ax.semilogx([r["triangles"] for r in ts], [r["floor"] for r in ts], "s--", label="visibility floor")
    ax.set_xlabel("triangles")
    ax.set_ylabel("ms (warm, median)")
    ax.set_title("triangles")
    ax.legend(fontsize=8)
    ax = axes[1][1]
    ss = scaling["shading"]
    xs = range(len(ss))
    ax.bar([i - 0.2 for i in xs], [r["local"] for r in ss], width=0.4, label="local warm")
    ax.bar([i + 0.2 for i in xs], [r["floor"] for r in ss], width=0.4, label="visibility floor")
    ax.set_xticks(list(xs), [r["shading"] for r in ss])
    ax.set_ylabel("ms (warm, median)")
    ax.set_title("shading mode")
    ax.legend(fontsize=8)
    ax = axes[1][2]
    rl = scaling.get("reference_lights") or []
    if rl:
        xr = [r["lights"] for r in rl]
        ax.loglog(xr, [r["reference"] for r in rl], "o-", label="reference warm")
        ax.loglog(xr, [r["reference_cold"] for r in rl], "^-", label="reference cold (compile + render)")
        ax.loglog(xr, [max(r["reference_compile"], 1e-3) for r in rl], "v-", label="of which compile")
        ax.set_title(f"reference: render_reference auto ({rl[0]['resolution']}², per-light layers;\n"
                     "one-pass delta-light loop from 2 lights, direct for 1)", fontsize=9)
        ax.legend(fontsize=8)
    else:
        ax.set_axis_off()
    ax.set_xlabel("point lights")
    ax.set_ylabel("ms")
    from matplotlib.ticker import FuncFormatter

    def major(v, _):
        if v >= 1e6:
            return f"{v / 1e6:g}M"
        return f"{v / 1e3:g}k" if v >= 1e4 else f"{v:g}"

    def minor(v, _):                        # 2× and 5× labels, only on log axes spanning little
        m = v / 10 ** math.floor(math.log10(v)) if v > 0 else 0
        return major(v, _) if round(m) in (2, 5) else ""
    for a in axes.ravel():
        a.grid(True, which="major", alpha=0.3)
        for axis, scale, lim in ((a.xaxis, a.get_xscale(), a.get_xlim()), (a.yaxis, a.get_yscale(), a.get_ylim())):
            if scale == "log":
                axis.set_major_formatter(FuncFormatter(major))
                few = lim[0] > 0 and math.log10(lim[1] / lim[0]) < 2.5
                axis.set_minor_formatter(FuncFormatter(minor if few else (lambda v, _: "")))
    for a in (axes[0][1], axes[0][2], axes[1][2]):
        if ls:
            a.set_xticks([r["lights"] for r in ls], [str(r["lights"]) for r in ls])
            a.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
    fig.suptitle(f"localshade scaling (1 spp) — {machine}", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
