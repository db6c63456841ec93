"""Scaling curves (``make bench`` only): how the local render's cost grows, next to the visibility floor.

=============  ===========================================================================
resolution     256² → 2048², 100k triangles, 4 lights: local and floor, warm ("local" is the
               render as render_local runs it, planar channels; "local_tensor" through mi.render)
lights         1 → 64 point lights (total intensity fixed), 1024²: local warm and cold
               (every light is unrolled into the one kernel, so compile time grows with them)
triangles      1k → 1M, 1024², 4 lights: local and floor, warm
shading        flat / Gouraud / Phong, 1024², 100k triangles: local warm and cold
check          ``localshade check`` on ``mitsuba_scenes/ci_suite.toml`` with a warm reference
               cache (run once to fill it, then timed), when both exist
=============  ===========================================================================

Plotted with matplotlib (Agg) into ``reports/bench/scaling.png``.
"""
from __future__ import annotations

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


def lights_curve(cfg: BenchConfig, cache: KernelCache) -> list[dict]:
    out = []
    r = cfg.resolution
    for k in cfg.scaling_lights:
        bench = build_scene(triangles=cfg.triangles, lights=k, resolution=(r, r))
        loaded = load_scene(bench.scene, spp=1)
        cold = _cold(loaded, cache)
        out.append({"lights": k, "local_cold": cold, **_pair(loaded, cfg.scaling_reps)})
    return out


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
    for name, fn in (("resolution", lambda: resolution_curve(cfg)), ("lights", lambda: lights_curve(cfg, cache)),
                     ("triangles", lambda: triangles_curve(cfg)), ("shading", lambda: shading_curve(cfg, cache))):
        t0 = time.perf_counter()
        out[name] = fn()
        print(f"  scaling: {name} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    out["check"] = check_wall_time(repo) if cfg.check else {"skipped": "not in this mode"}
    return out


def plot(scaling: dict, path: Path, machine: str) -> None:
    """Four panels (resolution, lights, triangles, shading) into ``path`` (PNG, atomically)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax = axes[0][0]
    rs = scaling["resolution"]
    ax.loglog([r["pixels"] for r in rs], [r["local"] for r in rs], "o-", label="local_phong (every layer)")
    ax.loglog([r["pixels"] for r in rs], [r["local_tensor"] for r in rs], "o:", label="local via mi.render (tensor)")
    ax.loglog([r["pixels"] for r in rs], [r["floor"] for r in rs], "s--", label="visibility floor (aov depth)")
    ax.set_xlabel("pixels (1 spp)")
    ax.set_ylabel("ms (warm, median)")
    ax.set_title("resolution")
    ax.legend()
    ax = axes[0][1]
    ls = scaling["lights"]
    ax.loglog([r["lights"] for r in ls], [r["local"] for r in ls], "o-", label="local warm")
    ax.loglog([r["lights"] for r in ls], [r["local_cold"] for r in ls], "^-", label="local cold (compile)")
    ax.loglog([r["lights"] for r in ls], [r["floor"] for r in ls], "s--", label="visibility floor")
    ax.set_xlabel("point lights")
    ax.set_ylabel("ms")
    ax.set_title("lights (unrolled into one kernel)")
    ax.legend()
    ax = axes[1][0]
    ts = scaling["triangles"]
    ax.semilogx([r["triangles"] for r in ts], [r["local"] for r in ts], "o-", label="local warm")
    ax.semilogx([r["triangles"] for r in ts], [r["floor"] for r in ts], "s--", label="visibility floor")
    ax.set_xlabel("triangles")
    ax.set_ylabel("ms")
    ax.set_title("triangles")
    ax.legend()
    ax = axes[1][1]
    ss = scaling["shading"]
    x = range(len(ss))
    ax.bar([i - 0.2 for i in x], [r["local"] for r in ss], width=0.4, label="local warm")
    ax.bar([i + 0.2 for i in x], [r["floor"] for r in ss], width=0.4, label="visibility floor")
    ax.set_xticks(list(x), [r["shading"] for r in ss])
    ax.set_ylabel("ms")
    ax.set_title("shading mode")
    ax.legend()
    fig.suptitle(f"localshade scaling — {machine}", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
