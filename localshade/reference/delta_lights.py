"""One-pass reference for scenes lit only by delta emitters (point, spot, directional).

Mitsuba's ``direct`` integrator picks *one* emitter per sample; the per-emitter audit path
(:func:`localshade.reference.direct.render_reference` with ``mode="per_light"``) removes that noise
by rendering each emitter alone and summing — one render per emitter.  For delta emitters the
emitter-sampling strategy of ``direct`` is deterministic for a given shading point (a delta
emitter's ``sample_direction`` ignores its 2-D sample, and its MIS weight is 1), and the BSDF
strategy can never hit a delta emitter (nor can a camera ray: a delta-lit scene has no visible
emitter), so the per-emitter sum is, per sample,

.. math::  L = \\sum_{e} V(x, y_e)\\, f_s(x, ω_o, ω_e)\\, \\frac{I_e(-ω_e)}{\\lVert x - y_e\\rVert^2}

with the emitter term exactly what ``Emitter::sample_direction`` returns (attenuation, spot
falloff, the directional irradiance).  :class:`DeltaLightsIntegrator` evaluates that sum in one
kernel with Mitsuba's own parts only — ``scene.ray_intersect``, ``si.bsdf().eval``,
``emitter.sample_direction`` gathered from ``scene.emitters_dr()`` by index inside a symbolic
``dr.while_loop`` and ``scene.ray_test`` for visibility (``si.spawn_ray_to(ds.p)``, as
``Scene::sample_emitter_direction`` tests it) — none of localshade's shading code.  The kernel
does not grow with the number of emitters (the loop is symbolic): one render instead of one per
emitter.  The shadow ray is traced only where ``f_s · I_e`` is non-zero (it could not change the
value elsewhere).

AOVs: ``m2.R/G/B`` = :math:`\\sum_e L_e^2` (the per-light second moments, summed); each
emitter's own image is summed per pixel into a device buffer by the loop (see
:class:`DeltaLightsIntegrator`).  :func:`render_one_pass` turns them into the same Frame as the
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

    With ``light_layers`` (default True), each emitter's contribution is also summed per pixel
    into a device buffer (``scatter_reduce`` from inside the loop, indexed by emitter and pixel)
    instead of as film AOVs: 3 film channels per emitter would make the film, not the lights,
    the cost (a 256-light film of 771 channels compiled for 15 s).  :meth:`render` divides it by
    the pass's spp (a box filter gives every sample weight 1, as the film does) and appends it
    to :attr:`pass_layers` (``n × 3 × H × W`` float32, per pass).  The pixel of sample ``j`` is
    ``j // spp``: the order in which ``SamplingIntegrator::render`` lays out one wavefront
    (``tests/test_one_pass_reference.py`` checks every layer against the per-emitter renders).
    """

    def __init__(self, props=None, *, light_layers: bool = True):
        super().__init__(props if props is not None else mi.Properties())
        self.light_layers = bool(light_layers)
        self._count = 0
        self._buf = None
        self.pass_layers: list = []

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
        return ["m2.R", "m2.G", "m2.B"]

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        s = sensor if isinstance(sensor, mi.Sensor) else scene.sensors()[int(sensor)]
        film = s.film()
        if film.sample_border() or not film.rfilter().is_box_filter():
            raise UnsupportedError(str(film.id() or "film"), "the one-pass reference needs a box filter "
                                                             "and no sample border")
        spp = int(spp) if spp else int(s.sampler().sample_count())
        w, h = (int(x) for x in film.crop_size())
        self._npix, self._spp = w * h, spp
        self._buf = dr.zeros(mi.Float, self._count * 3 * w * h) if (self.light_layers and self._count) else None
        img = super().render(scene, sensor, seed, spp, develop, evaluate)
        if self._buf is not None:
            layers = self._buf * (1.0 / spp) if spp > 1 else self._buf
            self.pass_layers.append(np.array(layers, dtype=np.float32).reshape(self._count, 3, h, w))
            self._buf = None
        return img

    def sample(self, scene, sampler, ray, medium=None, active=True):
        active = mi.Bool(active)
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True, active=active)
        hit = active & si.is_valid()
        bsdf = si.bsdf(ray)
        ctx = mi.BSDFContext()
        smooth = hit & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        emitters = scene.emitters_dr()
        n = self._count
        buf = self._buf
        if buf is not None:
            pixel = dr.arange(mi.UInt32, dr.width(ray.o.x)) // self._spp
            npix = self._npix
            one = self._spp == 1

        def body(i, L, m2):
            e = dr.gather(mi.EmitterPtr, emitters, i, smooth)
            ds, spec = e.sample_direction(si, mi.Point2f(0.5), smooth)
            live = smooth & (ds.pdf != 0.0) & dr.any(mi.Color3f(spec) != 0.0)
            # BSDF first, so that no shadow ray is traced where the light contributes nothing
            # anyway (below the horizon, outside a spot's cone): V·f·I is unchanged
            f = bsdf.eval(ctx, si, si.to_local(ds.d), live)
            c = mi.Color3f(spec * f)
            live &= dr.any(c != 0.0)
            live &= ~scene.ray_test(si.spawn_ray_to(ds.p), live)
            c = dr.select(live, c, 0.0)
            if buf is not None:
                base = i * 3 * npix + pixel
                for ch in range(3):      # one sample per pixel: a plain store, no atomic add
                    if one:
                        dr.scatter(buf, c[ch], base + ch * npix, live)
                    else:
                        dr.scatter_reduce(dr.ReduceOp.Add, buf, c[ch], base + ch * npix, live)
            return i + 1, L + c, m2 + c * c

        _, L, m2 = dr.while_loop((mi.UInt32(0), mi.Color3f(0.0), mi.Color3f(0.0)),
                                 lambda i, L, m2: i < n, body, labels=("i", "L", "m2"), label="delta_lights")
        return mi.Spectrum(L), hit, [*m2]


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
    layers = None
    if light_layers and n:
        # passes averaged as render_frame averages them (float64, then float32)
        passes = integ.pass_layers
        layers = passes[0] if len(passes) == 1 else (
            sum(p.astype(np.float64) for p in passes) / len(passes)).astype(np.float32)
    if layers is not None or n <= 1:
        # sum over lights of E[L_e^2] - E[L_e]^2 (the per-emitter path's sum of variances)
        if layers is None:
            sq = rgb.astype(np.float64) ** 2
        else:
            sq = np.zeros(layers.shape[1:], np.float64)
            for k in range(n):
                sq += np.square(layers[k], dtype=np.float64)
            sq = np.moveaxis(sq, 0, -1)
        frame.set_layer("variance", np.maximum(m2 - sq, 0.0), ("R", "G", "B"))
    # without the per-light means the per-light variances are unknown: no variance layer
    if layers is not None:
        for k, e in enumerate(loaded.scene.emitters()):
            name = light_layer_name(light_source_id(e, k))
            for ch, c in enumerate("RGB"):
                frame.channels[f"{name}.{c}"] = layers[k, ch]
    return frame
