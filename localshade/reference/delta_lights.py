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
from localshade.local.film_bypass import wavefront_pixel  # noqa: E402
from localshade.local.render import pass_schedule, render_frame  # noqa: E402
from localshade.local.scene_import import light_source_id  # noqa: E402


def _is_delta(emitter) -> bool:
    return mi.has_flag(emitter.flags(), mi.EmitterFlags.Delta)


class DeltaLightsIntegrator(mi.SamplingIntegrator):
    """All delta emitters of the scene in one symbolic loop (see the module notes).

    With ``light_layers`` (default True), each emitter's contribution is also summed per pixel
    into a device buffer (indexed by emitter, channel and pixel, from inside the loop) instead
    of as film AOVs: 3 film channels per emitter would make the film, not the lights, the cost
    (a 256-light film of 771 channels compiled for 15 s).  At 1 spp every lane owns one pixel:
    it stores each emitter's value, 0 included, into an uncleared buffer (no clearing of
    ``n × 3 × H × W`` floats, no masked writes), and also sums the squares of those values in
    float64 (:math:`\\sum_e \\bar L_e^2`, for the variance; the pixel mean of a light is its one
    sample).  With several spp the samples are added atomically into a cleared buffer, which
    :meth:`render` divides by the pass's spp (a box filter gives every sample weight 1, as the
    film does).  Passes are combined on the device as ``render_frame`` combines the film's
    (:meth:`layers`): one pass is kept as it is; several are summed in float64 as they come, in
    pass order (weighted by their spp when :attr:`equal_passes` is False), so memory does not
    grow with the pass count.  The pixel of sample ``j`` is
    ``j // spp``: the order in which ``SamplingIntegrator::render`` lays out one wavefront
    (``tests/test_one_pass_reference.py`` checks every layer against the per-emitter renders).

    Shadow rays are traced with ``coherent=True``: all lanes of one loop iteration aim at the
    same emitter.  The flag is a traversal hint; the occlusion test and so every value are the
    same (bit for bit on the benchmark scene and every delta-lit test scene).
    """

    def __init__(self, props=None, *, light_layers: bool = True, equal_passes: bool = True):
        super().__init__(props if props is not None else mi.Properties())
        self.light_layers = bool(light_layers)
        #: whether the passes of a multi-pass render have equal spp (as ``render_frame`` decides)
        self.equal_passes = bool(equal_passes)
        self._count = 0
        self._buf = self._sq = None
        self._first = None           # (layers, squares) of the first pass
        self._acc = None             # float64 sum of the passes' layers from the second pass on
        self._passes = self._samples = 0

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
        self._buf = None
        if self.light_layers and self._count:
            size = self._count * 3 * w * h
            # at 1 spp the loop stores every element (0 where a light adds nothing): no clearing
            self._buf = dr.empty(mi.Float, size) if spp == 1 else dr.zeros(mi.Float, size)
        self._sq = None
        img = super().render(scene, sensor, seed, spp, develop, evaluate)
        if self._buf is not None:
            layers = self._buf * (1.0 / spp) if spp > 1 else self._buf
            self._buf = None
            self._add_pass(layers, spp)
        return img

    def _add_pass(self, layers, spp: int) -> None:
        """Keep one pass's layers (the first), or add them to the float64 sum of the passes."""
        def term(x, n):
            x = mi.Float64(x)
            return x if self.equal_passes else x * n
        if self._passes == 0:
            dr.eval(layers)
            self._first = (layers, self._sq, spp)
        else:
            if self._acc is None:
                first, _, n0 = self._first
                self._acc = term(first, n0)
                self._first = None
            self._acc = self._acc + term(layers, spp)
            dr.eval(self._acc)
        self._sq = None
        self._passes += 1
        self._samples += spp

    def layers(self):
        """``(layers, squares)`` of the passes rendered so far, or ``(None, None)``.

        ``layers``: ``n × 3 × H × W`` float32 values (emitter, channel, row, column), the
        passes' mean as ``render_frame`` makes the film's (float64 sum, divided by the pass count
        or, for unequal passes, weighted by the passes' spp and divided by their sum; then
        float32).  ``squares``: with one pass of 1 spp, the per-pixel float64
        :math:`\\sum_e \\bar L_e^2` summed by the render's kernel (a ``Vector3d``), else None.
        """
        if self._passes == 0:
            return None, None
        if self._passes == 1:
            layers, sq, _ = self._first
            return layers, sq
        div = self._passes if self.equal_passes else self._samples
        layers = mi.Float(self._acc / div)
        dr.eval(layers)
        return layers, None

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
            pixel = wavefront_pixel(dr.width(ray.o.x), self._spp)
            npix = self._npix
            one = self._spp == 1

        def body(i, L, m2, sq):
            e = dr.gather(mi.EmitterPtr, emitters, i, smooth)
            ds, spec = e.sample_direction(si, mi.Point2f(0.5), smooth)
            live = smooth & (ds.pdf != 0.0) & dr.any(mi.Color3f(spec) != 0.0)
            # BSDF first, so that no shadow ray is traced where the light contributes nothing
            # anyway (below the horizon, outside a spot's cone): V·f·I is unchanged
            f = bsdf.eval(ctx, si, si.to_local(ds.d), live)
            c = mi.Color3f(spec * f)
            live &= dr.any(c != 0.0)
            # every lane of one iteration traces towards the same light: coherent rays (a hint
            # to Embree's traversal; the occlusion test is the same)
            live &= ~scene.ray_test(si.spawn_ray_to(ds.p), True, live)
            c = dr.select(live, c, 0.0)
            if buf is not None:
                base = i * 3 * npix + pixel
                for ch in range(3):
                    if one:      # one sample per pixel: a plain store of every lane, 0 included
                        dr.scatter(buf, c[ch], base + ch * npix)
                    else:
                        dr.scatter_reduce(dr.ReduceOp.Add, buf, c[ch], base + ch * npix, live)
                if one:          # the light's pixel mean is c itself: its square, summed in float64
                    x = mi.Vector3d(c)
                    sq = sq + x * x
            return i + 1, L + c, m2 + c * c, sq

        state = (mi.UInt32(0), mi.Color3f(0.0), mi.Color3f(0.0), mi.Vector3d(0.0))
        _, L, m2, sq = dr.while_loop(state, lambda i, L, m2, sq: i < n, body,
                                     labels=("i", "L", "m2", "sq"), label="delta_lights")
        if buf is not None and one:
            dr.schedule(sq)      # evaluated by the render's own kernel, not recomputed later
            self._sq = sq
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
    schedule = pass_schedule(loaded.resolution, loaded.spp, sampler=loaded.sensor.sampler().class_name())
    integ = DeltaLightsIntegrator(light_layers=light_layers, equal_passes=len(set(schedule)) == 1)
    n = integ.prepare_for(loaded.scene)
    names = ["R", "G", "B", "A"] + integ.aov_names()
    f = render_frame(loaded, integ, seed=seed, progress=progress, channel_names=names, desc="reference (one pass)")
    rgb = f.rgb
    frame = Frame({})
    frame.set_layer("", np.concatenate([rgb, f.alpha[..., None]], axis=-1), ("R", "G", "B", "A"))
    m2 = f.layer("m2").astype(np.float64)
    h, w = rgb.shape[:2]
    layers, sq = integ.layers() if (light_layers and n) else (None, None)
    # a view of the device buffer on LLVM (no copy); a host copy on CUDA
    host = None if layers is None else np.asarray(layers, dtype=np.float32).reshape(n, 3, h, w)
    if host is not None or n <= 1:
        # sum over lights of E[L_e^2] - E[L_e]^2 (the per-emitter path's sum of variances)
        if host is None:
            sq = rgb.astype(np.float64) ** 2
        elif sq is not None:     # 1 spp: summed by the render's kernel (see DeltaLightsIntegrator)
            sq = np.stack([np.asarray(sq[ch], dtype=np.float64) for ch in range(3)], axis=-1).reshape(h, w, 3)
        else:                    # the pixel means are known only now: summed here, in float64
            acc = np.zeros(host.shape[1:], np.float64)
            for k in range(n):
                acc += np.square(host[k], dtype=np.float64)
            sq = np.moveaxis(acc, 0, -1)
        frame.set_layer("variance", np.maximum(m2 - sq, 0.0), ("R", "G", "B"))
    # without the per-light means the per-light variances are unknown: no variance layer
    if host is not None:
        for k, e in enumerate(loaded.scene.emitters()):
            name = light_layer_name(light_source_id(e, k))
            for ch, c in enumerate("RGB"):
                frame.channels[f"{name}.{c}"] = host[k, ch]
    return frame
