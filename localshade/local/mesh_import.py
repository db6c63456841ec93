"""Mitsuba shapes → the local mesh tables (positions, vertex normals by rule, faces, face
normals) and one local material per shape (:mod:`localshade.local.materials`)."""
from __future__ import annotations

import numpy as np

from localshade.errors import InputError, UnsupportedError
from localshade.local.config import LocalModel
from localshade.local.departures import Departures
from localshade.local.description import MeshData, ShapeInfo
from localshade.local.materials import map_bsdf
from localshade.scene.loading import LoadedScene


def weld(positions: np.ndarray, *, tolerance: float = 1e-6) -> np.ndarray:
    """Index of the first vertex at the same place, for every vertex (V,).

    Positions are compared on a grid of ``tolerance`` × the bounding-box diagonal, so vertices a
    mesh duplicates for its texture seam or its poles (a UV sphere's first and last columns,
    its rows of pole vertices) count as one vertex for the normal rules.
    """
    if len(positions) == 0:
        return np.zeros(0, dtype=np.int64)
    extent = float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0))) or 1.0
    keys = np.round(positions / (tolerance * extent)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return first[inverse.reshape(-1)]


def vertex_normals(positions: np.ndarray, faces: np.ndarray, rule: str) -> np.ndarray:
    """Vertex normals by averaging adjacent face normals (the seed's rule and two variants).

    ``uniform``: :math:`N_v = \\mathrm{normalize}(\\sum_f \\hat N_f)` (every face counts once);
    ``area``: unnormalised cross products, i.e. weighted by face area;
    ``angle``: weighted by the face's corner angle at the vertex (Thürmer & Wüthrich 1998).

    The sums run over every face touching the *place* of the vertex: coincident vertices are
    welded first (:func:`weld`), so seams and poles of tessellated spheres are smooth.
    Degenerate faces (zero area, e.g. at a pole) contribute nothing.
    """
    v0, v1, v2 = (positions[faces[:, c]] for c in range(3))
    cross = np.cross(v1 - v0, v2 - v0)
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    unit = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
    out = np.zeros_like(positions)
    welded = weld(positions)
    wf = welded[faces]
    if rule == "uniform":
        for c in range(3):
            np.add.at(out, wf[:, c], unit)
    elif rule == "area":
        for c in range(3):
            np.add.at(out, wf[:, c], cross)
    elif rule == "angle":
        corners = [(v0, v1, v2), (v1, v2, v0), (v2, v0, v1)]
        for c, (a, b, cc) in enumerate(corners):
            e1, e2 = b - a, cc - a
            n1 = np.linalg.norm(e1, axis=1)
            n2 = np.linalg.norm(e2, axis=1)
            cosang = np.einsum("ij,ij->i", e1, e2) / np.maximum(n1 * n2, 1e-30)
            ang = np.arccos(np.clip(cosang, -1.0, 1.0))
            np.add.at(out, wf[:, c], unit * ang[:, None])
    else:
        raise ValueError(rule)
    out = out[welded]
    n = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, n, out=np.zeros_like(out), where=n > 0)


def _registry_id(mi, shape) -> int:
    import drjit as dr
    return int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape)))[0])


def scene_shapes(mi, scene):
    """Every shape a ray can hit, as ``(shape, name, instanced)``: the scene's own shapes (an
    ``instance`` among them is returned as such), then the shapes inside shape groups, named by
    their traversal path (``group.shape_1``) unless they have an id.

    A ray that hits an instance reports the shape *inside* the group in ``si.shape`` and the
    instance in ``si.instance``; the group's shapes are reachable only through the scene's
    traversal (the instance does not expose its group).
    """
    top = list(scene.shapes())
    out = [(sh, sh.id() or f"shape{i}", False) for i, sh in enumerate(top)]
    if not any(sh.class_name() == "Instance" for sh in top):
        return out
    known = {_registry_id(mi, sh) for sh in top}
    inner: dict[int, tuple] = {}
    for key, value in mi.traverse(scene).properties.items():
        node = value[2]
        if not isinstance(node, mi.Shape) or node.class_name() == "Instance":
            continue
        reg = _registry_id(mi, node)
        if reg in known:
            continue
        path = key.rpartition(".")[0]
        if reg not in inner or len(path) < len(inner[reg][1]):
            inner[reg] = (node, path)
    for reg in sorted(inner):
        node, path = inner[reg]
        out.append((node, node.id() or path, True))
    return out


def _map_material(sh, sid, label, unsupported, departures):
    """The shape's BSDF → local material (one call site, so the ``departures=`` keyword of
    :func:`~localshade.local.materials.map_bsdf` is passed in one place)."""
    return map_bsdf(sh.bsdf(), shape_id=sid, scene_path=label, unsupported=unsupported,
                    departures=departures)


def _instance_tables(mi, instances):
    """Per instance slot (0: identity) the rows of to_world and of its normal matrix."""
    mats = [np.eye(4)] + [np.array(mi.traverse(sh)["to_world"].matrix, dtype=np.float64).reshape(-1, 4, 4)[0]
                          for sh in instances]
    normal = [np.eye(4)] * len(mats)
    for i, m in enumerate(mats):
        nm = np.eye(4)
        nm[:3, :3] = np.linalg.inv(m[:3, :3]).T
        normal[i] = nm
    rows = [mi.Vector4f(*[np.array([m[r, c] for m in mats], dtype=np.float32) for c in range(4)]) for r in range(3)]
    nrows = [mi.Vector4f(*[np.array([m[r, c] for m in normal], dtype=np.float32) for c in range(4)]) for r in range(3)]
    return rows, nrows


def import_shapes(mi, loaded: LoadedScene, model: LocalModel, unsupported: str, departures: Departures):
    """Shapes, materials, mesh tables and the shape lookup; classify each shape and BSDF in ``departures``.

    Shapes inside a ``shapegroup`` are imported once each, with their own BSDFs, meshes in the
    group's space (vertex-normal rules are applied there too; the instance transform maps the
    normals, as it maps Mitsuba's own); every ``instance`` is a row of the instance tables
    (:class:`~localshade.local.description.MeshData`).
    """
    label = loaded.label
    # Phong shading with the mesh's own normals reads Mitsuba's interpolated shading frame: the
    # local mesh tables (copies of Mitsuba's buffers) are built only where a mode needs them
    tables = (model.shading in ("flat", "gouraud") or model.vertex_normals != "mesh"
              or model.interpolation == "affine")
    shapes, materials = [], []
    pos_all, nrm_all, faces_all = [], [], []
    v_off = f_off = 0
    reg_ids = []
    instances = []
    for sh, sid, instanced in scene_shapes(mi, loaded.scene):
        if sh.class_name() == "Instance":
            for key in mi.traverse(sh).keys():
                if key != "to_world":
                    raise UnsupportedError(label, f"instance '{sid}' has parameter '{key}', which the local model "
                                                  "does not read")
            _check_matrix(label, f"instance '{sid}'", mi.traverse(sh)["to_world"])
            instances.append(sh)
            departures.exact(f"instance '{sid}'", "the group's shapes with their materials, placed by to_world")
            continue
        mat = _map_material(sh, sid, label, unsupported, departures)
        if model.two_sided and not mat.two_sided:
            from dataclasses import replace
            mat = replace(mat, two_sided=True)
        em = sh.emitter()
        info = ShapeInfo(id=sid, kind=sh.class_name(), is_mesh=bool(sh.is_mesh()), face_offset=f_off,
                         face_count=0, vertex_count=0, emitter=(em.id() if em is not None else None),
                         instanced=instanced)
        if sh.is_mesh() and not tables:
            info.face_count, info.vertex_count = int(sh.face_count()), int(sh.vertex_count())
            f_off += info.face_count
        elif sh.is_mesh():
            P = np.array(sh.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
            F = np.array(sh.faces_buffer(), dtype=np.int64).reshape(-1, 3)
            if model.vertex_normals == "mesh":
                if sh.has_vertex_normals():
                    N = np.array(sh.vertex_normals_buffer(), dtype=np.float64).reshape(-1, 3)
                else:
                    # no normals in the file: the mesh is faceted; split vertices per face so
                    # that every vertex normal is its face normal
                    P = P[F.reshape(-1)]
                    F = np.arange(P.shape[0], dtype=np.int64).reshape(-1, 3)
                    N = _face_normals(P, F).repeat(3, axis=0)
            else:
                N = vertex_normals(P, F, model.vertex_normals)
            if not np.all(np.isfinite(P)):
                raise InputError(label, f"shape '{sid}' has non-finite vertex positions")
            pos_all.append(P)
            nrm_all.append(N)
            faces_all.append(F + v_off)
            info.face_count, info.vertex_count = F.shape[0], P.shape[0]
            v_off += P.shape[0]
            f_off += F.shape[0]
        elif model.shading in ("flat", "gouraud") and em is None:
            if instanced:
                raise InputError(label, f"shape '{sid}' (in a shape group) is an analytic {sh.class_name()} with exact "
                                        f"normals; {model.shading} shading needs a triangle mesh, and tessellation "
                                        "does not reach into shape groups: put a mesh in the group")
            raise InputError(label, f"shape '{sid}' is an analytic {sh.class_name()} with exact normals; "
                                    f"{model.shading} shading needs a triangle mesh: pass --set tessellate=N "
                                    "(e.g. 32) or use a mesh")
        _classify_shape(departures, info, model)
        shapes.append(info)
        materials.append(mat)
        reg_ids.append(_registry_id(mi, sh))
    lookup = np.zeros(max(reg_ids) + 1 if reg_ids else 1, dtype=np.uint32)
    for i, r in enumerate(reg_ids):
        lookup[r] = i
    mesh = None
    if pos_all:
        P = np.concatenate(pos_all)
        N = np.concatenate(nrm_all)
        F = np.concatenate(faces_all)
        FN = _face_normals(P, F)
        mesh = MeshData(positions=mi.Point3f(*[P[:, c].astype(np.float32) for c in range(3)]),
                        vertex_normals=mi.Normal3f(*[N[:, c].astype(np.float32) for c in range(3)]),
                        faces=mi.Vector3u(*[F[:, c].astype(np.uint32) for c in range(3)]),
                        face_normals=mi.Normal3f(*[FN[:, c].astype(np.float32) for c in range(3)]),
                        vertex_count=P.shape[0], face_count=F.shape[0])
        if instances:
            slots = np.zeros(max(_registry_id(mi, s) for s in instances) + 1, dtype=np.uint32)
            for i, s in enumerate(instances):
                slots[_registry_id(mi, s)] = i + 1
            mesh.instance_lookup = mi.UInt32(slots)
            mesh.instance_rows, mesh.instance_normal_rows = _instance_tables(mi, instances)
    return shapes, materials, mesh, mi.UInt32(lookup)


def _check_matrix(label, what, transform):
    m = np.array(transform.matrix, dtype=np.float64).reshape(-1, 4, 4)[0]
    if not np.all(np.isfinite(m)) or abs(np.linalg.det(m[:3, :3])) < 1e-30:
        raise InputError(label, f"{what}: to_world is not finite and invertible")


_INTERPOLATION = {
    "flat": "flat shading: one illumination per face at its centroid with the face normal",
    "gouraud": "Gouraud shading: illumination at the vertices, interpolated across each triangle",
}


def _classify_shape(departures: Departures, info: ShapeInfo, model: LocalModel) -> None:
    """``shape 'id'``: exact (a mesh, or an analytic shape under Phong shading, normals as
    Mitsuba's), else the interpolation departure of the shading mode."""
    obj = f"shape '{info.id}'"
    if info.emitter is not None and not info.is_mesh:
        departures.exact(obj, f"{info.kind} emitter surface (seen as Mitsuba sees it)")
    elif model.shading in _INTERPOLATION:
        departures.approximate(obj, _INTERPOLATION[model.shading], "the model's shading mode, not Mitsuba's")
    elif model.interpolation == "affine" and info.is_mesh:
        departures.approximate(obj, "normals interpolated in screen space (interpolation=affine)",
                               "Mitsuba interpolates perspective-correctly")
    elif model.vertex_normals != "mesh" and info.is_mesh:
        departures.approximate(obj, f"vertex normals recomputed by the '{model.vertex_normals}' rule",
                               "not the mesh's own normals")
    elif model.shading == "unlit":
        departures.approximate(obj, "unlit: Kd only", "no illumination")
    else:
        departures.exact(obj, f"{info.kind}" + (" (in a shape group)" if info.instanced else ""))


def _face_normals(P, F):
    v0, v1, v2 = (P[F[:, c]] for c in range(3))
    cross = np.cross(v1 - v0, v2 - v0)
    n = np.linalg.norm(cross, axis=1, keepdims=True)
    return np.divide(cross, n, out=np.zeros_like(cross), where=n > 0)


