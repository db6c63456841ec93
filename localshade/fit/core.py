r"""Fit the local model's parameters to the reference: the best the local model can do.

The accuracy of the local model against Mitsuba's ``direct`` splits in two: the error of the
*mapping* (Kd, Ks, n chosen from the BSDF by :mod:`localshade.local.materials`, e.g.
n = 2/α² − 2) and the error no choice of parameters removes, the *model* error.  :func:`fit_scene`
measures the second by minimising the comparison metric over the parameters
(:mod:`localshade.fit.parameters`)

.. math:: \theta^* = \arg\min_\theta \; \mathrm{relMSE}\big(I_\mathrm{ref},\, I_\mathrm{local}(\theta)\big)

with reverse-mode AD through the local integrator (Dr.Jit; Jakob et al. 2022, *Dr.Jit: a
just-in-time compiler for differentiable rendering*) and Adam (Kingma and Ba 2015,
``mi.ad.Adam``).  Each iteration renders the local model at 1 spp through the integrator's
``render_channels`` path (pixel centres with the box filter and the stratified, unjittered
sampler of :func:`localshade.scene.loading.load_scene`); ``fit_spp`` > 1 averages that many 1-spp
renders of seeds ``seed + k·PASS_SEED_STRIDE``.  The measured pixels are those
:func:`localshade.measure.compare.compare_frames` measures (coverage, unsupported materials), so
the loss at the start is the mapped comparison's relMSE (float32 vs float64 aside).

The parameters the lowest loss was seen with are kept (Adam need not end on its best iterate),
rendered through the film at the scene's spp into the fitted frame, and measured by
``compare_frames`` exactly as ``localshade compare`` would; the mapped frame is
:func:`localshade.local.render.render_local`'s.

Light intensities (``intensity``) scale each light's contribution, which the model is linear in:
beauty = ambient + emission + Σ_l s_l · light_l, from the integrator's per-light layers.  Fitting
them together with Kd and Ks is degenerate (only products are determined); fit one of the two.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from localshade.errors import InputError, UnsupportedError
from localshade.fit import losses
from localshade.fit.parameters import (DEFAULT_PARAMS, LEARNING_RATES, N_MIN, parse_params, parse_start,
                                       project_pair)
from localshade.io.frame import Frame
from localshade.local.config import LocalModel
from localshade.local.materials import N_MAX
from localshade.local.render import PASS_SEED_STRIDE, make_local_integrator, render_local
from localshade.measure.compare import Comparison, compare_frames
from localshade.scene.loading import LoadedScene, load_scene, tessellated

MAX_ITERATIONS = 100_000
MAX_FIT_SPP = 64


@dataclass
class FitResult:
    """A fit: parameters before and after, both comparisons, the loss curve, the settings."""

    materials: dict             # shape id -> {"mapped", "fitted", "fitted_params", "bsdf", "mapping", ...}
    lights: dict                # light source id -> {"mapped", "fitted", "scale"} (intensity fits only)
    mapped: Comparison          # reference vs render_local (the mapped parameters)
    fitted: Comparison          # reference vs the fitted frame
    loss: list                  # loss per iteration, then the loss at the final parameters
    best_iteration: int
    settings: dict
    departures: object          # localshade.local.departures.Departures
    frame: Frame                # the fitted local render
    mapped_frame: Frame
    reference: Frame
    seconds: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``FIT.json`` content (see ``localshade fit --help``)."""
        import json
        keys = [k for k in self.fitted.metrics if k in self.mapped.metrics]
        return {
            "scene": self.settings.get("scene"),
            "materials": self.materials,
            "lights": self.lights,
            "relmse": {"mapped": self.mapped.metrics["relmse"], "fitted": self.fitted.metrics["relmse"]},
            "metrics": {"mapped": {k: self.mapped.metrics[k] for k in keys},
                        "fitted": {k: self.fitted.metrics[k] for k in keys}},
            "parameters": self.fitted.parameters,
            "mask": self.fitted.mask.to_dict(),
            "iterations": self.settings["iterations"],
            "best_iteration": self.best_iteration,
            "loss": {"metric": self.settings["loss"], "curve": self.loss},
            "settings": self.settings,
            "departures": json.loads(self.departures.to_json()),
            "seconds": self.seconds,
        }


# ---- the parameter vector -------------------------------------------------------------------

def _free_entries(desc, params, materials, label):
    """Which (material, parameter) entries are free; an id → index map; notes on skipped ones."""
    ids = [s.id for s in desc.shapes]
    if materials is not None:
        for m in materials:
            if m not in ids:
                raise InputError("--materials", f"unknown material (shape) id '{m}' in {label} "
                                                f"(valid: {', '.join(ids) or 'none'})")
            if not desc.materials[ids.index(m)].supported:
                raise InputError("--materials", f"shape '{m}' has an unsupported BSDF (masked): nothing to fit")
    chosen = set(ids if materials is None else materials)
    free = {p: [False] * len(ids) for p in ("kd", "ks", "exponent")}
    notes = {}
    for i, (sid, mat) in enumerate(zip(ids, desc.materials)):
        if sid not in chosen or not mat.supported:
            continue
        for p in ("kd", "ks", "exponent"):
            if p not in params:
                continue
            if p == "kd" and mat.kd_texture is not None:
                notes.setdefault(sid, []).append("Kd is textured: not fitted")
                continue
            free[p][i] = True
    return ids, free, notes


def _start(desc, ids, sources, free, starts):
    """Mapped tables and start values (numpy): kd, ks (S×3), exponent (S), intensity scale (L×3)."""
    kd0 = np.array([m.kd for m in desc.materials], np.float64).reshape(-1, 3)
    ks0 = np.array([m.ks for m in desc.materials], np.float64).reshape(-1, 3)
    n0 = np.array([m.exponent for m in desc.materials], np.float64)
    kd, ks, n = kd0.copy(), ks0.copy(), n0.copy()
    scale = np.ones((len(sources), 3))
    for s in starts:
        if s.name == "intensity":
            if s.target is not None and s.target not in sources:
                raise InputError(f"--start {s.target}.intensity", f"unknown light id (valid: {', '.join(sources)})")
            rows = [sources.index(s.target)] if s.target else range(len(sources))
            for r in rows:
                scale[r] = s.value
            continue
        if s.target is not None and s.target not in ids:
            raise InputError(f"--start {s.target}.{s.name}", f"unknown material (shape) id (valid: {', '.join(ids)})")
        rows = [ids.index(s.target)] if s.target else [i for i in range(len(ids)) if free[s.name][i]]
        for r in rows:
            if not free[s.name][r]:
                raise InputError(f"--start {s.target or ''}.{s.name}".replace(" .", " "),
                                 f"'{ids[r]}.{s.name}' is not being fitted (see --params and --materials)")
            if s.name == "kd":
                kd[r] = s.value
            elif s.name == "ks":
                ks[r] = s.value
            else:
                n[r] = s.value[0]
    n = np.clip(n, N_MIN, N_MAX)
    return (kd0, ks0, n0), (kd, ks, n, scale)


def _rows(a) -> np.ndarray:
    """A Dr.Jit colour array as numpy (3×N) → N×3."""
    return np.asarray(a, np.float64).reshape(3, -1).T


def _material_record(mat, kd, ks, n) -> dict:
    return {"kd": [float(x) for x in kd], "ks": [float(x) for x in ks], "exponent": float(n)}


# ---- the objective ---------------------------------------------------------------------------

class Objective:
    """The loss as a differentiable function of the per-shape tables.

    ``objective(kd, ks, n, scale=None)`` renders ``loaded`` with the local integrator's 1-spp
    ``render_channels`` path (``fit_spp`` renders of seeds ``seed + k·PASS_SEED_STRIDE``
    averaged) with ``kd``, ``ks`` (``mi.Color3f``, one per shape), ``n`` (``mi.Float``) and, with
    ``per_light``, per-light-source RGB scales ``scale`` (``mi.Color3f``), and returns the loss
    against ``reference`` over the pixels ``included`` (H×W bool) as a one-element Dr.Jit float
    whose gradient flows back to all four.
    """

    def __init__(self, loaded: LoadedScene, model: LocalModel, reference: Frame | None = None, included=None, *,
                 metric: str = "relmse", eps: float | None = None, fit_spp: int = 1, seed: int = 0,
                 unsupported: str = "error", per_light: bool = False):
        spec = losses.check_loss(metric, eps)
        self.metric, self.eps = spec["name"], spec.get("eps")
        self.loaded, self.fit_spp, self.seed, self.per_light = loaded, fit_spp, seed, per_light
        self.integ = make_local_integrator(model, per_light=per_light, unsupported=unsupported, label=loaded.label)
        self.desc = self.integ.prepare(loaded.scene, loaded.sensor, loaded=loaded)
        self.target = None
        if reference is not None:
            self.set_target(reference, included)

    def set_target(self, reference: Frame, included) -> None:
        """The reference frame and the measured pixels (H×W bool; ``None``: all)."""
        import mitsuba as mi
        if included is None:
            w, h = reference.size
            included = np.ones((h, w), bool)
        loaded = self.loaded
        self.count = int(np.count_nonzero(included))
        if self.count == 0:
            raise InputError(loaded.label, "no pixel to fit: the comparison mask excludes every pixel")
        self.w = mi.Float(np.asarray(included, np.float32).reshape(-1))
        self.target = [mi.Float(np.asarray(reference.channels[c], np.float32).reshape(-1)) for c in "RGB"]

    def render(self, scale=None) -> list:
        """The beauty R, G, B (``mi.Float`` each, row-major) with the integrator's current tables."""
        import drjit as dr
        import mitsuba as mi
        integ, loaded = self.integ, self.loaded
        aov = integ.aov_names()
        acc = None
        for k in range(self.fit_spp):
            ch = integ.render_channels(loaded.scene, loaded.sensor, seed=self.seed + k * PASS_SEED_STRIDE, spp=1)
            if ch is None:
                raise UnsupportedError(loaded.label, "fit needs the integrator's 1-spp film-bypass path "
                                                     f"(a JIT variant, box filter, RGB(A) HDR film); variant {mi.variant()}")
            at = {name: ch[len(ch) - len(aov) + i] for i, name in enumerate(aov)}
            if scale is None:
                rgb = ch[:3]
            else:   # the model is linear in each light's intensity
                rgb = []
                for c, cn in enumerate("RGB"):
                    v = at[f"ambient.{cn}"] + at[f"emission.{cn}"]
                    for j, layer in enumerate(integ.light_layers()):
                        v = v + dr.gather(mi.Color3f, scale, j)[c] * at[f"{layer}.{cn}"]
                    rgb.append(v)
            acc = rgb if acc is None else [a + b for a, b in zip(acc, rgb)]
        return acc if self.fit_spp == 1 else [a / self.fit_spp for a in acc]

    def __call__(self, kd, ks, n, scale=None):
        import drjit as dr
        if self.target is None:
            raise ValueError("Objective: no target; call set_target(reference, included) first")
        if (scale is not None) != self.per_light:
            raise ValueError("Objective: pass a light scale exactly when built with per_light=True")
        self.integ.kd_table, self.integ.ks_table, self.integ.exponent_table = kd, ks, n
        return losses.loss(dr, self.metric, self.target, self.render(scale), self.w, self.count, self.eps)


# ---- the fit --------------------------------------------------------------------------------

def fit_scene(scene=None, model: LocalModel | None = None, *, params=DEFAULT_PARAMS, materials=None, start=None,
              iterations: int = 100, metric: str = "relmse", eps: float | None = None, spp: int | None = None,
              fit_spp: int = 1, seed: int = 0, resolution=None, scene_params: dict | None = None,
              energy_conserving: bool = False, learning_rate: float = 1.0, unsupported: str = "error",
              loaded: LoadedScene | None = None, reference: Frame | None = None, progress=None) -> FitResult:
    """Fit per-material Kd, Ks, n (and optionally per-light intensity) to the reference.

    Parameters
    ----------
    scene : path or dict, optional
        The scene (or give ``loaded``).
    model : LocalModel
        The local model whose parameters are fitted (e.g. ``physical`` with ``shadows=true``).
    params : str or sequence
        Subset of ``kd, ks, exponent, intensity`` (:mod:`localshade.fit.parameters`).
    materials : sequence of str, optional
        Shape ids to fit (default: every shape with a supported BSDF).
    start : list of str or dict, optional
        Start values ``KEY=VALUE`` (default: the mapped values).
    iterations : int
        Adam steps (0: only measure the mapped parameters).
    metric : str
        Loss: ``relmse`` (default, ε = 1e-2), ``rmse``, ``mae``, ``smape`` (:mod:`localshade.fit.losses`).
    spp, seed, resolution, scene_params
        As :func:`localshade.scene.loading.load_scene`; ``spp`` is the reference's and the fitted
        frame's sample count.
    fit_spp : int
        1-spp renders averaged per iteration (default 1).
    energy_conserving : bool
        Keep Kd + Ks ≤ 1 per channel.
    learning_rate : float
        Factor on :data:`~localshade.fit.parameters.LEARNING_RATES`.
    reference : Frame, optional
        A reference already rendered for ``loaded`` (same resolution, spp and seed); default:
        :func:`localshade.reference.direct.render_reference`.
    progress : callable, optional
        ``progress(i, iterations, loss)`` with the loss at iterate i = 0 … iterations.

    Raises
    ------
    InputError
        Bad settings, unknown ids, or nothing to fit.
    UnsupportedError
        A render setup without the 1-spp film-bypass path (the scalar variant, another filter or film).
    """
    import drjit as dr
    import mitsuba as mi
    t_start = time.perf_counter()
    if model is None:
        raise InputError("fit", "no local model given")
    params = parse_params(params)
    loss_spec = losses.check_loss(metric, eps)
    starts = parse_start(start)
    if not isinstance(iterations, int) or isinstance(iterations, bool) or not 0 <= iterations <= MAX_ITERATIONS:
        raise InputError("--iterations", f"must be an integer in 0..{MAX_ITERATIONS}, got {iterations!r}")
    if not isinstance(fit_spp, int) or not 1 <= fit_spp <= MAX_FIT_SPP:
        raise InputError("--fit-spp", f"must be an integer in 1..{MAX_FIT_SPP}, got {fit_spp!r}")
    if not (isinstance(learning_rate, (int, float)) and math.isfinite(learning_rate) and learning_rate > 0):
        raise InputError("--learning-rate", f"must be a finite number > 0, got {learning_rate!r}")
    if seed < 0:
        raise InputError("--seed", f"must be >= 0, got {seed}")
    if materials is not None and isinstance(materials, str):
        materials = [m.strip() for m in materials.split(",") if m.strip()]

    # ---- The integrator whose tables become differentiable arrays; what is free ----
    if loaded is None:
        if scene is None:
            raise InputError("fit", "no scene given")
        loaded = load_scene(scene, resolution=resolution, spp=spp, params=scene_params)
    local_loaded = loaded
    if model.tessellate and loaded.tessellated != model.tessellate:
        local_loaded = tessellated(loaded, model.tessellate)   # the reference sees the scene's own shapes
    fit_light = "intensity" in params
    objective = Objective(local_loaded, model, metric=loss_spec["name"], eps=loss_spec.get("eps"),
                          fit_spp=fit_spp, seed=seed, unsupported=unsupported, per_light=fit_light)
    desc = objective.desc
    ids, free, notes = _free_entries(desc, params, materials, loaded.label)
    sources = list(dict.fromkeys(light.source for light in desc.lights))
    if fit_light and not sources:
        raise InputError(loaded.label, "nothing to fit: --params intensity but the local model has no lights")
    if not any(any(v) for v in free.values()) and not fit_light:
        why = "no shape has a supported BSDF" if not any(m.supported for m in desc.materials) else \
            "no (material, parameter) pair is free (textured Kd, --materials, --params)"
        raise InputError(loaded.label, f"nothing to fit: {why}")
    starting = _start(desc, ids, sources, free, starts)

    # ---- Reference, once; the mapped parameters measured as `localshade compare` would ----
    if reference is None:
        from localshade.reference.direct import render_reference
        reference = render_reference(None, loaded=loaded, seed=seed)
    t_ref = time.perf_counter()
    mapped_frame = render_local(None, model, loaded=local_loaded, seed=seed, unsupported=unsupported)
    mapped_cmp = compare_frames(reference, mapped_frame)
    objective.set_target(reference, mapped_cmp.included)
    (kd0, ks0, n0), (kd_s, ks_s, n_s, scale_s) = starting
    free_kd, free_ks, free_n = mi.Bool(free["kd"]), mi.Bool(free["ks"]), mi.Bool(free["exponent"])
    c3 = lambda a: mi.Color3f(*(a[:, c].tolist() for c in range(3)))  # noqa: E731
    kd_fixed, ks_fixed, n_fixed = c3(kd0), c3(ks0), mi.Float(n0.tolist())

    opt = mi.ad.Adam(lr=LEARNING_RATES["kd"] * learning_rate)
    kinds = []
    if any(free["kd"]):
        kinds.append("kd")
    if any(free["ks"]):
        kinds.append("ks")
    kd_v, ks_v = c3(kd_s), c3(ks_s)
    if energy_conserving:
        kd_v, ks_v = project_pair(dr, kd_v, ks_v, free_kd, free_ks)
    if "kd" in kinds:
        opt["kd"] = kd_v
    if "ks" in kinds:
        opt["ks"] = ks_v
    if any(free["exponent"]):
        opt["log_exponent"] = dr.log(mi.Float(n_s.tolist()))
        kinds.append("log_exponent")
    if fit_light:
        opt["log_intensity"] = dr.log(c3(scale_s))
        kinds.append("log_intensity")
    opt.set_learning_rate({k: LEARNING_RATES[k] * learning_rate for k in kinds})

    def tables():
        kd = dr.select(free_kd, opt["kd"], kd_fixed) if "kd" in kinds else kd_fixed
        ks = dr.select(free_ks, opt["ks"], ks_fixed) if "ks" in kinds else ks_fixed
        n = dr.select(free_n, dr.exp(opt["log_exponent"]), n_fixed) if "log_exponent" in kinds else n_fixed
        scale = dr.exp(opt["log_intensity"]) if fit_light else None
        return kd, ks, n, scale

    def snapshot():
        return {k: np.array(opt[k], np.float64) for k in kinds}

    curve, best, best_it, influences = [], None, 0, {}
    for it in range(iterations + 1):
        kd, ks, n, scale = tables()
        value = objective(kd, ks, n, scale)
        v = float(value[0])
        if not math.isfinite(v):
            raise InputError(loaded.label, f"the loss became {v} at iteration {it}; lower --learning-rate")
        curve.append(v)
        if best is None or v < best[0]:
            best, best_it = (v, snapshot()), it
        if progress is not None:
            progress(it, iterations, v)
        if it == iterations:
            break
        dr.backward(value)
        if it == 0:
            influences = {k: np.abs(np.array(dr.grad(opt[k]), np.float64)) for k in kinds}
        opt.step()
        # ---- projection onto the valid ranges ----
        if "kd" in kinds or "ks" in kinds:
            kd = opt["kd"] if "kd" in kinds else kd_fixed
            ks = opt["ks"] if "ks" in kinds else ks_fixed
            if energy_conserving:
                kd, ks = project_pair(dr, kd, ks, free_kd, free_ks)
            if "kd" in kinds:
                opt["kd"] = dr.maximum(kd, 0.0)
            if "ks" in kinds:
                opt["ks"] = dr.maximum(ks, 0.0)
        if "log_exponent" in kinds:
            opt["log_exponent"] = dr.clip(opt["log_exponent"], math.log(N_MIN), math.log(N_MAX))
    t_fit = time.perf_counter()

    # ---- The best parameters, as plain numbers ----
    vals = best[1]
    kd_f = np.where(np.array(free["kd"])[:, None], _rows(vals["kd"]), kd0) if "kd" in vals else kd0
    ks_f = np.where(np.array(free["ks"])[:, None], _rows(vals["ks"]), ks0) if "ks" in vals else ks0
    n_f = np.where(free["exponent"], np.exp(vals["log_exponent"]).reshape(-1), n0) if "log_exponent" in vals else n0
    scale_f = np.exp(_rows(vals["log_intensity"])) if fit_light else np.ones((len(sources), 3))
    # a material "influences the loss" when one of its free parameters had a non-zero gradient
    shape_grad = {k: (_rows(g).sum(axis=1) if k in ("kd", "ks") else g.reshape(-1))
                  for k, g in influences.items() if k != "log_intensity"}

    mats = {}
    for i, (sid, mat) in enumerate(zip(ids, desc.materials)):
        fitted = [p for p in ("kd", "ks", "exponent") if free[p][i]]
        seen = any(shape_grad[k][i] > 0 for k in shape_grad if free[k.replace("log_", "")][i])
        mats[sid] = {"bsdf": mat.bsdf, "mapping": mat.mapping, "fitted_params": fitted,
                     "mapped": _material_record(mat, kd0[i], ks0[i], n0[i]),
                     "fitted": _material_record(mat, kd_f[i], ks_f[i], n_f[i]),
                     "influences_loss": bool(seen) if fitted and influences else None,
                     "notes": notes.get(sid, [])}
    lights = {}
    if fit_light:
        for j, src in enumerate(sources):
            own = [light for light in desc.lights if light.source == src]
            lights[src] = {"points": len(own), "scale": [float(x) for x in scale_f[j]],
                           "mapped": [float(x) for x in own[0].intensity],
                           "fitted": [float(a * b) for a, b in zip(own[0].intensity, scale_f[j])]}

    settings = {"scene": loaded.label, "model": model.to_dict(), "params": list(params),
                "materials": materials, "start": [f"{s.target + '.' if s.target else ''}{s.name}="
                                                  + ",".join(f"{x:g}" for x in s.value) for s in starts],
                "iterations": iterations, "loss": loss_spec, "optimizer": "mi.ad.Adam",
                "learning_rates": {k: LEARNING_RATES[k] * learning_rate for k in kinds},
                "parameterisation": {"kd": "linear, projected >= 0", "ks": "linear, projected >= 0",
                                     "exponent": f"log: n = exp(u), u clipped to [ln {N_MIN:g}, ln {N_MAX:g}]",
                                     "intensity": "log scale of the mapped intensity"},
                "energy_conserving": energy_conserving, "spp": loaded.spp, "fit_spp": fit_spp, "seed": seed,
                "resolution": list(loaded.resolution), "unsupported": unsupported, "variant": mi.variant()}

    # ---- The fitted frame, through the film, measured as `localshade compare` would ----
    frame = render_with_parameters(loaded, model, kd_f, ks_f, n_f, scale_f if fit_light else None, seed=seed,
                                   unsupported=unsupported, fitted={"materials": {k: v["fitted"] for k, v in mats.items()},
                                                                    "lights": lights, "settings": settings})
    fitted_cmp = compare_frames(reference, frame)
    t_end = time.perf_counter()
    return FitResult(materials=mats, lights=lights, mapped=mapped_cmp, fitted=fitted_cmp, loss=curve,
                     best_iteration=best_it, settings=settings, departures=desc.departures, frame=frame,
                     mapped_frame=mapped_frame, reference=reference,
                     seconds={"reference": t_ref - t_start, "fit": t_fit - t_ref, "total": t_end - t_start})


def render_with_parameters(loaded: LoadedScene, model: LocalModel, kd, ks, exponent, light_scale=None, *,
                           seed: int = 0, unsupported: str = "error", fitted: dict | None = None) -> Frame:
    """The local render of ``loaded`` with per-shape Kd, Ks (S×3) and n (S) replaced.

    Everything else as :func:`localshade.local.render.render_local` (the same integrator, pass
    schedule, layers and provenance), plus ``light_scale`` (L×3, per light source, multiplying
    its intensity) and the provenance attribute ``fitted`` (JSON of ``fitted``).
    """
    import json

    import mitsuba as mi
    kd, ks = np.asarray(kd, np.float64).reshape(-1, 3), np.asarray(ks, np.float64).reshape(-1, 3)

    def replace_tables(integ):
        integ.kd_table = mi.Color3f(*(kd[:, c].tolist() for c in range(3)))
        integ.ks_table = mi.Color3f(*(ks[:, c].tolist() for c in range(3)))
        integ.exponent_table = mi.Float(np.asarray(exponent, np.float64).reshape(-1).tolist())
        if light_scale is not None:
            desc = integ.desc
            sources = list(dict.fromkeys(light.source for light in desc.lights))
            scale = np.asarray(light_scale, np.float64).reshape(-1, 3)
            desc.lights = [replace(light, intensity=tuple(float(a * b) for a, b in
                                                         zip(light.intensity, scale[sources.index(light.source)])))
                           for light in desc.lights]

    frame = render_local(loaded.scene, model, seed=seed, unsupported=unsupported, loaded=loaded,
                         before_render=replace_tables, renderer="local_phong (fitted parameters)")
    if fitted is not None:
        frame.attributes["fitted"] = json.dumps(fitted, sort_keys=True, default=str)
    return frame
