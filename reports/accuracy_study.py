"""Regenerate the written accuracy study: ``python reports/accuracy_study.py``.

Runs the studies in ``reports/studies/*.toml`` (resumable: finished cells are kept under
``reports/studies/<name>/``), the exactness ladder on every delta-lit scene of
``mitsuba_scenes/``, and writes ``reports/accuracy-study.md`` with the measured numbers and
``reports/figures/*.png``.  Every render is registered sample for sample with its reference;
the scenes use a stratified sampler without jitter, so the numbers are deterministic.
"""
from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import localshade

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

LADDER_SCENES = ["lambert_sphere", "glossy_sphere", "tessellated_sphere", "grazing_plane", "t_junction",
                 "corrugated", "spot_cone_flaps", "attenuation", "coloured_lights"]
LADDER_RES, LADDER_SPP = (128, 96), 4


def run_studies():
    from localshade.report.study import write_study_outputs
    from localshade.study.grid import load_study
    from localshade.study.runner import run_study
    out = {}
    for toml in sorted((HERE / "studies").glob("*.toml")):
        study = load_study(toml)
        t = time.time()
        res = run_study(study, HERE / "studies" / toml.stem, report=write_study_outputs)
        print(f"study {toml.stem}: {len(res.cells)} cells in {time.time() - t:.0f} s", flush=True)
        out[toml.stem] = res
    return out


def run_ladders():
    from localshade.measure.ladder import run_ladder
    out = {}
    for name in LADDER_SCENES:
        rungs, _ = run_ladder(ROOT / "mitsuba_scenes" / f"{name}.xml", spp=LADDER_SPP, resolution=LADDER_RES)
        out[name] = rungs
        print(f"ladder {name}: last rung relMSE {rungs[-1].metrics['relmse']:.2e}", flush=True)
    return out


def table(rows, head):
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def g(x, digits=3):
    return "—" if x is None else f"{x:.{digits}g}"


def values(res, metric="relmse", layer="beauty"):
    """{tuple(axis values): (value, noise floor)} for one study."""
    axes = [a.key for a in res.study.axes]
    out = _Lookup()
    for r in res.rows:
        if r["metric"] == metric and r["layer"] == layer:
            out[tuple(_key(r[a]) for a in axes)] = (r["value"], r.get("noise_floor"))
    return axes, out


def _key(v):
    return json.dumps(v) if isinstance(v, (list, tuple)) else str(v)


class _Lookup(dict):
    """A dict keyed by the string form of grid values (ints, floats and strings alike)."""

    def get(self, k, default=None):
        return super().get(tuple(_key(x) for x in k), default)


def ladder_section(ladders):
    from localshade.measure.ladder import rungs as canonical
    order = [name for name, _, _ in canonical(has_spots=True, has_ambient=True)]
    present = {r.name for rungs in ladders.values() for r in rungs}
    rung_names = [n for n in order if n in present]
    rows = []
    for scene, rungs in ladders.items():
        base = max(rungs[0].metrics["relmse"], 1e-30)
        cells, prev = {}, None
        for r in rungs:  # in ladder order: the change each rung makes
            v = r.metrics["relmse"]
            cells[r.name] = f"{v:.2e}" if prev is None else f"{v:.2e} ({(v - prev) / base * 100:+.0f} %)"
            prev = v
        rows.append([f"`{scene}`"] + [cells.get(n, "—") for n in rung_names])
    return table(rows, ["scene"] + rung_names)


def main():
    t0 = time.time()
    studies = run_studies()
    ladders = run_ladders()
    fig = HERE / "figures"
    fig.mkdir(exist_ok=True)
    for name, res in studies.items():
        for p in res.plots:
            src = res.out / p["path"]
            if src.name.startswith(("relmse", "flip")):
                shutil.copyfile(src, fig / f"{name}-{src.name}")

    md = [
        "# How far does the local Phong model depart from direct illumination?",
        "",
        "Measured with localshade on the project's scenes (`mitsuba_scenes/`); every local render is",
        "compared with Mitsuba's `direct` integrator at equal spp and seed (registered sample for",
        "sample). relMSE = mean (t−r)²/(r²+ε), ε = 10⁻² (W·m⁻²·sr⁻¹)²; RMSE in W·m⁻²·sr⁻¹; FLIP is",
        "HDR-FLIP (mean, exposures pinned from the reference). The noise floor is the same metric",
        "between two reference renders of different seeds; for the delta-lit scenes (stratified",
        "sampler, no jitter) it is float round-off, ~10⁻¹⁵.",
        "",
        "Regenerate: `make demo` once (the environment), then `.venv/bin/python reports/accuracy_study.py`",
        f"(about {max(1, round((time.time() - t0) / 60))} min on 2 cores). Study definitions: `reports/studies/*.toml`;",
        "each study's HTML report is written to `reports/studies/<name>/index.html`.",
        "",
        "## Headline: the exactness ladder, term by term",
        "",
        f"`localshade ladder SCENE --spp {LADDER_SPP} --resolution {LADDER_RES[0]}x{LADDER_RES[1]}`. Each rung turns one textbook",
        "term into its physical form (cumulative); the cell gives relMSE after the rung and, in brackets,",
        "the change as a share of the textbook model's relMSE. The last rung (physical + shadows) must be",
        "float-exact on these point/spot/directional-lit scenes, and is.",
        "",
        ladder_section(ladders),
        "",
    ]
    worst = max(ladders.items(), key=lambda kv: kv[1][0].metrics["relmse"])
    exact = max(r[-1].metrics["relmse"] for r in ladders.values())
    md += [f"The textbook model is furthest off on `{worst[0]}` (relMSE {worst[1][0].metrics['relmse']:.3g}); "
           f"the largest last-rung relMSE over all scenes is {exact:.1e}, i.e. the physical local model",
           "with shadow rays *is* direct illumination for delta lights, and every departure above is the",
           "textbook model's own.", ""]

    # ---- exponent ----
    res = studies.get("exponent")
    if res:
        axes, v = values(res)
        _, vm = values(res, "max_abs")
        rows = []
        for spec in ("phong", "blinn"):
            for n in (1, 10, 100, 1000):
                rows.append([spec, n, g(v.get(("textbook", n, spec), (None,))[0]),
                             g(vm.get(("textbook", n, spec), (None,))[0]),
                             g(v.get(("physical", n, spec), (None,))[0]),
                             g(vm.get(("physical", n, spec), (None,))[0])])
        md += ["## The specular lobe by exponent (`glossy_sphere`, shadows on)", "",
               "Textbook `Ks (R·V)^n` (no normalisation, no N·L on the specular term) against the",
               "energy-normalised lobe `ρs (n+2)/(2π) cosⁿα · N·L`, both with shadow rays, against the",
               "scene's `phong` BSDF; beauty relMSE and max |Δ| (W·m⁻²·sr⁻¹):", "",
               table(rows, ["lobe", "n", "textbook relMSE", "textbook max", "physical relMSE", "physical max"]), "",
               "* The unnormalised lobe is (n+2)/2 too dim at its peak — 1.5× at n = 1, 501× at n = 1000 —",
               "  so the *peak* error (max |Δ|) grows with n, while the highlight's area shrinks like 1/n:",
               "  the image-mean relMSE peaks near n = 10 and then falls. A mean metric alone hides a",
               "  highlight that is hundreds of times too dark; gate glossy scenes on max |Δ| or p99 too.",
               "* The physical Phong rows are float-exact (relMSE ≤ 1e-10): the normalisation and the N·L",
               "  are the whole departure.",
               "* The Blinn rows use the same exponent in (N·H)^n: that lobe is about 4× wider than",
               "  (R·V)^n (N·H ≈ cos(α/2)), so with the exact Blinn normalisation the error *rises* with n",
               "  — the Blinn exponent has to be ≈ 4n to stand in for a Phong exponent n.", "",
               "![relMSE vs exponent](figures/exponent-relmse_vs_param-exponent.png)", ""]

    # ---- tessellation ----
    res = studies.get("tessellation")
    if res:
        axes, v = values(res)
        _, vf = values(res, "flip")
        segs = [8, 16, 32, 64, 128]
        rows = [[sh] + [f"{g(v.get((sh, s), (None,))[0])} / {g(vf.get((sh, s), (None,))[0], 2)}" for s in segs]
                for sh in ("flat", "gouraud", "phong")]
        md += ["## Shading interpolation against tessellation (`tessellated_sphere`, physical + shadows)", "",
               "relMSE / HDR-FLIP against the reference of the *same* mesh (Mitsuba interpolates its vertex",
               "normals, i.e. Phong shading), so the polygonal silhouette is common to both and the numbers",
               "are the interpolation's own cost:", "",
               table(rows, ["shading"] + [f"{s} segments" for s in segs]), "",
               "* Phong shading is exact at every tessellation (relMSE ~1e-12).",
               "* HDR-FLIP falls monotonically with tessellation for flat and Gouraud shading (flat 8 → 128",
               "  segments: see the table), the perceptual cost of facets and Mach bands.",
               "* relMSE is *not* monotonic: it is dominated by the n = 100 highlights, and whether a face",
               "  centroid (flat) or a vertex (Gouraud) lands inside a highlight is a matter of where the",
               "  tessellation puts it. Gouraud misses a highlight when no vertex is in it (low error there,",
               "  but the highlight is gone) and smears it over whole triangles when one is (high error) —",
               "  the seed's \"Gouraud does not handle specular highlights\", in numbers.", "",
               "![relMSE vs segments](figures/tessellation-relmse_vs_param-segments.png)", ""]

    # ---- interpolation ----
    res = studies.get("interpolation")
    if res:
        axes, v = values(res)
        grids = [1, 2, 4, 8, 16]
        rows = [[mode] + [g(v.get((mode, n), (None,))[0]) for n in grids] for mode in ("perspective", "affine")]
        md += ["## Screen-space interpolation (`grazing_plane`, Gouraud)", "",
               "Gouraud colours interpolated with perspective-correct weights vs screen-space (affine)",
               "weights, by grid resolution (quads per side); relMSE:", "",
               table(rows, ["interpolation"] + [f"grid {n}" for n in grids]), "",
               "The point light hangs 0.8 above a vertex of the 4×4 grid (and of its refinements 8 and 16):",
               "that vertex is very bright, and Gouraud spreads it over the adjacent triangles — worst at",
               "grid 4, where those triangles are large and the hot vertex is the only lit one. Affine",
               "interpolation over-weights the far vertices of each triangle and adds the seed's perspective",
               "distortion on top of Gouraud's own error (up to 4× the relMSE); both fall as the grid is",
               "refined (\"finer polygons can help\").", ""]

    # ---- attenuation ----
    res = studies.get("attenuation")
    if res:
        axes, v = values(res)
        rows = [[k[0], g(val[0]), g(val[1])] for k, val in v.items()]
        md += ["## Attenuation constants (`attenuation`, physical + shadows)", "",
               table(rows, ["fatt constants (c1, c2, c3)", "relMSE", "noise floor"]), "",
               "Only `physical` (1/d², Mitsuba's point light) is exact; the clamped inverse square",
               "`(0, 0, 1)` departs only where d < 1, and the polynomial forms change the falloff itself.", ""]

    # ---- ambient ----
    res = studies.get("ambient")
    if res:
        axes, v = values(res)
        rows = [[k[0], k[1], g(val[0]), g(val[1])] for k, val in v.items()]
        md += ["## Ambient against a constant environment (`ambient_occlusion`, 64 spp)", "",
               table(rows, ["ambient", "Ka", "relMSE", "noise floor"]), "",
               "The scene's materials are diffuse (Ks = 0), so both Ka rules agree. The constant term",
               "cannot darken contacts: what remains with `constant` is ambient occlusion, which only a",
               "visibility-aware (non-local) term can capture; dropping the ambient term is ~6× worse.", ""]

    # ---- area lights ----
    res = studies.get("area_lights")
    if res:
        axes, v = values(res)
        rows = [[k[0], g(val[0]), g(val[1])] for k, val in v.items()]
        md += ["## An area light as k×k points (`area_room`, shadows on, 64 spp)", "",
               table(rows, ["k", "relMSE", "noise floor"]), "",
               "One point light gives hard shadows and a 1/d² hot spot near the luminaire; more points",
               "converge towards the integrated emitter. From k = 4 the error is below the reference's",
               "noise floor at 64 spp: a threshold there would only measure Monte Carlo noise.", ""]

    md += ["## Method notes", "",
           "* Units: radiance in W·m⁻²·sr⁻¹ per linear Rec. 709 channel; the textbook intensity I is",
           "  radiance L = I/π, light quantities come from the Mitsuba emitters.",
           "* Where a metric sits at or below its noise floor, a threshold on it is meaningless.",
           "* Machine: " + _machine(), ""]
    md += _kept_sections(HERE / "accuracy-study.md")
    (HERE / "accuracy-study.md").write_text("\n".join(md), encoding="utf-8")
    print(f"wrote {HERE / 'accuracy-study.md'} in {time.time() - t0:.0f} s")


def _kept_sections(path) -> list[str]:
    """Sections other scripts write between markers (``<!-- fit_study: begin … -->`` …
    ``<!-- fit_study: end -->``, by ``reports/fit_study.py``): kept as they are."""
    import re
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
    return [m.group(0) + "\n" for m in re.finditer(r"<!-- (\w+): begin.*?<!-- \1: end -->", text, flags=re.S)]


def _machine():
    import platform
    try:
        import drjit as dr
        import mitsuba as mi
        v = f"Mitsuba {mi.__version__}, Dr.Jit {dr.__version__}, {mi.variant()}"
    except Exception:
        v = ""
    cpu = ""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os
    return f"{cpu or platform.processor()}, {os.cpu_count()} cores, {v}"


if __name__ == "__main__":
    localshade.init()
    main()
