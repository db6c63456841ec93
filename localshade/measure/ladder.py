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

The verdict (:func:`verdict`) is "exact" only when the last rung is within :data:`EXACT_RELMSE`,
something was measured (a comparison with no lit pixel is *vacuous*, never exact), the reference
carries no warning (a path-traced reference holds indirect light no local model produces) and the
local render recorded no departure (``docs/design.md`` §6); otherwise it names what keeps it from
exact.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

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
    #: pixels measured, and those of them where the reference or the rung is non-zero
    compared: int = 0
    lit_pixels: int = 0
    #: the rung's departure records (``Departures.to_json`` dicts)
    departures: list = field(default_factory=list)

    @property
    def vacuous(self) -> bool:
        return self.compared == 0 or self.lit_pixels == 0


@dataclass
class Verdict:
    """The ladder's conclusion: ``exact`` and one line saying why (or why not)."""

    exact: bool
    text: str
    vacuous: bool = False
    departures: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"exact": self.exact, "text": self.text, "vacuous": self.vacuous,
                "departures": list(self.departures), "warnings": list(self.warnings)}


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
               progress: bool = False, tessellate: int = 0, integrator: str = "direct") -> tuple[list[Rung], Frame]:
    """Render every rung and compare it with the reference; return (rungs, reference).

    A rung whose mask excludes every pixel gets NaN metrics (and is vacuous), never an error.
    """
    from localshade.reference.direct import render_reference
    from localshade.local.render import render_local
    from localshade.scene.loading import load_scene
    loaded = load_scene(scene, resolution=resolution, spp=spp, params=params, tessellate=tessellate)
    if reference is None:
        reference = render_reference(None, loaded=loaded, seed=seed, progress=progress, integrator=integrator)
    kinds = [e.class_name() for e in loaded.scene.emitters()]
    has_spots = "SpotLight" in kinds
    has_ambient = any(k in ("ConstantBackgroundEmitter", "EnvironmentMapEmitter") for k in kinds)
    base = replace(TEXTBOOK, shading=shading, tessellate=tessellate)
    out = []
    for name, change, model in rungs(has_spots=has_spots, has_ambient=has_ambient, base=base):
        f = render_local(None, model, loaded=loaded, seed=seed, unsupported=unsupported)
        mask = _mask(reference, f)
        n = int(mask.sum())
        if n:
            vals = {k: float(metrics.compute(k, reference.rgb, f.rgb, mask=mask)) for k in LADDER_METRICS}
        else:
            vals = {k: math.nan for k in LADDER_METRICS}
        from localshade.measure.provenance import departure_records, lit_pixels
        out.append(Rung(name=name, change=change, model=model, metrics=vals, frame=f if keep_frames else None,
                        compared=n, lit_pixels=lit_pixels(reference, f, mask), departures=departure_records(f)))
    return out, reference


def verdict(rungs_: list[Rung], reference: Frame) -> Verdict:
    """Whether the ladder ends exact, in one line (see the module notes)."""
    from localshade.local.departures import lines_of
    from localshade.measure.provenance import reference_warnings
    last = rungs_[-1]
    warnings = reference_warnings(reference)
    deps = [d for d in last.departures if d.get("status") != "exact"]
    rel = last.metrics["relmse"]
    if last.vacuous:
        why = (f"all {reference.size[0] * reference.size[1]} pixels are excluded" if last.compared == 0 else
               f"reference and local render are black on all {last.compared} compared pixels")
        return Verdict(False, f"nothing measured: {why}; a vacuous comparison is never exact", True, deps, warnings)
    if warnings:
        return Verdict(False, f"not exact: {'; '.join(warnings)}", False, deps, warnings)
    names = "; ".join(line.removeprefix("departure: ") for line in lines_of(deps))
    if rel <= EXACT_RELMSE and not deps:
        return Verdict(True, "exact: the local model reproduces the reference", False, deps, warnings)
    if rel <= EXACT_RELMSE:
        return Verdict(False, f"not exact: matches on this view, but {len(deps)} departure(s) are recorded: {names}",
                       False, deps, warnings)
    if deps:
        return Verdict(False, f"not exact: departures that keep it from exact: {names}", False, deps, warnings)
    return Verdict(False, "not exact, and no departure is recorded: one side has a bug; the rung where the error "
                          "stops falling names the term", False, deps, warnings)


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
        row = " ".join(f"{r.metrics[k]:11.3e}" for k in LADDER_METRICS)
        if r.vacuous:
            row = f"{'nothing measured':>{len(row)}}"
        lines.append(f"{r.name:<28} {r.change:<32} " + row + f" {d:>11}")
        prev = r.metrics["relmse"]
    return "\n".join(lines)
