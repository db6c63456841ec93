"""Mapping error vs model error: ``python reports/fit_study.py`` (about 2 min on 2 cores).

For rough BSDFs the local model's parameters are *mapped* (``localshade.local.materials``:
n = 2/α² − 2, Ks = F0, …).  Here each scene is also *fitted* (``localshade.fit``: Adam through
the differentiable local integrator, relMSE against Mitsuba's ``direct``), twice:

* ``n only`` — the exponent fitted, Kd and Ks as mapped: what the n(α) relation costs;
* ``all`` — Kd, Ks (RGB) and n fitted: the error no Phong parameters remove (the model's own).

Scene: a sphere (the BSDF under test) lit by two point lights, seen by a perspective camera at
pixel centres (stratified, no jitter; delta lights: the reference is deterministic, noise floor
≈ float round-off); the local model is ``physical`` with shadow rays, which is float-exact for
the ``phong`` BSDF, so every error below belongs to the BSDF → Phong step.

Writes ``reports/figures/fit-mapping_vs_model.png``, the rows to ``reports/studies/fit/rows.json``
(``--reuse`` rebuilds plot and text from them without fitting again) and the section between the markers
:data:`BEGIN` and :data:`END` at the end of ``reports/accuracy-study.md`` (appended the first
time, replaced afterwards; the rest of the file is left as it is).
"""
from __future__ import annotations

import localshade

import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

ALPHAS = (0.05, 0.1, 0.2, 0.3, 0.5)
BSDFS = ("roughplastic", "roughconductor", "principled")
RESOLUTION = (96, 96)
ITERATIONS = 200
BEGIN = "<!-- fit_study: begin (written by reports/fit_study.py) -->"
END = "<!-- fit_study: end -->"
FIGURE = "figures/fit-mapping_vs_model.png"
#: the measured rows of the last run (ignored by git, like every study folder)
ROWS = HERE / "studies" / "fit" / "rows.json"


def bsdf(kind: str, alpha: float) -> dict:
    """The BSDF under test at Beckmann/GGX roughness α (principled: roughness = √α, α = roughness²)."""
    if kind == "roughplastic":
        return {"type": "roughplastic", "distribution": "beckmann", "alpha": alpha,
                "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.2, 0.1]}}
    if kind == "roughconductor":
        return {"type": "roughconductor", "distribution": "beckmann", "alpha": alpha, "material": "Au"}
    return {"type": "principled", "base_color": {"type": "rgb", "value": [0.5, 0.2, 0.1]},
            "roughness": alpha ** 0.5, "metallic": 0.0, "specular": 0.5}


def scene(mi, kind: str, alpha: float) -> dict:
    T = mi.ScalarTransform4f
    w, h = RESOLUTION
    return {"type": "scene",
            "sensor": {"type": "perspective", "fov": 30,
                       "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"}},
                       "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}},
            "ball": {"type": "sphere", "bsdf": bsdf(kind, alpha)},
            "key": {"type": "point", "position": [2, 2, 4], "intensity": {"type": "rgb", "value": 30.0}},
            "fill": {"type": "point", "position": [-3, -1, 3], "intensity": {"type": "rgb", "value": 10.0}}}


def run_cells():
    from localshade.fit import fit_scene
    from localshade.local.config import apply_overrides, preset
    from localshade.reference.direct import render_reference
    from localshade.scene.loading import load_scene
    mi = localshade.init()
    model = apply_overrides(preset("physical"), ["shadows=true"])
    blinn = apply_overrides(model, ["specular=blinn"])
    rows = []
    for kind in BSDFS:
        for alpha in ALPHAS:
            t = time.time()
            loaded = load_scene(scene(mi, kind, alpha))
            ref = render_reference(None, loaded=loaded)
            n_only = fit_scene(None, model, loaded=loaded, reference=ref, params="exponent", iterations=ITERATIONS)
            full = fit_scene(None, model, loaded=loaded, reference=ref, iterations=ITERATIONS)
            bl = fit_scene(None, blinn, loaded=loaded, reference=ref, params="exponent", iterations=ITERATIONS)
            m = full.materials["ball"]
            rows.append({"bsdf": kind, "alpha": alpha, "mapping": m["mapping"],
                         "n_mapped": m["mapped"]["exponent"], "n_only": n_only.materials["ball"]["fitted"]["exponent"],
                         "n_fitted": m["fitted"]["exponent"], "ks_mapped": m["mapped"]["ks"], "ks_fitted": m["fitted"]["ks"],
                         "kd_mapped": m["mapped"]["kd"], "kd_fitted": m["fitted"]["kd"],
                         "relmse_mapped": full.mapped.metrics["relmse"], "relmse_n_only": n_only.fitted.metrics["relmse"],
                         "relmse_fitted": full.fitted.metrics["relmse"], "flip_mapped": full.mapped.metrics["flip"],
                         "flip_fitted": full.fitted.metrics["flip"], "best_iteration": full.best_iteration,
                         "loss0": full.loss[0], "n_blinn": bl.materials["ball"]["fitted"]["exponent"],
                         "relmse_blinn_mapped": bl.mapped.metrics["relmse"], "relmse_blinn_n": bl.fitted.metrics["relmse"],
                         "seconds": time.time() - t})
            r = rows[-1]
            print(f"{kind} α={alpha}: n {r['n_mapped']:.1f} -> {r['n_only']:.1f} (n only) / {r['n_fitted']:.1f}; "
                  f"relMSE {r['relmse_mapped']:.3e} -> {r['relmse_n_only']:.3e} / {r['relmse_fitted']:.3e}; "
                  f"blinn n {r['n_blinn']:.1f}, relMSE {r['relmse_blinn_mapped']:.3e} -> {r['relmse_blinn_n']:.3e} "
                  f"({r['seconds']:.0f} s)", flush=True)
    return rows


def plot(rows, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    a = np.geomspace(min(ALPHAS), max(ALPHAS), 50)
    ax1.plot(a, 2 / a**2 - 2, "k--", lw=1, label="mapped: n = 2/α² − 2")
    ax1.plot(a, (2 / a**2 - 2) / 4, "k:", lw=1, label="(2/α² − 2)/4")
    colours = {"roughplastic": "C0", "roughconductor": "C1", "principled": "C2"}
    for kind in BSDFS:
        rs = [r for r in rows if r["bsdf"] == kind]
        al = [r["alpha"] for r in rs]
        ax1.plot(al, [r["n_fitted"] for r in rs], "o-", color=colours[kind], label=f"{kind}: fitted (all)")
        ax1.plot(al, [r["n_only"] for r in rs], "x:", color=colours[kind], label=f"{kind}: fitted (n only)")
        ax1.plot(al, [r["n_blinn"] for r in rs], "^", color=colours[kind], mfc="none",
                 label=f"{kind}: fitted, Blinn (N·H)ⁿ (n only)")
        ax2.plot(al, [r["relmse_mapped"] for r in rs], "s--", color=colours[kind], mfc="none", label=f"{kind}: mapped")
        ax2.plot(al, [r["relmse_fitted"] for r in rs], "o-", color=colours[kind], label=f"{kind}: fitted (all)")
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("roughness α (principled: roughness²)")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xticks(ALPHAS, [f"{x:g}" for x in ALPHAS])
        ax.minorticks_off()
    ax1.set_ylabel("Phong exponent n")
    ax1.set_title("exponent: mapped vs fitted")
    ax2.set_ylabel("beauty relMSE vs direct (ε = 1e-2)")
    ax2.set_title("mapping error (mapped) vs model error (fitted)")
    ax1.legend(fontsize=6)
    ax2.legend(fontsize=6)
    fig.tight_layout()
    from localshade.io import atomic
    with atomic.atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _rgb(v) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in v) + ")" if max(v) - min(v) > 5e-4 else f"{v[0]:.3f}"


def section(rows) -> str:
    import mitsuba as mi
    import platform
    out = [BEGIN, "## Mapping error vs model error (rough BSDFs, parameters fitted by AD)", "",
           "`python reports/fit_study.py` (`localshade fit` on each scene). A sphere with the BSDF under test,",
           f"two point lights, {RESOLUTION[0]}×{RESOLUTION[1]} px at pixel centres, local model `physical` + shadows",
           "(float-exact for the `phong` BSDF, so all error here is the BSDF → Phong step). *Mapped*: the",
           "parameters of the mapping table (n = 2/α² − 2, Ks = F0, principled α = roughness²). *n only*: the",
           "exponent fitted, Kd and Ks as mapped. *All*: Kd, Ks (RGB) and n fitted — what no Phong parameters",
           f"remove, the model's own error. Adam ({ITERATIONS} iterations, best iterate kept) on relMSE",
           "(ε = 10⁻²); the relMSE columns are `compare_frames` on the final renders. Beckmann distributions",
           "for roughplastic/roughconductor (gold, `Au`), GGX for principled (metallic 0, specular 0.5).", "",
           "| BSDF | α | n mapped | n fitted (n only) | n fitted (all) | Ks mapped | Ks fitted | Kd fitted / mapped "
           "| relMSE mapped | relMSE n only | relMSE all | model share | Blinn: n fitted (n only) | Blinn: relMSE mapped → n fitted |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = [f / m if m > 0 else float("nan") for f, m in zip(r["kd_fitted"], r["kd_mapped"])]
        kd = "—" if max(r["kd_mapped"]) == 0 else _rgb(ratio)
        share = r["relmse_fitted"] / r["relmse_mapped"] if r["relmse_mapped"] > 0 else float("nan")
        out.append(f"| {r['bsdf']} | {r['alpha']:g} | {r['n_mapped']:.1f} | {r['n_only']:.1f} | {r['n_fitted']:.1f} "
                   f"| {_rgb(r['ks_mapped'])} | {_rgb(r['ks_fitted'])} | {kd} | {r['relmse_mapped']:.3g} "
                   f"| {r['relmse_n_only']:.3g} | {r['relmse_fitted']:.3g} | {100 * share:.1f} % "
                   f"| {r['n_blinn']:.1f} | {r['relmse_blinn_mapped']:.3g} → {r['relmse_blinn_n']:.3g} |")
    out += ["", "*Model share*: relMSE all / relMSE mapped — the part of the mapped error that is the Phong",
            "model's; the rest is the mapping's, which a better mapping could remove. *Blinn*: the same",
            "scene with `specular=blinn` ((N·H)ⁿ, exact normalisation), mapped, and with n fitted alone.", ""]
    out += _observations(rows)
    out += ["", f"![exponent and relMSE, mapped vs fitted]({FIGURE})", "",
            f"Machine: {platform.processor() or platform.machine()}, Mitsuba {mi.__version__}, {mi.variant()}; "
            f"{sum(r['seconds'] for r in rows):.0f} s for {len(rows)} scenes × 3 fits (2 cores shared with other jobs).", END, ""]
    return "\n".join(out)


def _observations(rows) -> list[str]:
    """Bullet points computed from the rows (no number typed by hand)."""
    lines = []
    for kind in BSDFS:
        rs = [r for r in rows if r["bsdf"] == kind]
        ratios = [r["n_fitted"] / r["n_mapped"] for r in rs]
        shares = [r["relmse_fitted"] / r["relmse_mapped"] for r in rs if r["relmse_mapped"] > 0]
        n_only = [r["relmse_n_only"] / r["relmse_mapped"] for r in rs if r["relmse_mapped"] > 0]
        blinn = [r["n_blinn"] / r["n_mapped"] for r in rs]
        lines.append(f"* `{kind}`: fitted n / mapped n from {min(ratios):.2f} to {max(ratios):.2f} over α "
                     f"{min(ALPHAS):g}–{max(ALPHAS):g}; fitting n alone leaves {100 * min(n_only):.0f}–{100 * max(n_only):.0f} % "
                     f"of the mapped relMSE, fitting all parameters {100 * min(shares):.1f}–{100 * max(shares):.1f} %; "
                     f"with the Blinn lobe the fitted n / mapped n is {min(blinn):.2f}–{max(blinn):.2f}.")
    rc = [r for r in rows if r["bsdf"] == "roughconductor"]
    rp = [r for r in rows if r["bsdf"] == "roughplastic"]
    q = [r["n_only"] / ((r["n_mapped"]) / 4) for r in rows if r["alpha"] <= 0.2]
    lines += ["",
              "Reading: n = 2/α² − 2 is the Beckmann ↔ *Blinn* relation (Walter et al. 2007, eq. 33); the default",
              "lobe is Phong's (R·V)ⁿ, which matches a Blinn lobe of exponent ≈ 4n (the angle between R and V is",
              "about twice the angle between N and H), and for α ≤ 0.2 the fitted (R·V) exponents",
              f"sit at {min(q):.2f}–{max(q):.2f} × (2/α² − 2)/4 (the dotted line; at larger α the lobes differ in shape,",
              "not only in width). For `roughconductor` that exponent is nearly all of the mapped error: the mapped",
              f"relMSE {min(r['relmse_mapped'] for r in rc):.3g}–{max(r['relmse_mapped'] for r in rc):.3g} falls to "
              f"{min(r['relmse_n_only'] for r in rc):.3g}–{max(r['relmse_n_only'] for r in rc):.3g} with n fitted "
              "alone, and the Blinn lobe keeps the mapped n. For `roughplastic` the",
              f"Kd mapping is the other part (fitted Kd = {min(min(f / m for f, m in zip(r['kd_fitted'], r['kd_mapped'])) for r in rp):.2f}–"
              f"{max(max(f / m for f, m in zip(r['kd_fitted'], r['kd_mapped'])) for r in rp):.2f} × diffuse_reflectance:",
              "Mitsuba's rough plastic scales its diffuse base by the Fresnel transmittances in and out, η⁻² and",
              "internal reflection, which Kd = ρd ignores); what remains after fitting everything is the Phong",
              "model's own error."]
    return lines


def write_section(text: str, md: Path) -> None:
    from localshade.io import atomic
    old = md.read_text(encoding="utf-8") if md.exists() else ""
    if BEGIN in old and END in old:
        head, rest = old.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n")
        new = head + text + tail
    else:
        new = old.rstrip("\n") + "\n\n" + text
    atomic.write_text(md, new)


def main(argv=None):
    """``--reuse``: rebuild the plot and the section from the last run's rows (``ROWS``)."""
    import json
    argv = sys.argv[1:] if argv is None else argv
    t0 = time.time()
    if "--reuse" in argv and ROWS.exists():
        rows = json.loads(ROWS.read_text())
    else:
        rows = run_cells()
        ROWS.parent.mkdir(parents=True, exist_ok=True)
        ROWS.write_text(json.dumps(rows, indent=1))
    (HERE / "figures").mkdir(exist_ok=True)
    plot(rows, HERE / FIGURE)
    write_section(section(rows), HERE / "accuracy-study.md")
    print(f"wrote {HERE / FIGURE} and the fit section of {HERE / 'accuracy-study.md'} in {time.time() - t0:.0f} s")
    return rows


if __name__ == "__main__":
    main()
