"""Run the benchmark for one :class:`~benchmarks.modes.BenchConfig`; build the JSON and the table.

:func:`run` returns the document written to ``reports/bench/latest.json``::

    {"schema": "localshade-bench/1", "mode": "quick", "created": "...", "seconds": 95.2,
     "machine": {...}, "scene": {...},
     "ratios": {"local_over_visibility_floor": {"value", "target", "op", "pass", "unit",
                                                "warm", "cold", ...}, ...},
     "checks": {"no_recompile_on_light_sweep": {...}},
     "scaling": {...} | {"skipped": "..."}, "notes": [...]}
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import localshade

SCHEMA = "localshade-bench/1"
RATIO_KEYS = ("local_over_visibility_floor", "drjit_speedup_over_numpy", "direct_over_local_equal_spp",
              "direct_over_local_converged", "peak_rss_mib_1080p",
              # issue #12 (benchmarks/scale.py)
              "end_to_end_over_floor", "mi_render_over_floor", "reference_256_over_4_lights",
              "cli_over_mitsuba_executable", "rss_1m_tris_over_mitsuba", "cold_compile_256_over_4_lights",
              "dask_2_over_1_workers")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run(cfg, repo: Path, *, scaling_png: Path | None = None) -> dict:
    localshade.init()
    from localshade.scene.loading import load_scene

    from . import measure
    from .scene import build_scene
    from .timing import KernelCache, load_average, machine_info

    t_start = time.perf_counter()
    cache = KernelCache()
    machine = machine_info(repo)
    r = cfg.resolution
    _log(f"localshade bench ({cfg.mode}): building the scene ({cfg.triangles:,} triangles, {r}x{r}) ...")
    bench = build_scene(triangles=cfg.triangles, lights=cfg.lights, resolution=(r, r), spp=1)
    loaded = load_scene(bench.scene, spp=1)
    ratios: dict[str, dict] = {}
    steps = [
        ("local_over_visibility_floor", lambda: {"local_over_visibility_floor": measure.visibility_floor(cfg, cache, loaded)}),
        ("drjit_speedup_over_numpy", lambda: {"drjit_speedup_over_numpy": measure.numpy_speedup(cfg, cache, loaded)}),
        ("direct_over_local_*", lambda: measure.direct_vs_local(cfg, cache, loaded, bench)),
    ]
    if cfg.rss:
        steps.append(("peak_rss_mib_1080p", lambda: {"peak_rss_mib_1080p": measure.peak_rss(cfg)}))
    from . import scale
    info: dict = {}
    steps += [
        ("end_to_end / mi.render over floor", lambda: scale.floor_ratios(ratios["local_over_visibility_floor"])),
        ("reference_256_over_4_lights", lambda: {"reference_256_over_4_lights": scale.reference_lights(cfg, cache)}),
        ("cli_over_mitsuba_executable", lambda: {"cli_over_mitsuba_executable": scale.whole_process(cfg)}),
        ("exr writers", lambda: info.update(exr_writers=scale.exr_writers(cfg, loaded)) or {}),
        ("cold_compile_256_over_4_lights", lambda: {"cold_compile_256_over_4_lights": scale.light_compile(cfg, cache)}),
    ]
    if cfg.big and cfg.rss:
        steps.append(("rss_1m_tris_over_mitsuba", lambda: {"rss_1m_tris_over_mitsuba": scale.big_mesh(cfg, cache)}))
    if cfg.dask:
        steps.append(("dask_2_over_1_workers", lambda: {"dask_2_over_1_workers": scale.dask_workers(cfg)}))
    for name, fn in steps:
        t0 = time.perf_counter()
        ratios.update(fn())
        _log(f"  {name}: {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    checks = {"no_recompile_on_light_sweep": measure.sweep_recompiles(cfg, loaded),
              "render_local_overhead_multipass": measure.multipass_overhead(cfg, loaded), **info}
    _log(f"  light sweep, multi-pass overhead: {time.perf_counter() - t0:.1f} s")
    scaling: dict = {"skipped": "full run only (make bench)"}
    if cfg.scaling:
        from . import scaling as sc
        scaling = sc.run_all(cfg, cache, repo)
        if scaling_png is not None:
            sc.plot(scaling, scaling_png, f"{machine['cpu_model']}, {machine['cores_usable']} cores, {machine['variant']}")
            scaling["plot"] = str(scaling_png.relative_to(repo)) if scaling_png.is_relative_to(repo) else str(scaling_png)
    machine["load_average_end"] = load_average()
    notes = [
        "Ratios are medians of interleaved runs in one process; warm = in-memory kernel cache, "
        f"cold = {'compiled from scratch (private DRJIT_CACHE_DIR emptied)' if cache.private else 'loaded from the on-disk kernel cache'}.",
        "Targets of direct_over_local_* (>= 1 and >= 10) are proposed by the benchmark, not fixed by the issue.",
        "This machine may be shared: see machine.load_average_start/_end; ratios are robust to it, absolute times less so.",
    ]
    doc = {"schema": SCHEMA, "mode": cfg.mode, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "seconds": round(time.perf_counter() - t_start, 1), "machine": machine, "scene": bench.describe(),
           "ratios": ratios, "checks": checks, "scaling": scaling, "notes": notes,
           "reproduce": f".venv/bin/python benchmarks/run.py --{cfg.mode}"}
    return sanitize(doc)


def sanitize(x):
    """JSON-safe: non-finite floats become None (and never pass), tuples become lists."""
    if isinstance(x, dict):
        return {str(k): sanitize(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [sanitize(v) for v in x]
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        try:
            return sanitize(x.item())
        except (TypeError, ValueError):
            return str(x)
    return x


def _fmt(v, unit=""):
    if v is None:
        return "-"
    if isinstance(v, float):
        if unit == "MiB":
            return f"{v:.0f}"
        return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


def format_table(doc: dict) -> str:
    m = doc["machine"]
    lines = [f"localshade benchmark ({doc['mode']}) — {m['cpu_model']} ({' '.join(m.get('cpu_features', [])[-3:])}), {m['cores_usable']} cores, "
             f"{m['variant']}, Mitsuba {m['versions']['mitsuba']}, Dr.Jit {m['versions']['drjit']}",
             f"scene: {doc['scene']['triangles']:,} triangles + ground, {doc['scene']['lights']} point lights, "
             f"{doc['scene']['resolution']}, 1 spp; load average {m.get('load_average_start')} → "
             f"{m.get('load_average_end')}", ""]
    head = f"{'ratio':<30} {'warm':>8} {'cold':>8} {'target':>9}  {'pass':<5} detail"
    lines += [head, "-" * len(head)]
    for key in RATIO_KEYS:
        e = doc["ratios"].get(key)
        if e is None:
            continue
        cold = e.get("cold", {}).get("ratio") if isinstance(e.get("cold"), dict) else None
        target = f"{e['op']} {_fmt(e['target'])}" if e.get("target") is not None else "-"
        if "value" not in e:                     # skipped (e.g. dask not installed)
            lines.append(f"{key:<30} {'-':>8} {'':>8} {'':>9}  {'-':<5} {e.get('skipped', '')}")
            continue
        ok = {True: "PASS", False: "FAIL", None: "-"}[e.get("pass")]
        lines.append(f"{key:<30} {_fmt(e['value'], e.get('unit', '')):>8} {_fmt(cold):>8} {target:>9}  {ok:<5} "
                     f"{_detail(key, e)}")
    sweep = doc.get("checks", {}).get("no_recompile_on_light_sweep")
    if sweep:
        lines.append(f"{'light sweep recompiles':<30} {sweep['compiled_after_first']:>8} {'':>8} {'== 0':>9}  "
                     f"{'PASS' if sweep['pass'] else 'FAIL':<5} {len(sweep['renders'])} renders, lights changed between them")
    mp = doc.get("checks", {}).get("render_local_overhead_multipass")
    if mp:
        lines.append(f"{'render_local overhead':<30} {_fmt(mp['overhead_ratio']):>8} {'':>8} {'(info)':>9}  {'':<5} "
                     f"{mp['spp']} spp = {mp['passes']} passes: {mp['render_local_ms']:.0f} ms vs "
                     f"{mp['passes_x_one_pass_ms']:.0f} ms of rendering")
    ex = doc.get("checks", {}).get("exr_writers")
    if ex:
        lines.append(f"{'exr writer speed-up':<30} {_fmt(ex['speedup_over_current']):>8} {'':>8} {'(info)':>9}  {'':<5} "
                     f"winner {ex['winner']} {ex['ms'][ex['winner']]['median_ms']:.0f} ms vs current "
                     f"{ex['ms'][ex.get('current', 'openexr_zip_1thread').split()[0]]['median_ms']:.0f} ms "
                     f"({ex['channels']} channels)")
    lines.append("")
    lines.append(f"{doc['seconds']:.0f} s; JSON: reports/bench/latest.json; reproduce: {doc['reproduce']}")
    return "\n".join(lines)


def _detail(key: str, e: dict) -> str:
    w = e.get("warm", {})
    if key == "local_over_visibility_floor":
        e2e = e.get("end_to_end", {})
        via = e.get("via_mi_render", {})
        return (f"local {w['local']['median_ms']:.1f} ms vs floor {w['floor']['median_ms']:.1f} ms; via "
                f"mi.render {_fmt(via.get('ratio'))}x; render_local {e2e.get('render_local_ms', 0):.0f} ms")
    if key == "drjit_speedup_over_numpy":
        return (f"numpy {w['numpy']['median_ms']:.1f} ms vs drjit {w['drjit']['median_ms']:.2f} ms; "
                f"max|Δ|/peak {e['agreement']['max_diff_over_peak']:.1e}")
    if key == "direct_over_local_equal_spp":
        return f"direct {w['direct']['median_ms']:.1f} ms vs local {w['local']['median_ms']:.1f} ms"
    if key == "direct_over_local_converged":
        ex = " (extrapolated)" if e["search"]["direct"]["extrapolated"] else ""
        exl = " (extrapolated)" if e["search"]["local"]["extrapolated"] else ""
        return (f"direct {e['spp_direct']} spp{ex} {e['direct_s']:.2f} s vs local {e['spp_local']} spp{exl} "
                f"{e['local_s']:.3f} s")
    if key == "end_to_end_over_floor":
        return f"render_local {e.get('render_local_ms') or 0:.0f} ms vs floor into a Frame {e.get('render_frame_floor_ms') or 0:.0f} ms"
    if key == "mi_render_over_floor":
        return f"local via mi.render {(e.get('local') or {}).get('median_ms', 0):.1f} ms (warm)"
    if key == "reference_256_over_4_lights":
        c = e["cold"]["ms"]
        pl = ", ".join(f"{k}: {v:.2f} s" for k, v in e.get("per_light_cold_s", {}).items())
        return (f"{e['mode']}: " + " vs ".join(f"{k} lights {v:.0f} ms" for k, v in sorted(c.items(), key=lambda kv: -int(kv[0])))
                + f" cold; warm {_fmt(e['warm']['ratio'])}x; per_light {pl}"
                + (f"; over per_light 4 {_fmt(e['over_per_light_4_cold'])}x" if "over_per_light_4_cold" in e else ""))
    if key == "cli_over_mitsuba_executable":
        return (f"localshade {e['localshade']['median_ms']:.0f} ms vs mitsuba {e['mitsuba']['median_ms']:.0f} ms, "
                f"{e['channels']['localshade']}/{e['channels']['mitsuba']} channels")
    if key == "rss_1m_tris_over_mitsuba":
        k = e["children"]
        tv = "; ".join(f"{r} {_fmt(t['ratio'])}x floor" for r, t in e.get("time_vs_floor", {}).items())
        op = e.get("output_planes", {})
        return (f"{k['local']['vmhwm_mib']:.0f} vs {k['mitsuba_aov_tensor_23']['vmhwm_mib']:.0f} MiB ({e.get('channels')} "
                f"channels each; aov into a Frame {k['mitsuba_aov_23']['vmhwm_mib']:.0f} MiB: "
                f"{_fmt(e.get('over_mitsuba_via_render_frame'))}x); depth-only aov {k['mitsuba_aov']['vmhwm_mib']:.0f} MiB: "
                f"{_fmt(e.get('over_depth_only'))}x, local - depth-only {op.get('local_minus_depth_only_mib', 0):.0f} "
                f"MiB vs planes {op.get('mib', 0):.0f} MiB; {e['triangles']:,} tris; {tv}")
    if key == "cold_compile_256_over_4_lights":
        c = e["compile_ms"]
        ll = e.get("light_loop")
        extra = (f"; light_loop stage {_fmt(ll['value'])}x (unrolled stage {_fmt(ll['unrolled_compile_ratio'])}x)"
                 if isinstance(ll, dict) and "value" in ll else "")
        return ("compile " + " vs ".join(f"{k} lights {v:.0f} ms" for k, v in sorted(c.items(), key=lambda kv: -int(kv[0])))
                + f" ({e.get('path', '')[:10]}){extra}")
    if key == "dask_2_over_1_workers":
        s = e["seconds"]
        return f"2 workers {s['2']:.1f} s vs 1 worker {s['1']:.1f} s ({e['cells']} cells)"
    if key == "peak_rss_mib_1080p":
        c = e.get("child", {})
        return f"{c.get('channels')} channels, render_local {c.get('seconds', 0):.1f} s"
    return ""
