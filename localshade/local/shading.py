"""Shading models: where the illumination model is evaluated and how results are interpolated.

==========  =====================================================================================
``unlit``   no illumination: the material colour Kd
``flat``    one illumination per face: face (geometric) normal at the face centroid, viewer
            direction from the centroid (constant shading)
``gouraud`` illumination at the three vertices with the vertex normals, the results
            (per light) interpolated across the triangle
``phong``   normals interpolated across the triangle, illumination at every sample
==========  =====================================================================================

Interpolation weights: ``perspective`` uses the hit point's world-space barycentrics (what a
ray tracer, or a rasteriser with perspective-correct interpolation, gets); ``affine`` uses the
screen-space barycentrics :math:`b^s_i = b_i w_i / \\sum_j b_j w_j` with :math:`w_i` the vertex's
depth along the camera axis — the seed's "perspective distortion" of interpolating in screen
space.  For an orthographic camera the two agree.

Shadows, when on, are tested per sample from the hit point (as a shadow map would), also for
flat and Gouraud shading.
"""
from __future__ import annotations

from dataclasses import dataclass

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

from localshade.local.config import LocalModel
from localshade.local.illumination import terms
from localshade.local.lights import sample_light
from localshade.local.description import LocalScene


@dataclass
class EvalPoint:
    """A point where the illumination model is evaluated, with its interpolation weight."""

    weight: mi.Float
    p: mi.Point3f
    n: mi.Normal3f
    to_viewer: mi.Vector3f


@dataclass
class MeshHit:
    """The hit triangle's vertices, normals and barycentrics."""

    p: list            # three mi.Point3f
    n: list            # three mi.Normal3f (vertex normals, unit)
    face_normal: mi.Normal3f
    bary: list         # three mi.Float, perspective-correct (world space)


def _rows_apply(rows, v, w: float):
    """``M·(v, w)`` for the 3×4 matrix given as three ``mi.Vector4f`` rows."""
    return [r.x * v.x + r.y * v.y + r.z * v.z + (r.w * w if w else 0.0) for r in rows]


def mesh_hit(desc: LocalScene, shape_index, si, active) -> MeshHit:
    """Gather the hit triangle from the local mesh data (global face = offset + prim index).

    A triangle inside a shape group is stored in the group's space: its vertices go through the
    hit instance's ``to_world`` and its normals through the normal matrix :math:`M^{-T}`
    (renormalised), which is how Mitsuba's ``instance`` maps its shapes.

    Barycentrics of ``si.p`` in the world-space triangle (Cramer's rule on the normal equations
    of :math:`v = b_1 e_1 + b_2 e_2`): :math:`b_1 = (d_{11} d_{20} - d_{01} d_{21})/D`,
    :math:`b_2 = (d_{00} d_{21} - d_{01} d_{20})/D`, :math:`D = d_{00} d_{11} - d_{01}^2`.
    """
    mesh = desc.mesh
    offsets = mi.UInt32([s.face_offset for s in desc.shapes])
    face = dr.gather(mi.UInt32, offsets, shape_index, active) + si.prim_index
    idx = dr.gather(mi.Vector3u, mesh.faces, face, active)
    p = [dr.gather(mi.Point3f, mesh.positions, idx[c], active) for c in range(3)]
    n = [dr.gather(mi.Normal3f, mesh.vertex_normals, idx[c], active) for c in range(3)]
    fn = dr.gather(mi.Normal3f, mesh.face_normals, face, active)
    if mesh.instance_lookup is not None:
        slot = dr.gather(mi.UInt32, mesh.instance_lookup, dr.reinterpret_array(mi.UInt32, si.instance), active)
        rows = [dr.gather(mi.Vector4f, r, slot, active) for r in mesh.instance_rows]
        nrows = [dr.gather(mi.Vector4f, r, slot, active) for r in mesh.instance_normal_rows]
        p = [mi.Point3f(*_rows_apply(rows, q, 1.0)) for q in p]
        n = [dr.normalize(mi.Normal3f(*_rows_apply(nrows, q, 0.0))) for q in n]
        fn = dr.normalize(mi.Normal3f(*_rows_apply(nrows, fn, 0.0)))
    e1, e2, v = p[1] - p[0], p[2] - p[0], si.p - p[0]
    d00, d01, d11 = dr.dot(e1, e1), dr.dot(e1, e2), dr.dot(e2, e2)
    d20, d21 = dr.dot(v, e1), dr.dot(v, e2)
    inv = dr.rcp(d00 * d11 - d01 * d01)
    b1 = (d11 * d20 - d01 * d21) * inv
    b2 = (d00 * d21 - d01 * d20) * inv
    return MeshHit(p=p, n=n, face_normal=fn, bary=[1.0 - b1 - b2, b1, b2])


def screen_weights(desc: LocalScene, hit: MeshHit) -> list:
    """Screen-space (affine) barycentrics from the perspective-correct ones."""
    if not desc.camera_perspective:
        return hit.bary
    cam = mi.Point3f(*desc.camera_position)
    fwd = mi.Vector3f(*desc.camera_forward)
    bw = [hit.bary[c] * dr.maximum(dr.dot(hit.p[c] - cam, fwd), 1e-8) for c in range(3)]
    s = dr.rcp(bw[0] + bw[1] + bw[2])
    return [b * s for b in bw]


def eval_points(model: LocalModel, desc: LocalScene, si, ray, shape_index, is_mesh, active) -> list[EvalPoint]:
    """Where to evaluate the illumination for each sample, per the shading mode."""
    if model.shading == "phong":
        n = si.sh_frame.n
        if desc.mesh is not None and (model.vertex_normals != "mesh" or model.interpolation == "affine"):
            hit = mesh_hit(desc, shape_index, si, active & is_mesh)
            w = hit.bary if model.interpolation == "perspective" else screen_weights(desc, hit)
            n_mesh = dr.normalize(w[0] * hit.n[0] + w[1] * hit.n[1] + w[2] * hit.n[2])
            n = dr.select(is_mesh, n_mesh, n)
        return [EvalPoint(mi.Float(1.0), si.p, n, -ray.d)]
    hit = mesh_hit(desc, shape_index, si, active & is_mesh)
    eye = mi.Point3f(*desc.camera_position)

    def to_viewer(p):
        # from a vertex or centroid to the eye (perspective); the view direction (orthographic)
        return dr.normalize(eye - p) if desc.camera_perspective else -ray.d

    if model.shading == "flat":
        c = (hit.p[0] + hit.p[1] + hit.p[2]) * (1.0 / 3.0)
        return [EvalPoint(mi.Float(1.0), c, hit.face_normal, to_viewer(c))]
    # gouraud
    w = hit.bary if model.interpolation == "perspective" else screen_weights(desc, hit)
    return [EvalPoint(w[c], hit.p[c], hit.n[c], to_viewer(hit.p[c])) for c in range(3)]


def orient(points: list[EvalPoint], flip) -> list[EvalPoint]:
    """Flip the normals where ``flip`` (back faces of two-sided materials)."""
    return [EvalPoint(e.weight, e.p, dr.select(flip, -e.n, e.n), e.to_viewer) for e in points]


def light_terms(points: list[EvalPoint], desc: LocalScene, exponent, model: LocalModel):
    """Per light: (diffuse, specular) received colour, interpolated over ``points``.

    ``diffuse`` is :math:`\\sum_c w_c\\, I'_l(P_c)\\,(N_c·L)^+` and ``specular`` the same with the
    specular factor; both still to be multiplied by Kd, Ks and 1/π.
    """
    out = []
    for light in desc.lights:
        diff = mi.Color3f(0.0)
        spec = mi.Color3f(0.0)
        for e in points:
            ls = sample_light(light, e.p, model)
            t = terms(e.n, ls.to_light, e.to_viewer, exponent, model)
            diff += e.weight * t.diffuse * ls.intensity
            spec += e.weight * t.specular * ls.intensity
        out.append((diff, spec))
    return out
