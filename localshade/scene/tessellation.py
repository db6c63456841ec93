"""Tessellate analytic spheres into triangle meshes (for flat and Gouraud shading).

Flat and Gouraud shading need vertices; Mitsuba's ``sphere`` has exact normals and none.
:func:`uv_sphere` builds a latitude/longitude mesh with ``segments`` slices and
``segments/2`` stacks (smooth vertex normals: the exact sphere normals at the vertices);
:func:`tessellate_analytic` rebuilds a loaded scene with every non-emitting sphere replaced by
such a mesh — the same BSDF, the same id, placed by the sphere's ``to_world``.  The visibility
of the mesh (its polygonal silhouette) then belongs to both renderers alike.
"""
from __future__ import annotations

import numpy as np

from localshade.errors import InputError


def uv_sphere(segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit UV sphere: (positions V×3, faces F×3, normals V×3), outward winding."""
    if segments < 3:
        raise ValueError("segments must be >= 3")
    stacks = max(2, segments // 2)
    theta = np.linspace(0.0, np.pi, stacks + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    pos = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    cols = segments + 1
    faces = []
    for i in range(stacks):
        for j in range(segments):
            a, b = i * cols + j, i * cols + j + 1
            c, d = (i + 1) * cols + j, (i + 1) * cols + j + 1
            if i > 0:
                faces.append((a, c, b))
            if i < stacks - 1:
                faces.append((b, c, d))
    faces = np.array(faces, dtype=np.int64)
    return pos, faces, pos.copy()


def tessellate_spheres(scene, sensor, segments: int, *, label: str):
    """A copy of the Mitsuba ``scene`` whose non-emitting spheres are UV-sphere meshes of
    ``segments`` segments, or ``None`` when it has none (nothing to tessellate)."""
    import mitsuba as mi
    shapes = list(scene.shapes())
    if not any(s.class_name() == "Sphere" and s.emitter() is None for s in shapes):
        return None
    # instances pass through unchanged (their group's shapes are not tessellated: the local
    # import refuses an analytic shape inside a group under flat/Gouraud shading)
    others = [s for s in shapes if not s.is_mesh() and s.class_name() not in ("Sphere", "Instance")
              and s.emitter() is None]
    if others:
        raise InputError(label, f"shape '{others[0].id()}' is an analytic {others[0].class_name()}; "
                                "only spheres can be tessellated (use a mesh)")
    d = {"type": "scene", "sensor": sensor}
    for i, e in enumerate(scene.emitters()):
        if e.get_shape() is None:
            d[f"emitter_{i}"] = e
    for i, s in enumerate(shapes):
        key = f"shape_{i}"
        if s.class_name() == "Sphere" and s.emitter() is None:
            d[key] = _sphere_mesh(mi, s, segments)
        else:
            d[key] = s
    return mi.load_dict(d, optimize=False)


def _sphere_mesh(mi, sphere, segments):
    m = np.array(mi.traverse(sphere)["to_world"].matrix, dtype=np.float64).reshape(-1, 4, 4)[0]
    pos, faces, nrm = uv_sphere(segments)
    world = (np.c_[pos, np.ones(len(pos))] @ m.T)[:, :3]
    nw = nrm @ np.linalg.inv(m[:3, :3])
    nw /= np.linalg.norm(nw, axis=1, keepdims=True)
    props = mi.Properties()
    if sphere.bsdf() is not None:
        props["bsdf"] = sphere.bsdf()
    mesh = mi.Mesh(sphere.id() or "sphere", len(world), len(faces), props=props, has_vertex_normals=True)
    p = mi.traverse(mesh)
    p["vertex_positions"] = mi.Float(world.astype(np.float32).reshape(-1))
    p["faces"] = mi.UInt32(faces.astype(np.uint32).reshape(-1))
    p["vertex_normals"] = mi.Float(nw.astype(np.float32).reshape(-1))
    p.update()
    mesh.set_id(sphere.id() or "sphere")
    return mesh
