"""Lights as data: every local light evaluated in one symbolic loop over packed light arrays.

:func:`localshade.local.shading.light_terms` unrolls the lights into the kernel (one copy of
:func:`~localshade.local.lights.sample_light` and the illumination terms per light), so the
kernel, and its compile time, grow with the light count and every new light *set* compiles a new
kernel.  Here the lights are columns of device arrays (:class:`PackedLights`: kind, position,
direction, intensity, attenuation, spot cone, flaps, area-point normal), read by index inside a
``dr.while_loop``: the traced kernel is the same for 1 or 1024 lights, and a new light set —
other values, another count — recompiles nothing (the arrays are opaque kernel inputs; the count
is the loop's bound, an opaque scalar too).

Per light and evaluation point the arithmetic is that of :mod:`~localshade.local.lights` and
:mod:`~localshade.local.illumination`, operation for operation, with the per-kind branches made
selects (factors that do not apply are multiplications by exactly 1), and the visibility and
material factors of ``local_phong``'s direct stage:

.. math::  D = \\sum_l V_l \\tfrac1π K_d \\sum_c w_c I'_l(P_c) (N_c·L)^+,\\qquad
           S = \\sum_l V_l \\tfrac1π K_s \\sum_c w_c I'_l(P_c) s_l(P_c)

accumulated in light order, so the sums equal the unrolled path's to float precision
(``tests/test_light_loop.py``).  Per-light AOVs: each light carries the index of its Mitsuba
source; the loop adds its ``D_l + S_l`` into a :func:`drjit.alloc_local` buffer at that index
(one entry per source: only the AOV count depends on the sources, as the film's channels do).

Model settings (shading mode, falloff law, normalisation, ``warn_exponent``…) are Python-level
switches, as in the unrolled path: changing them compiles a new kernel, changing lights does not.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402
import numpy as np  # noqa: E402

from localshade.local.config import LocalModel  # noqa: E402
from localshade.local.illumination import terms  # noqa: E402

INV_PI = 1.0 / math.pi
KIND = {"point": 0, "spot": 1, "directional": 2}


@dataclass
class PackedLights:
    """The lights of a scene as device arrays (see the module notes), built by :func:`pack_lights`.

    ``table`` holds one row of :data:`ROW` float32 per light, columns :data:`COLUMNS`: kind
    (:data:`KIND`), position, direction (travel direction of a directional light, beam axis of a
    spot), intensity, whether constant attenuation is given (else 1/d²) and c1, c2, c3, the spot
    cone (cutoff in radians, cos cutoff, cos beam width, 1/(cutoff − beam width), whether the
    falloff is linear), the area-point normal, the light's flap planes in ``flaps``
    (``flap_start``, ``flap_count``), the index of its source in ``sources`` and a spherical
    emitter's radius (shadow rays stop at its surface; 0: none).  Flags and indices are exact
    small floats.  A row is read with one packet gather per light.
    """

    count: int
    n: mi.UInt32                 # the count, as an opaque kernel input (the loop bound)
    table: mi.Float              # count × ROW (padded to two rows), opaque
    flaps: mi.Vector4f           # all planes (padded to two entries), opaque
    sources: list                # unique light sources, in first-seen order (the AOV order)


#: the fields of a row of :attr:`PackedLights.table`, in order, with their float counts
FIELDS = (("kind", 1), ("position", 3), ("direction", 3), ("intensity", 3), ("has_att", 1), ("att", 3),
          ("cutoff", 1), ("cos_cutoff", 1), ("cos_beam", 1), ("inv_width", 1), ("linear", 1),
          ("has_normal", 1), ("normal", 3), ("flap_start", 1), ("flap_count", 1), ("source", 1), ("radius", 1))
#: the first column of each field (kinds, flags and indices are stored as exact small floats)
COLUMNS = {name: sum(n for _, n in FIELDS[:i]) for i, (name, _) in enumerate(FIELDS)}
#: floats per row: a power of two, so that Dr.Jit reads a row with packet loads
ROW = 32
assert sum(n for _, n in FIELDS) <= ROW


def _opaque(cls, values):
    x = cls(values)
    dr.make_opaque(x)
    return x


def pack_lights(lights, sources: list | None = None) -> PackedLights:
    """Pack ``desc.lights`` (:class:`~localshade.local.description.Light`) into device arrays.

    ``sources``: the per-light AOV order (default: unique ``light.source`` in order of first
    appearance, as ``local_phong`` orders its ``light_<id>`` layers).  The derived constants
    (cosines, ``1/(δ - beam)``) are computed in double precision in Python as
    :mod:`~localshade.local.lights` computes them, then rounded to float32 once.
    """
    lights = list(lights)
    sources = list(dict.fromkeys(l.source for l in lights)) if sources is None else list(sources)
    rows = []
    planes: list = []
    for l in lights:
        cutoff = math.radians(l.cutoff_deg)
        beam = math.radians(l.beam_width_deg)
        linear = cutoff - beam > 0
        rows.append(dict(kind=KIND[l.kind], position=l.position, direction=l.direction, intensity=l.intensity,
                         has_att=l.attenuation is not None, att=l.attenuation or (1.0, 0.0, 0.0), cutoff=cutoff,
                         cos_cutoff=math.cos(cutoff), cos_beam=math.cos(beam),
                         inv_width=1.0 / (cutoff - beam) if linear else 0.0, linear=linear,
                         has_normal=l.normal is not None, normal=l.normal or (0.0, 0.0, 1.0),
                         flap_start=len(planes), flap_count=len(l.flaps), source=sources.index(l.source),
                         radius=float(getattr(l, "radius", 0.0) or 0.0)))
        planes += [tuple(float(x) for x in p) for p in l.flaps]
    # At least two rows and planes: Dr.Jit turns a gather from a 1-element array into a
    # broadcast, i.e. another kernel; padding keeps one kernel for every light set.
    while len(rows) < 2:
        rows.append(dict(kind=0, position=(0, 0, 0), direction=(0, 0, -1), intensity=(0, 0, 0), has_att=False,
                         att=(1, 0, 0), cutoff=0.0, cos_cutoff=1.0, cos_beam=1.0, inv_width=0.0, linear=False,
                         has_normal=False, normal=(0, 0, 1), flap_start=0, flap_count=0, source=0, radius=0.0))
    while len(planes) < 2:
        planes.append((0.0, 0.0, 0.0, 1.0))
    table = np.zeros((len(rows), ROW), np.float32)
    for r, row in enumerate(rows):
        for name, n in FIELDS:
            k = COLUMNS[name]
            # rounded from float64 to float32 once
            table[r, k:k + n] = np.array(row[name] if n > 1 else [row[name]], dtype=np.float64)
    pl = np.array(planes, dtype=np.float64).T.astype(np.float32)
    return PackedLights(count=len(lights), n=_opaque(mi.UInt32, [len(lights)]), table=_opaque(mi.Float, table.ravel()),
                        flaps=_opaque(mi.Vector4f, pl), sources=sources)


@dataclass
class LoopResult:
    """What :func:`light_loop` returns (``mi.Color3f`` each, already × Kd or Ks, × 1/π, × visibility)."""

    diffuse: mi.Color3f
    specular: mi.Color3f
    per_source: list             # one mi.Color3f per ``lights.sources`` entry (empty unless asked)


class _Row:
    """One light's row of :attr:`PackedLights.table`, gathered once (one packet gather)."""

    def __init__(self, lights: PackedLights, i, active):
        self.v = dr.gather(mi.ArrayXf, lights.table, i, active, shape=(ROW, dr.width(i)))

    def f(self, name):
        return mi.Float(self.v[COLUMNS[name]])

    def vec(self, cls, name):
        k = COLUMNS[name]
        return cls(self.v[k], self.v[k + 1], self.v[k + 2])

    def flag(self, name):
        return self.v[COLUMNS[name]] != 0.0

    def uint(self, name):
        return mi.UInt32(self.v[COLUMNS[name]])


def _received(L: PackedLights, row: _Row, p, model: LocalModel, active):
    """:func:`localshade.local.lights.sample_light` for the light of ``row`` at points ``p``."""
    kind = row.uint("kind")
    I = row.vec(mi.Color3f, "intensity")
    direction = row.vec(mi.Vector3f, "direction")
    position = row.vec(mi.Point3f, "position")
    is_dir = kind == KIND["directional"]
    delta = position - p
    dist = dr.norm(delta)
    to_light = dr.select(is_dir, -direction, delta / dist)
    # attenuation: 1/d² or min(1/(c1 + c2 d + c3 d²), 1)
    has_att = row.flag("has_att")
    c = row.vec(mi.Vector3f, "att")
    f = dr.rcp(c.x + c.y * dist + c.z * dr.square(dist))
    if model.attenuation_clamp:
        f = dr.minimum(f, 1.0)
    att = dr.select(has_att, f, dr.rcp(dr.square(dist)))
    received = dr.select(is_dir, I, I * att)
    # spot falloff
    cos_theta = dr.dot(-to_light, direction)
    inside = cos_theta > row.f("cos_cutoff")
    if model.spot_falloff == "cone":
        fall = mi.Float(1.0)
    elif model.spot_falloff == "warn":
        fall = dr.power(dr.maximum(cos_theta, 0.0), model.warn_exponent)
    else:
        lin = (row.f("cutoff") - dr.acos(dr.clip(cos_theta, -1.0, 1.0))) * row.f("inv_width")
        lin = dr.select(cos_theta >= row.f("cos_beam"), 1.0, lin)
        fall = dr.select(row.flag("linear"), lin, 1.0)
    fall = dr.select(inside, fall, 0.0)
    received = dr.select(kind == KIND["spot"], received * fall, received)
    # a point standing in for an area emitter: I(θ) = I·cosθ
    nrm = row.vec(mi.Vector3f, "normal")
    cos_n = dr.maximum(dr.dot(nrm, -to_light), 0.0)
    received = dr.select(row.flag("has_normal") & ~is_dir, received * cos_n, received)
    # flaps: P_h · N ≥ 0 for every plane (an inner symbolic loop over this light's planes)
    start = row.uint("flap_start")
    count = row.uint("flap_count")

    def flap_body(j, ok):
        pl = dr.gather(mi.Vector4f, L.flaps, start + j, active)
        return j + 1, ok & ((p.x * pl.x + p.y * pl.y + p.z * pl.z + pl.w) >= 0.0)

    _, ok = dr.while_loop((mi.UInt32(0), mi.Bool(True)), lambda j, ok: j < count, flap_body,
                          labels=("j", "ok"), label="flaps")
    received = dr.select(ok, received, 0.0)
    return to_light, received, is_dir, position, direction


def light_loop(points, model: LocalModel, lights: PackedLights, exponent, *, kd, ks, lit,
               si=None, scene=None, per_source: bool = False) -> LoopResult:
    """Diffuse, specular and per-source sums of every light, in one symbolic loop.

    Parameters
    ----------
    points : list of :class:`~localshade.local.shading.EvalPoint`
        where the illumination is evaluated, with weights (1 point for flat/Phong, 3 for
        Gouraud), normals already oriented (``shading.orient``).
    model : LocalModel
    lights : PackedLights
        from :func:`pack_lights` (build it once per scene, e.g. in ``_build_tables``).
    exponent : mi.Float
        the Phong exponent per sample.
    kd, ks : mi.Color3f
        the material's reflectances per sample.
    lit : mi.Bool
        the samples that receive direct light.
    si, scene :
        the surface interaction and the scene, for shadow rays when ``model.shadows`` (rays
        spawned exactly as the unrolled stage spawns them: ``si.spawn_ray(-direction)`` for
        directional lights, ``si.spawn_ray_to(position)`` otherwise).
    per_source : bool
        also return one ``D_l + S_l`` sum per entry of ``lights.sources``.
    """
    nsrc = len(lights.sources) if per_source else 0
    if model.shadows and (si is None or scene is None):
        raise ValueError("light_loop: model.shadows needs si and scene for the shadow rays")
    state = [mi.UInt32(0), mi.Color3f(0.0), mi.Color3f(0.0)]
    if nsrc:
        state.append(dr.alloc_local(mi.Color3f, nsrc, mi.Color3f(0.0)))
    n = lights.n                     # width 1, opaque: the bound is a kernel input, not a literal

    def body(i, diffuse, specular, *acc):
        d_l = mi.Color3f(0.0)
        s_l = mi.Color3f(0.0)
        row = _Row(lights, i, lit)
        for e in points:
            to_light, received, is_dir, position, direction = _received(lights, row, e.p, model, lit)
            t = terms(e.n, to_light, e.to_viewer, exponent, model)
            d_l += e.weight * t.diffuse * received
            s_l += e.weight * t.specular * received
        vis = mi.Bool(lit)
        if model.shadows:
            to_point = si.spawn_ray_to(position)
            # stop at a spherical emitter's surface (a factor of exactly 1 where radius = 0)
            radius = row.f("radius")
            to_point.maxt *= dr.select(radius > 0.0, dr.maximum(1.0 - radius / dr.norm(position - si.p), 0.0), 1.0)
            occluded = dr.select(is_dir, scene.ray_test(si.spawn_ray(-direction), lit & is_dir),
                                 scene.ray_test(to_point, lit & ~is_dir))
            vis &= ~occluded
        c_d = dr.select(vis, INV_PI * kd * d_l, 0.0)
        c_s = dr.select(vis, INV_PI * ks * s_l, 0.0)
        if acc:
            buf = acc[0]
            src = row.uint("source")
            buf[src] = buf[src] + (c_d + c_s)
        return (i + 1, diffuse + c_d, specular + c_s, *acc)

    out = dr.while_loop(tuple(state), lambda i, *_: i < n, body,
                        labels=("i", "diffuse", "specular") + (("per_source",) if nsrc else ()),
                        label="light_loop",
                        # sum-style: each iteration adds terms that depend on the counter and the
                        # loop's inputs only, so reverse-mode AD (localshade.fit) re-runs the loop
                        # instead of storing its trajectory
                        max_iterations=-1)
    per = [out[3][k] for k in range(nsrc)] if nsrc else []
    return LoopResult(diffuse=out[1], specular=out[2], per_source=per)
