"""The ``local_phong`` integrator's 1-spp film bypass: Mitsuba's film develop, reproduced.

At one sample per pixel with a box filter every pixel receives one sample of weight 1, so
Mitsuba's ``HDRFilm`` stores ``0 + v`` (an atomic add into cleared storage) and develops
``(0 + v) / 1``.  :func:`developed_channels` computes those values straight from the sampling
kernel — the camera rays exactly as ``SamplingIntegrator::render`` + ``render_sample`` make
them, then the integrator's ``sample`` — and skips one atomic add per channel per sample, the
clearing of the film storage and the develop pass, which for the 23+ channels of a local render
cost more than the shading.  Bit-identical to the film (tested); :func:`applies` says where.
"""
from __future__ import annotations

import re

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402


def applies(sensor, spp) -> bool:
    """True where :func:`developed_channels` reproduces Mitsuba's film bit for bit: 1 spp, a JIT
    RGB variant (``llvm_*`` or ``cuda_*``: both run the same wavefront ``SamplingIntegrator::render``),
    an ``hdrfilm`` with a box filter, no border, RGB(A) pixels."""
    film = sensor.film()
    n = int(spp) if spp else int(sensor.sampler().sample_count())
    return (n == 1 and dr.is_jit_v(mi.Float) and mi.is_rgb
            and film.class_name() == "HDRFilm" and film.rfilter().is_box_filter()
            and not film.sample_border()
            and not mi.has_flag(film.flags(), mi.FilmFlags.Special)
            and re.search(r"pixel_format = rgba?,", str(film)) is not None)


#: the smallest normal float32: anything smaller in magnitude is written as 0
MIN_NORMAL = 1.17549435e-38


def wavefront_pixel(n: int, spp: int):
    """The pixel of each of the ``n`` lanes of a render wavefront, as ``SamplingIntegrator::render``
    lays one out: the samples of a pixel are consecutive lanes, so lane ``i`` belongs to pixel
    ``i // spp`` (row-major inside the film's crop window).  ``spp`` enters as an opaque value:
    another sample count compiles nothing.  Shared by :func:`camera_rays` and by integrators that
    keep per-pixel values from inside ``sample`` (``local_phong.collect_primary``, the one-pass
    reference's light layers)."""
    idx = dr.arange(mi.UInt32, n)
    return idx // dr.opaque(mi.UInt32, spp) if spp > 1 else idx


def camera_rays(sensor, sampler, *, spp: int):
    """The camera rays of a render of ``spp`` samples per pixel, sample ``i`` of pixel ``i // spp``
    (row-major, inside the film's crop window), as Mitsuba's ``SamplingIntegrator::render`` and
    ``render_sample`` make them with the (already seeded) ``sampler``: ``(ray, weight)``.

    Shared by the 1-spp film bypass and :mod:`~localshade.local.primary`, whose coverage, Z and
    Cryptomatte ids must come from the render's own samples.
    """
    film = sensor.film()
    size = film.crop_size()
    width = int(size[0])
    idx = wavefront_pixel(width * int(size[1]) * spp, spp)
    row = idx // width
    pixel = mi.Vector2u(idx - row * width, row) + mi.Vector2u(film.crop_offset())
    scale = mi.ScalarVector2f(1.0) / mi.ScalarVector2f(size)
    offset = -mi.ScalarVector2f(film.crop_offset()) * scale
    sample_pos = mi.Vector2f(pixel) + sampler.next_2d(True)
    aperture = sampler.next_2d(True) if sensor.needs_aperture_sample() else mi.Point2f(0.5)
    time = mi.Float(sensor.shutter_open())
    if sensor.shutter_open_time() > 0.0:
        time += sampler.next_1d(True) * sensor.shutter_open_time()
    ray, weight = sensor.sample_ray_differential(time, 0.0, dr.fma(sample_pos, scale, offset), aperture)
    if ray.has_differentials:
        ray.scale_differential(1.0)
    return ray, weight


def developed_channels(integrator, scene, sensor, seed) -> list:
    """Mitsuba's ``SamplingIntegrator::render`` + ``render_sample`` + ``HDRFilm::develop`` for
    one sample per pixel and a box filter: the developed value of every film channel
    (``R, G, B, [A]``, then ``integrator.aov_names()``), each a ``mi.Float`` of W×H values.

    Sample ``i`` is pixel ``i`` (row-major, inside the film's crop window), seeded as Mitsuba
    seeds it, so the rays and values are Mitsuba's own.  The film would develop ``0 + v``: that
    is ``v`` except that ``-0`` becomes ``+0``, which the ``select`` below reproduces.
    """
    film, sampler = sensor.film(), sensor.sampler()
    sampler.set_sample_count(1)
    film.prepare(integrator.aov_names())
    size = film.crop_size()
    width, height = int(size[0]), int(size[1])
    n = width * height
    sampler.set_samples_per_wavefront(1)
    sampler.seed(seed, n)

    ray, ray_weight = camera_rays(sensor, sampler, spp=1)

    # ---- Sample, then the film's channels R, G, B, [A], AOVs (the weight is 1) ----
    L, valid, aovs = integrator.sample(scene, sampler, ray, None, True)
    rgb = mi.Color3f(ray_weight * L)
    channels = [rgb[0], rgb[1], rgb[2]]
    if mi.has_flag(film.flags(), mi.FilmFlags.Alpha):
        channels.append(dr.select(valid, mi.Float(1.0), mi.Float(0.0)))
    channels += aovs
    developed = []
    for value in channels:
        value = mi.Float(value)
        if dr.width(value) != n:                                 # a literal: one value per pixel
            value = value + dr.zeros(mi.Float, n)
        # -0 -> +0 (as the film's 0 + v) and denormals -> 0: whether a denormal survives depends
        # on the flush-to-zero mode of the thread that ran the kernel (a process with another
        # thread count gave another image); see localshade.local.render.flush_denormals
        developed.append(dr.select(dr.abs(value) < MIN_NORMAL, 0.0, value))
    return developed
