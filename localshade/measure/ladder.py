"""The exactness ladder: from the textbook model to the physical one, one departure at a time.

Each rung turns one textbook term into its physical form and is compared with the same
reference (Mitsuba ``direct``, equal spp and seed, so registered sample for sample).  The drop
in error from one rung to the next is what that term costs.  On a scene of ``phong`` BSDFs lit
by point, spot and directional lights the last rung (``+ shadows``) must equal the reference to
float precision (relMSE ≤ :data:`EXACT_RELMSE`); if it does not, one side has a bug, and the
rung where the error stops falling names the term.

Rungs (cumulative):

1. ``textbook`` — the seed's formulas (:data:`localshade.local.config.TEXTBOOK`)
2. ``+ physical attenuation`` — :math:`1/d^2` instead of :math:`\\min(1/(c_1+c_2d+c_3d^2),1)`
3. ``+ energy-normalised lobe`` — :math:`(n+2)/(2π)` (modified Phong)
4. ``+ specular cosine`` — the missing :math:`N·L` on the specular term
5. ``+ Mitsuba spot falloff`` — linear in angle instead of a hard cone (scenes with spots)
6. ``+ ambient Ka = ρd+ρs`` — the environment reflected by the whole BSDF (scenes with one)
7. ``+ shadows`` — visibility to each light
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from localshade.measure import metrics
from localshade.local.config import TEXTBOOK, LocalModel
from localshade.io.frame import Frame

EXACT_RELMSE = 1e-6
LADDER_METRICS = ("relmse", "rmse", "mae", "max_abs")


@dataclass
class Rung:
    name: str
    change: str
    model: LocalModel
    metrics: dict
    frame: Frame | None = None


def rungs(*, has_spots: bool, has_ambient: bool, base: LocalModel = TEXTBOOK) -> list[tuple[str, str, LocalModel]]:
    """The ladder's (name, change, model) list for a scene."""
    out = [("textbook", "the seed's formulas", base)]
    m = replace(base, attenuation=None, attenuation_by_light={})
    out.append(("+ physical attenuation", "fatt = 1/d²", m))
    m = replace(m, normalisation="energy")
    out.append(("+ energy-normalised lobe", "ρs(n+2)/(2π)cosⁿα", m))
    m = replace(m, specular_cosine=True)
    out.append(("+ specular cosine", "specular × N·L", m))
    if has_spots:
        m = replace(m, spot_falloff="mitsuba")
        out.append(("+ Mitsuba spot falloff", "linear in angle", m))
    if has_ambient:
        m = replace(m, ambient_ka="diffuse+specular")
        out.append(("+ ambient Ka = ρd+ρs", "environment on the whole BSDF", m))
    m = replace(m, shadows=True, spot_falloff="mitsuba", ambient_ka="diffuse+specular")
    out.append(("+ shadows", "visibility to each light", m))
    return out


def run_ladder(scene, *, spp=None, seed=0, resolution=None, unsupported="error", shading="phong",
               reference: Frame | None = None, keep_frames: bool = False, params=None,
               progress: bool = False, tessellate: int = 0) -> tuple[list[Rung], Frame]:
    """Render every rung and compare it with the reference; return (rungs, reference)."""
    from localshade.reference.direct import render_reference
    from localshade.local.render import render_local
    from localshade.scene.loading import load_scene
    loaded = load_scene(scene, resolution=resolution, spp=spp, params=params, tessellate=tessellate)
    if reference is None:
        reference = render_reference(None, loaded=loaded, seed=seed, progress=progress)
    kinds = [e.class_name() for e in loaded.scene.emitters()]
    has_spots = "SpotLight" in kinds
    has_ambient = any(k in ("ConstantBackgroundEmitter", "EnvironmentMapEmitter") for k in kinds)
    base = replace(TEXTBOOK, shading=shading, tessellate=tessellate)
    out = []
    for name, change, model in rungs(has_spots=has_spots, has_ambient=has_ambient, base=base):
        f = render_local(None, model, loaded=loaded, seed=seed, unsupported=unsupported)
        mask = _mask(reference, f)
        vals = {k: float(metrics.compute(k, reference.rgb, f.rgb, mask=mask)) for k in LADDER_METRICS}
        out.append(Rung(name=name, change=change, model=model, metrics=vals, frame=f if keep_frames else None))
    return out, reference


def _mask(reference: Frame, test: Frame):
    """The pixels every comparison measures (:func:`localshade.measure.compare.build_mask`: coverage
    and unsupported materials in either frame), so rungs and ``check`` agree."""
    from localshade.measure.compare import build_mask
    return build_mask(reference, test)[0]


def format_table(rungs_: list[Rung]) -> str:
    """A plain-text table: rung, change, metrics, and the share of relMSE each rung removes."""
    head = f"{'rung':<28} {'change':<32} " + " ".join(f"{k:>11}" for k in LADDER_METRICS) + f" {'ΔrelMSE':>11}"
    lines = [head, "-" * len(head)]
    prev = None
    for r in rungs_:
        d = "" if prev is None else f"{r.metrics['relmse'] - prev:+.3e}"
        lines.append(f"{r.name:<28} {r.change:<32} " + " ".join(f"{r.metrics[k]:11.3e}" for k in LADDER_METRICS)
                     + f" {d:>11}")
        prev = r.metrics["relmse"]
    return "\n".join(lines)
