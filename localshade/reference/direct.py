"""The physically based reference: Mitsuba's ``direct`` (or ``path``) integrator into a Frame.

Rendered through the same sensor and pass schedule as the local model (:mod:`localshade.local.render`),
so equal ``spp`` and ``seed`` give images registered sample for sample.

Mitsuba's ``direct`` picks one emitter per sample, which adds noise the local model does not
have.  When every emitter is a delta light (point, spot, directional), ``mode="auto"`` uses
``one_pass`` (:mod:`localshade.reference.delta_lights`): every emitter's ``direct`` contribution
summed in one kernel from Mitsuba's own parts, equal to the per-emitter sum (relMSE ≤ 1e-6,
``tests/test_one_pass_reference.py``) at a fraction of its cost.  ``mode="per_light"`` is the
audit path: each emitter rendered alone — every other emitter's ``sampling_weight`` set to
:data:`TINY_WEIGHT` (exactly 0 is refused by Mitsuba: "no probability mass") — and summed; for
given sample positions that is deterministic.  Both write each light's part as a ``light_<id>``
layer.  ``mode="joint"`` renders all emitters together as Mitsuba would.

Layers: beauty ``R,G,B,A``; ``variance.R/G/B`` — the per-sample variance of the beauty,
:math:`\\mathrm{E}[L^2] - \\mathrm{E}[L]^2` over the pixel's samples (divide by spp for the
variance of the pixel estimate; in per-light mode the sum of the lights' variances);
``light_<id>`` in per-light mode.
"""
from __future__ import annotations

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402
import json  # noqa: E402

import numpy as np

from localshade.errors import InputError
from localshade.io.frame import Frame
from localshade.local.departures import PATH_WARNING
from localshade.local.render import provenance, render_frame
from localshade.local.scene_import import light_source_id
from localshade.scene.loading import LoadedScene, load_scene

TINY_WEIGHT = 1e-30
INTEGRATORS = ("direct", "path")
MODES = ("auto", "one_pass", "per_light", "joint")


class MomentIntegrator(mi.SamplingIntegrator):
    """Wrap an integrator; add its sample's square as AOVs ``m2.R/G/B`` (for the variance)."""

    def __init__(self, nested):
        super().__init__(mi.Properties())
        self.nested = nested

    def aov_names(self):
        return ["m2.R", "m2.G", "m2.B"]

    def sample(self, scene, sampler, ray, medium=None, active=True):
        L, valid, _ = self.nested.sample(scene, sampler, ray, medium, active)
        L = mi.Color3f(L)
        return mi.Spectrum(L), valid, [*(L * L)]


def is_delta(emitter) -> bool:
    return mi.has_flag(emitter.flags(), mi.EmitterFlags.Delta)


def make_integrator(kind: str = "direct", *, max_depth: int = 6, hide_emitters: bool = False):
    if kind not in INTEGRATORS:
        raise InputError("--integrator", f"unknown reference integrator '{kind}' (choose from {', '.join(INTEGRATORS)})")
    d = {"type": kind, "hide_emitters": hide_emitters}
    if kind == "path":
        d["max_depth"] = int(max_depth)
    return mi.load_dict(d)


def _render_moments(loaded, integ, seed, progress, desc):
    f = render_frame(loaded, MomentIntegrator(integ), seed=seed, progress=progress,
                     channel_names=["R", "G", "B", "A", "m2.R", "m2.G", "m2.B"], desc=desc)
    rgb = f.rgb.astype(np.float64)
    m2 = f.layer("m2").astype(np.float64)
    var = np.maximum(m2 - rgb * rgb, 0.0)
    return f, var


def _weight_key(scene_params, emitter, label) -> str:
    """The scene-level parameter key of ``emitter``'s sampling weight.

    It must be changed through the *scene*'s parameters: the scene caches its emitter
    distribution and rebuilds it only when notified.
    """
    cands = []
    if emitter.id():
        cands.append(f"{emitter.id()}.sampling_weight")
    shape = emitter.get_shape()
    if shape is not None and shape.id():
        cands.append(f"{shape.id()}.emitter.sampling_weight")
    for k in cands:
        if k in scene_params:
            return k
    raise InputError(label, f"cannot find the sampling weight of emitter '{emitter.id()}' to render it alone; "
                            "give every emitter (or its shape) a unique id, or use --mode joint")


def _use_one_pass(mode: str, all_delta: bool, integrator: str, count: int, label: str) -> bool:
    """``one_pass`` when asked for, and the ``auto`` choice for several delta emitters with ``direct``."""
    if mode == "one_pass":
        if integrator != "direct":
            raise InputError("--mode", "one_pass is the direct integrator's per-emitter sum: use --integrator direct")
        if not all_delta:
            raise InputError(label, "--mode one_pass needs every emitter to be a delta light (point, spot, "
                                    "directional); use --mode per_light or joint")
        return True
    return mode == "auto" and all_delta and integrator == "direct" and count > 1


def render_reference(scene, *, spp: int | None = None, seed: int = 0, resolution=None,
                     integrator: str = "direct", mode: str = "auto", max_depth: int = 6,
                     progress: bool = False, loaded: LoadedScene | None = None,
                     params: dict | None = None, tessellate: int = 0) -> Frame:
    """Render the physically based reference of ``scene`` into a Frame (see the module notes)."""
    if mode not in MODES:
        raise InputError("--mode", f"unknown reference mode '{mode}' (choose from {', '.join(MODES)})")
    if loaded is None:
        loaded = load_scene(scene, resolution=resolution, spp=spp, params=params, tessellate=tessellate)
    emitters = list(loaded.scene.emitters())
    all_delta = all(is_delta(e) for e in emitters)
    one_pass = _use_one_pass(mode, all_delta, integrator, len(emitters), loaded.label)
    per_light = mode == "per_light" and len(emitters) > 1
    integ = make_integrator(integrator, max_depth=max_depth)
    if one_pass:
        from localshade.reference.delta_lights import render_one_pass
        frame = render_one_pass(loaded, seed=seed, progress=progress)
    elif not per_light:
        f, var = _render_moments(loaded, integ, seed, progress, "reference")
        frame = Frame({k: f.channels[k] for k in ("R", "G", "B", "A")})
        frame.set_layer("variance", var, ("R", "G", "B"))
    else:
        scene_params = mi.traverse(loaded.scene)
        keys = [_weight_key(scene_params, e, loaded.label) for e in emitters]
        weights = [float(scene_params[k]) for k in keys]
        total = var_sum = alpha = None
        layers = {}
        try:
            for i, e in enumerate(emitters):
                for j, k in enumerate(keys):
                    scene_params[k] = weights[j] if j == i else TINY_WEIGHT
                scene_params.update()
                f, var = _render_moments(loaded, integ, seed, progress, f"reference {i + 1}/{len(emitters)}")
                layers[light_source_id(e, i)] = f.rgb
                total = f.rgb.astype(np.float64) if total is None else total + f.rgb
                var_sum = var if var_sum is None else var_sum + var
                alpha = f.alpha if alpha is None else np.maximum(alpha, f.alpha)
        finally:
            for j, k in enumerate(keys):
                scene_params[k] = weights[j]
            scene_params.update()
        frame = Frame({})
        frame.set_layer("", np.concatenate([total, alpha[..., None]], axis=-1), ("R", "G", "B", "A"))
        frame.set_layer("variance", var_sum, ("R", "G", "B"))
        from localshade.local.integrator import light_layer_name
        for src, rgb in layers.items():
            frame.set_layer(light_layer_name(src), rgb, ("R", "G", "B"))
    dr.sync_thread()
    frame.attributes.update(provenance(loaded, seed=seed, renderer=f"mitsuba:{integrator}",
                                       settings={"integrator": integrator,
                                                 "mode": "one_pass" if one_pass else "per_light" if per_light else "joint",
                                                 "max_depth": max_depth if integrator == "path" else 2}))
    frame.attributes["integrator"] = integrator
    w = reference_warnings(integrator)
    if w:
        frame.attributes["warnings"] = json.dumps(w)
    return frame


def reference_warnings(integrator: str) -> list[str]:
    """What makes a reference rendered with ``integrator`` weaker than it looks, one line each."""
    return [PATH_WARNING] if integrator == "path" else []
