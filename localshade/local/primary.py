"""Primary visibility per sample: coverage, nearest depth and object/material ids of every pixel.

A local render's film averages its AOVs over a pixel's samples, which is right for radiance but
not for data a compositor reads: the fraction of samples that hit (``A``), the nearest depth
(``Z``) and which objects a pixel shows (Cryptomatte).  :func:`primary_samples` recomputes the
camera rays of a render *sample for sample* — the same sensor, sampler, seed and pass schedule as
:func:`localshade.local.render.render_frame`, the ray generation of Mitsuba's
``SamplingIntegrator::render`` / ``render_sample`` (pixel ``i // spp``, then ``next_2d`` for the
position, an aperture sample where the sensor needs one, a time sample where the shutter is
open) and the same coherent scene traversal as ``scene.ray_intersect(..., coherent=True)`` — and keeps, per pixel, what the
film cannot average:

* ``hits``: number of samples that hit a shape (coverage = ``hits / spp``);
* ``z_near``: the smallest camera-space depth of a hitting sample (OpenEXR's ``Z``: the
  z-coordinate in camera space, the distance to the plane through the point, not to the point;
  ``inf`` where nothing was hit);
* ``objects`` / ``materials``: sparse sample counts per (pixel, shape) and (pixel, BSDF).

The test suite checks the registration: the mean ray length of the hitting samples equals the
integrator's own (film-averaged) ``depth.Z`` to float rounding.

Only primary rays are traced (no shading): it costs a fraction of the local render.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from localshade.scene.loading import LoadedScene


@dataclass
class PrimarySamples:
    """Per-pixel statistics of a render's camera samples (box filter: every sample weighs 1)."""

    width: int
    height: int
    spp: int
    #: samples that hit a shape, per pixel (H×W int64; bool for a 1-spp render read off its film)
    hits: np.ndarray
    #: nearest camera-space z of a hitting sample (H×W float32, ``inf`` where none hit)
    z_near: np.ndarray
    #: ray length ``t`` summed over hitting samples (H×W float64; the registration check)
    t_sum: np.ndarray
    #: shape names in ``scene.shapes()`` order, and the BSDF name of each shape
    object_names: list[str]
    material_names: list[str]
    #: index into ``material_names`` for every shape
    shape_material: np.ndarray
    #: sparse counts: (pixel index, shape index, samples) and (pixel index, material index, samples)
    objects: tuple[np.ndarray, np.ndarray, np.ndarray]
    materials: tuple[np.ndarray, np.ndarray, np.ndarray]

    @property
    def coverage(self) -> np.ndarray:
        """Fraction of the pixel's samples that hit a shape, H×W float32."""
        if self.spp == 1:
            return self.hits.astype(np.float32)
        return (self.hits / float(self.spp)).astype(np.float32)


def shape_names(scene) -> tuple[list[str], list[str], np.ndarray]:
    """Object names (shape ids), material names (BSDF ids) and the material index per shape.

    Unnamed shapes are ``shape<i>`` (as :mod:`~localshade.local.mesh_import` names them); an
    unnamed BSDF is ``<shape name>.bsdf`` (a BSDF nested in one shape belongs to it alone), and
    shapes that reference one named BSDF share its name, so they share a material matte.
    """
    objects, materials, index = [], [], []
    for i, sh in enumerate(scene.shapes()):
        name = sh.id() or f"shape{i}"
        objects.append(name)
        bsdf = sh.bsdf()
        bid = (bsdf.id() if bsdf is not None else "") or f"{name}.bsdf"
        if bid not in materials:
            materials.append(bid)
        index.append(materials.index(bid))
    return objects, materials, np.asarray(index, dtype=np.int64)


def world_to_camera(sensor) -> np.ndarray:
    """The 4×4 world → camera matrix (column vectors) in OpenEXR's / RenderMan's camera space.

    OpenEXR's ``worldToCamera`` standard attribute: left-handed, +x right, +y up, +z the viewing
    direction.  Mitsuba's camera frame has +x to the *left* (``look_at`` builds
    ``[left, up, dir]``), so its x axis is negated.
    """
    to_world = np.array(sensor.world_transform().matrix, dtype=np.float64).reshape(-1, 4, 4)[0]
    return np.diag([-1.0, 1.0, 1.0, 1.0]) @ np.linalg.inv(to_world)


def camera_z(x, y, z, row):
    """Camera-space z of the points ``(x, y, z)``: ``row`` (row 2 of :func:`world_to_camera`;
    Python floats or opaque ``mi.Float``) applied as ``r0·x + r1·y + r2·z + r3``, in this order
    (float32; Dr.Jit fuses nothing into an FMA), so every path that makes ``Z`` rounds alike."""
    return row[0] * x + row[1] * y + row[2] * z + row[3]


def camera_to_ndc(sensor, cam: np.ndarray | None = None) -> np.ndarray:
    """The 4×4 camera → NDC projection (column vectors; divide by w) of a Mitsuba sensor.

    NDC as OpenEXR's ``worldToNDC`` (and RenderMan): (0, 0) is the top-left and (1, 1) the
    bottom-right corner of the display window, +y down; NDC z is 0 at the near and 1 at the far
    clip plane.  Read off Mitsuba's own rays (central aperture sample) at three film positions,
    so field of view, aspect ratio and principal-point offsets are Mitsuba's (the three rays in
    one launch).  ``cam``: :func:`world_to_camera` of ``sensor``, when the caller has it.
    """
    import drjit as dr
    import mitsuba as mi
    cam = world_to_camera(sensor) if cam is None else cam
    pts = [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75)]
    ray, _ = sensor.sample_ray(0.0, 0.0, mi.Point2f([u for u, _ in pts], [v for _, v in pts]), mi.Point2f(0.5, 0.5))
    dr.eval(ray.o, ray.d)
    # (a component the same for every ray, e.g. an orthographic direction, has one value)
    o_all = [np.broadcast_to(np.array(c, dtype=np.float32), (len(pts),)) for c in ray.o]
    d_all = [np.broadcast_to(np.array(c, dtype=np.float32), (len(pts),)) for c in ray.d]
    rows = []
    for k in range(len(pts)):
        o = np.array([o_all[0][k], o_all[1][k], o_all[2][k], 1.0])
        d = np.array([d_all[0][k], d_all[1][k], d_all[2][k], 0.0])
        rows.append(((cam @ o)[:3], (cam @ d)[:3]))
    params = mi.traverse(sensor)
    near = float(params["near_clip"]) if "near_clip" in params else 1e-2
    far = float(params["far_clip"]) if "far_clip" in params else 1e4
    zs = (far / (far - near), -near * far / (far - near))        # z_ndc = a + b / z_cam
    perspective = "Orthographic" not in sensor.class_name()
    # u = ku * s + cu, v = kv * r + cv, with s = x/z, r = y/z (perspective) or s = x, r = y
    if perspective:
        s = [d[0] / d[2] for _, d in rows]
        r = [d[1] / d[2] for _, d in rows]
    else:
        s = [o[0] for o, _ in rows]
        r = [o[1] for o, _ in rows]
    ku = (pts[1][0] - pts[0][0]) / (s[1] - s[0])
    cu = pts[0][0] - ku * s[0]
    kv = (pts[2][1] - pts[0][1]) / (r[2] - r[0])
    cv = pts[0][1] - kv * r[0]
    if perspective:
        return np.array([[ku, 0, cu, 0], [0, kv, cv, 0], [0, 0, zs[0], zs[1]], [0, 0, 1, 0]], dtype=np.float64)
    # orthographic: w = 1; NDC z linear in camera z between the clip planes
    return np.array([[ku, 0, 0, cu], [0, kv, 0, cv], [0, 0, 1 / (far - near), -near / (far - near)],
                     [0, 0, 0, 1]], dtype=np.float64)


def _pass_samples(loaded: LoadedScene, *, seed: int, spp: int, lookup, cam_z_row, ids: bool):
    """One pass of ``spp`` samples per pixel.

    Returns per-pixel hit counts, nearest camera z and summed ray length (reduced on the device,
    one value per pixel), and with ``ids`` the shape index of every sample (npix × spp, -1 = miss).
    """
    import drjit as dr
    import mitsuba as mi
    sensor = loaded.sensor
    film = sensor.film()
    sampler = sensor.sampler().clone()
    size = film.crop_size()
    width, height = int(size[0]), int(size[1])
    n = width * height * spp
    sampler.set_sample_count(spp)
    sampler.set_samples_per_wavefront(spp)
    sampler.seed(seed, n)

    # ---- the render's own camera rays (SamplingIntegrator::render / render_sample) ----
    from localshade.local.film_bypass import camera_rays
    ray, _ = camera_rays(sensor, sampler, spp=spp)

    # ---- Primary visibility: the integrator's traversal (coherent), without the surface
    # interaction it also computes (same hits and t; the point is o + t·d) ----
    pi = loaded.scene.ray_intersect_preliminary(ray, coherent=True, active=True)
    hit = pi.is_valid()
    p = ray(pi.t)
    z = dr.select(hit, camera_z(p.x, p.y, p.z, [float(x) for x in cam_z_row]), dr.inf)
    t = dr.select(hit, pi.t, 0.0)
    shape = None
    if ids:
        reg = dr.reinterpret_array(mi.UInt32, pi.shape)
        shape = dr.select(hit, mi.Int32(dr.gather(mi.UInt32, lookup, reg, hit)), -1)
    # the per-sample values in one kernel: each block reduction evaluates its input on its own,
    # which traced every camera ray three times (3 × 140 ms at 1024², 16 spp)
    dr.eval(hit, z, t, shape)
    hits = dr.block_sum(mi.UInt32(dr.select(hit, 1, 0)), spp)
    z_near = dr.block_reduce(dr.ReduceOp.Min, z, spp)
    t_sum = dr.block_sum(mi.Float64(t), spp)        # summed in float64
    dr.eval(hits, z_near, t_sum)
    if ids:
        shape = np.array(shape, dtype=np.int32).reshape(height * width, spp)
    return (np.array(hits, dtype=np.int64), np.array(z_near, dtype=np.float32),
            np.array(t_sum, dtype=np.float64), shape)


def _count_ids(shape: np.ndarray, n_ids: int):
    """Sparse (key = pixel·n_ids + id, samples) of a npix × spp array of ids (-1 = miss)."""
    npix, spp = shape.shape
    srt = np.sort(shape, axis=1).reshape(-1)
    start = np.ones(srt.shape, bool)
    start[1:] = srt[1:] != srt[:-1]
    start[::spp] = True                                   # a new pixel starts a new run
    first = np.flatnonzero(start)
    counts = np.diff(np.append(first, srt.size))
    ids = srt[first].astype(np.int64)
    keep = ids >= 0
    return (first[keep] // spp) * n_ids + ids[keep], counts[keep]


def _merge(parts: list[tuple[np.ndarray, np.ndarray]], n_ids: int):
    """Sum sparse (key, count) parts; return (pixel, id, count) sorted by pixel then id."""
    keys = np.concatenate([k for k, _ in parts]) if parts else np.zeros(0, np.int64)
    counts = np.concatenate([c for _, c in parts]) if parts else np.zeros(0, np.int64)
    uniq, inv = np.unique(keys, return_inverse=True)
    total = np.bincount(inv, weights=counts, minlength=len(uniq)).astype(np.int64)
    n = max(n_ids, 1)
    return uniq // n, uniq % n, total


def primary_samples(loaded: LoadedScene, *, seed: int, schedule: list[int], seed_stride: int,
                    ids: bool = True) -> PrimarySamples:
    """Trace the camera samples of a render of ``loaded``: pass ``i`` has ``schedule[i]`` samples
    per pixel and seed ``seed + i·seed_stride`` (:func:`localshade.local.render.pass_schedule`
    and ``PASS_SEED_STRIDE``; passed in, since that module calls this one).  See the module
    docstring.  ``ids=False`` skips the per-(pixel, id) counts (``objects``/``materials`` empty).
    """
    import drjit as dr
    import mitsuba as mi

    scene = loaded.scene
    objects, materials, shape_mat = shape_names(scene)
    reg_ids = [int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(sh)))[0]) for sh in scene.shapes()]
    table = np.zeros(max(reg_ids) + 1 if reg_ids else 1, dtype=np.uint32)
    for i, r in enumerate(reg_ids):
        table[r] = i
    lookup = mi.UInt32(table)
    cam_z_row = world_to_camera(loaded.sensor)[2]
    w, h = loaded.resolution
    npix = w * h
    hits = np.zeros(npix, np.int64)
    z_near = np.full(npix, np.inf, np.float32)
    t_sum = np.zeros(npix, np.float64)
    obj_parts, mat_parts = [], []
    n_obj, n_mat = max(len(objects), 1), max(len(materials), 1)
    for i, spp in enumerate(schedule):
        n_hit, z, t, shape = _pass_samples(loaded, seed=seed + i * seed_stride, spp=spp, lookup=lookup,
                                           cam_z_row=cam_z_row, ids=ids)
        hits += n_hit
        z_near = np.minimum(z_near, z)
        t_sum += t
        if ids:
            obj_parts.append(_count_ids(shape, n_obj))
            mat_ids = np.where(shape >= 0, shape_mat[np.maximum(shape, 0)], -1)
            mat_parts.append(_count_ids(mat_ids, n_mat))
    total = sum(schedule)
    return PrimarySamples(width=w, height=h, spp=total, hits=hits.reshape(h, w),
                          z_near=z_near.reshape(h, w), t_sum=t_sum.reshape(h, w),
                          object_names=objects, material_names=materials, shape_material=shape_mat,
                          objects=_merge(obj_parts, n_obj), materials=_merge(mat_parts, n_mat))


def from_render(hits, z_near, t_sum, *, width: int, height: int, spp: int) -> PrimarySamples:
    """:class:`PrimarySamples` (no id counts) from the per-pixel values a render collected itself
    (``local_phong.collect_primary`` / ``take_primary``): the render's own samples, so the same
    values as :func:`primary_samples` with ``ids=False``."""
    return _without_ids(width, height, spp, hits=np.asarray(hits, np.int64).reshape(height, width),
                        z_near=np.asarray(z_near, np.float32).reshape(height, width),
                        t_sum=np.asarray(t_sum, np.float64).reshape(height, width))


def _without_ids(width: int, height: int, spp: int, *, hits, z_near, t_sum) -> PrimarySamples:
    """:class:`PrimarySamples` with no object/material counts."""
    empty = (np.zeros(0, np.int64),) * 3
    return PrimarySamples(width=width, height=height, spp=spp, hits=hits, z_near=z_near, t_sum=t_sum,
                          object_names=[], material_names=[], shape_material=np.zeros(0, np.int64),
                          objects=empty, materials=empty)


#: ``Z`` where no sample of the pixel hit a surface: Blender Cycles' value for its depth pass
#: (``film_get_pass_pixel_depth``: no hit → 1e10), far beyond any scene, finite so that filters
#: and merges stay finite (``inf`` would turn a blur into NaN)
BACKGROUND_DEPTH = 1e10


#: fraction of pixels allowed to disagree with the render (a ray exactly on a silhouette that
#: another kernel's rounding sends the other way); more means the passes are not the same samples
MAX_MISMATCH_FRACTION = 1e-3


def check_registered(ps: PrimarySamples, depth_t: np.ndarray, *, label: str = "<scene>") -> int:
    """Refuse to use ``ps`` unless its samples are the render's: per pixel, the mean ray length of
    the hitting samples (0 for a miss) must equal the integrator's film-averaged ``depth.Z``.

    Returns the number of disagreeing pixels (0 on the CPU variant in every test); raises
    RuntimeError when more than :data:`MAX_MISMATCH_FRACTION` of the pixels disagree.
    """
    mine = ps.t_sum / ps.spp
    scale = max(float(np.max(np.abs(depth_t), initial=0.0)), 1.0)
    bad = ~(np.abs(mine - depth_t) <= 1e-5 * scale)
    n_bad = int(bad.sum())
    if n_bad > MAX_MISMATCH_FRACTION * bad.size:
        err = float(np.max(np.abs(mine - depth_t)))
        raise RuntimeError(f"{label}: the primary-visibility pass does not reproduce the render's samples "
                           f"({n_bad} of {bad.size} pixels differ, max |mean t - depth| = {err:.3g}); "
                           "coverage, Z and mattes would be wrong")
    return n_bad


def finish_frame(frame, ps: PrimarySamples | None, sensor, *, cam: np.ndarray | None = None) -> None:
    """Replace the film-averaged ``A``, ``N``, ``P`` by compositing values and add ``Z`` and the
    camera matrices (see ``docs/exr-layers.md``).

    ``ps`` None: the frame's ``A`` and ``Z`` are already these values (:func:`one_sample_planes`
    made them in the render kernel); only the attributes are added.  ``cam``:
    :func:`world_to_camera` of ``sensor``, when the caller has it.
    """
    if ps is not None:
        _compositing_planes(frame, ps)
    cam = world_to_camera(sensor) if cam is None else cam
    ndc = camera_to_ndc(sensor, cam) @ cam
    # Imath's M44f multiplies row vectors (p' = p·M): the transpose of the column-vector matrix
    frame.attributes["worldToCamera"] = cam.T.astype(np.float32).tolist()
    frame.attributes["worldToNDC"] = ndc.T.astype(np.float32).tolist()
    frame.attributes["alpha"] = ("A = fraction of the pixel's samples that hit a surface (0 where only the "
                                 "environment is seen; its radiance stays in R,G,B and emission)")
    frame.attributes["depth"] = (f"Z = nearest camera-space z of the pixel's hitting samples (scene units); "
                                 f"{BACKGROUND_DEPTH:g} where none hit")


def _compositing_planes(frame, ps: PrimarySamples) -> None:
    """``A``, ``Z`` from ``ps``; ``N`` renormalised and ``P`` the mean of the hitting samples."""
    cov = ps.coverage
    frame.channels["A"] = cov
    covered = ps.hits > 0
    if ps.spp > 1 and all(f"N.{c}" in frame.channels for c in "XYZ"):   # 1 spp: the sample's unit normal
        n = [frame.channels[f"N.{c}"].astype(np.float64) for c in "XYZ"]
        length = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        scale = np.divide(1.0, length, out=np.zeros_like(length), where=length > 0)
        for c, v in zip("XYZ", n):
            frame.channels[f"N.{c}"] = (v * scale).astype(np.float32)
    if ps.spp > 1 and all(f"P.{c}" in frame.channels for c in "XYZ"):   # at 1 spp P is the sample's
        for c in "XYZ":
            p = frame.channels[f"P.{c}"].astype(np.float64) * ps.spp
            frame.channels[f"P.{c}"] = np.divide(p, ps.hits, out=np.zeros_like(p), where=covered).astype(np.float32)
    frame.channels["Z"] = np.where(covered, ps.z_near, np.float32(BACKGROUND_DEPTH)).astype(np.float32)


def from_one_sample(frame, sensor, *, cam: np.ndarray | None = None) -> PrimarySamples:
    """:class:`PrimarySamples` of a 1-spp render read off its own film (no second pass).

    With one sample per pixel the film holds the sample itself: it hit iff its ray length
    ``depth.Z`` is > 0 (a hit has t > 0), and its camera z is that of ``P``.  No id counts.
    (:func:`one_sample_planes` computes the same ``A`` and ``Z`` in the render kernel.)
    """
    t = frame.channels["depth.Z"]
    h, w = t.shape
    hit = t > 0
    row = (world_to_camera(sensor) if cam is None else cam)[2]   # camera z = row 2 of world→camera, applied to P
    # float32 products of float32 P (as the film holds it) with the row's float64 entries rounded
    z = sum(frame.channels[f"P.{c}"] * np.float32(row[i]) for i, c in enumerate("XYZ")) + np.float32(row[3])
    z = np.where(hit, z, np.float32(np.inf))
    return _without_ids(w, h, 1, hits=hit, z_near=z, t_sum=t)


def one_sample_planes(channels: dict, cam: np.ndarray) -> dict:
    """:func:`from_one_sample` + :func:`finish_frame`'s ``A`` and ``Z`` on the device, for the
    developed channels of a 1-spp render (a dict name → ``mi.Float``, not yet evaluated: the
    planes are computed in the render kernel).

    Returns the dict with ``A`` = 1 where the sample hit (``depth.Z`` > 0), else 0, ``Z`` = its
    camera-space z (:data:`BACKGROUND_DEPTH` where none hit) appended, and ``depth.Z`` removed.
    Bit for bit the NumPy values: the same float32 products of ``P`` with the float32-rounded
    row of ``cam`` (:func:`world_to_camera`), added in the same order (Dr.Jit fuses nothing into
    an FMA unless asked), and ``+0`` where NumPy's ``sum`` (which starts from ``0``) gives ``+0``
    for an exact zero.  The row enters as opaque values: a camera that moves compiles nothing.
    """
    import drjit as dr
    import mitsuba as mi
    from localshade.local.constants import opaque
    out = dict(channels)
    t = out.pop("depth.Z")
    hit = t > 0.0
    r = [opaque(mi.Float, float(np.float32(x))) for x in cam[2]]
    z = camera_z(out["P.X"], out["P.Y"], out["P.Z"], r)
    z = dr.select(z == 0.0, 0.0, z)
    out["A"] = dr.select(hit, mi.Float(1.0), mi.Float(0.0))
    out["Z"] = dr.select(hit, z, float(np.float32(BACKGROUND_DEPTH)))
    return out
