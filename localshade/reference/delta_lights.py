"""One-pass reference for scenes lit only by delta emitters (point, spot, directional).

Mitsuba's ``direct`` integrator picks *one* emitter per sample; the per-emitter audit path
(:func:`localshade.reference.direct.render_reference` with ``mode="per_light"``) removes that noise
by rendering each emitter alone and summing — one render per emitter.  For delta emitters the
emitter-sampling strategy of ``direct`` is deterministic for a given shading point (a delta
emitter's ``sample_direction`` ignores its 2-D sample, and its MIS weight is 1), and the BSDF
strategy can never hit a delta emitter, so the per-emitter sum is, per sample,

.. math::  L = L_e(x, ω_o) + \\sum_{e} V(x, y_e)\\, f_s(x, ω_o, ω_e)\\, \\frac{I_e(-ω_e)}{\\lVert x - y_e\\rVert^2}

with the emitter term exactly what ``Emitter::sample_direction`` returns (attenuation, spot
falloff, the directional irradiance).  :class:`DeltaLightsIntegrator` evaluates that sum in one
kernel with Mitsuba's own parts only — ``scene.ray_intersect``, ``si.bsdf().eval``,
``emitter.sample_direction`` gathered from ``scene.emitters_dr()`` by index inside a symbolic
``dr.while_loop`` and ``scene.ray_test`` for visibility (``si.spawn_ray_to(ds.p)``, as
``Scene::sample_emitter_direction`` tests it) — none of localshade's shading code.  The kernel
does not grow with the number of emitters (the loop is symbolic), so a 256-light reference costs
far less than 256 renders.

AOVs: ``m2.R/G/B`` = :math:`\\sum_e L_e^2` (the per-light second moments, summed) and one
``light_<k>.R/G/B`` triple per emitter (read from a :func:`drjit.alloc_local` buffer the loop
writes by emitter index).  :func:`render_one_pass` turns them into the same Frame as the
per-emitter sum: beauty, ``variance`` (the sum of the lights' per-sample variances,
:math:`\\sum_e E[L_e^2] - E[L_e]^2`) and ``light_<id>`` layers.
"""
from __future__ import annotations

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402
import numpy as np  # noqa: E402

from localshade.errors import UnsupportedError  # noqa: E402
from localshade.io.frame import Frame  # noqa: E402
from localshade.local.render import render_frame  # noqa: E402
from localshade.local.scene_import import light_source_id  # noqa: E402


def _is_delta(emitter) -> bool:
    return mi.has_flag(emitter.flags(), mi.EmitterFlags.Delta)


class DeltaLightsIntegrator(mi.SamplingIntegrator):
    """All delta emitters of the scene in one symbolic loop (see the module notes).

    ``light_layers`` (default True) adds one ``light_<k>`` AOV triple per emitter.
    """

    def __init__(self, props=None, *, light_layers: bool = True):
        super().__init__(props if props is not None else mi.Properties())
        self.light_layers = bool(light_layers)
        self._count = 0

    def prepare_for(self, scene) -> int:
        emitters = list(scene.emitters())
        bad = [e for e in emitters if not _is_delta(e)]
        if bad:
            raise UnsupportedError(str(bad[0].id() or bad[0].class_name()),
                                   "the one-pass reference handles delta emitters only (point, spot, "
                                   "directional); use --mode per_light or joint")
        self._count = len(emitters)
        return self._count

    def aov_names(self):
        names = ["m2.R", "m2.G", "m2.B"]
        if self.light_layers:
            for k in range(self._count):
                names += [f"light_{k}.R", f"light_{k}.G", f"light_{k}.B"]
        return names

    def sample(self, scene, sampler, ray, medium=None, active=True):
        active = mi.Bool(active)
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True, active=active)
        hit = active & si.is_valid()
        bsdf = si.bsdf(ray)
        ctx = mi.BSDFContext()
        smooth = hit & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        emitters = scene.emitters_dr()
        n = self._count
        buf = dr.alloc_local(mi.Color3f, n, mi.Color3f(0.0)) if (self.light_layers and n) else None

        def cond(i, L, m2, *_):
            return i < n

        def body(i, L, m2, *rest):
            e = dr.gather(mi.EmitterPtr, emitters, i, smooth)
            ds, spec = e.sample_direction(si, mi.Point2f(0.5), smooth)
            live = smooth & (ds.pdf != 0.0) & dr.any(mi.Color3f(spec) != 0.0)
            live &= ~scene.ray_test(si.spawn_ray_to(ds.p), live)
            f = bsdf.eval(ctx, si, si.to_local(ds.d), live)
            c = dr.select(live, mi.Color3f(spec * f), 0.0)
            L = L + c
            m2 = m2 + c * c
            if rest:
                rest[0][i] = c
            return (i + 1, L, m2, *rest)

        state = (mi.UInt32(0), mi.Color3f(0.0), mi.Color3f(0.0)) + ((buf,) if buf is not None else ())
        state = dr.while_loop(state, cond, body, labels=("i", "L", "m2") + (("buf",) if buf is not None else ()),
                              label="delta_lights")
        L, m2 = state[1], state[2]
        aovs = [*m2]
        if buf is not None:
            out = state[3]
            for k in range(n):
                aovs += [*out[k]]
        return mi.Spectrum(L), hit, aovs


def render_one_pass(loaded, *, seed: int = 0, progress: bool = False, light_layers: bool = True) -> Frame:
    """The per-emitter ``direct`` sum of ``loaded``, in one render (see the module notes).

    Returns a Frame with the channels of the per-emitter path: beauty ``R,G,B,A``, ``variance``
    (omitted when ``light_layers`` is off and there are several emitters: it needs the per-light
    means) and, with ``light_layers``, one ``light_<id>`` layer per emitter (ids as
    :func:`~localshade.local.scene_import.light_source_id`).  Raises :class:`UnsupportedError`
    when an emitter is not a delta emitter.
    """
    from localshade.local.integrator import light_layer_name
    integ = DeltaLightsIntegrator(light_layers=light_layers)
    n = integ.prepare_for(loaded.scene)
    names = ["R", "G", "B", "A"] + integ.aov_names()
    f = render_frame(loaded, integ, seed=seed, progress=progress, channel_names=names, desc="reference (one pass)")
    rgb = f.rgb
    frame = Frame({})
    frame.set_layer("", np.concatenate([rgb, f.alpha[..., None]], axis=-1), ("R", "G", "B", "A"))
    m2 = f.layer("m2").astype(np.float64)
    if light_layers or n <= 1:
        # sum over lights of E[L_e^2] - E[L_e]^2 (the per-emitter path's sum of variances)
        sq = rgb.astype(np.float64) ** 2 if n <= 1 else sum(
            f.layer(f"light_{k}").astype(np.float64) ** 2 for k in range(n))
        frame.set_layer("variance", np.maximum(m2 - sq, 0.0), ("R", "G", "B"))
    # without the per-light means the per-light variances are unknown: no variance layer
    if light_layers:
        for k, e in enumerate(loaded.scene.emitters()):
            frame.set_layer(light_layer_name(light_source_id(e, k)), f.layer(f"light_{k}"), ("R", "G", "B"))
    return frame
