"""Mitsuba shapes → the local mesh tables (positions, vertex normals by rule, faces, face
normals) and one local material per shape (:mod:`localshade.local.materials`)."""
from __future__ import annotations

import numpy as np

from localshade.errors import InputError
from localshade.local.config import LocalModel
from localshade.local.departures import Departures
from localshade.local.description import MeshData, ShapeInfo
from localshade.local.materials import map_bsdf
from localshade.scene.loading import LoadedScene


def vertex_normals(positions: np.ndarray, faces: np.ndarray, rule: str) -> np.ndarray:
    """Vertex normals by averaging adjacent face normals (the seed's rule and two variants).

    ``uniform``: :math:`N_v = \\mathrm{normalize}(\\sum_f \\hat N_f)` (every face counts once);
    ``area``: unnormalised cross products, i.e. weighted by face area;
    ``angle``: weighted by the face's corner angle at the vertex (Thürmer & Wüthrich 1998).
    """
    v0, v1, v2 = (positions[faces[:, c]] for c in range(3))
    cross = np.cross(v1 - v0, v2 - v0)
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    unit = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
    out = np.zeros_like(positions)
    if rule == "uniform":
        for c in range(3):
            np.add.at(out, faces[:, c], unit)
    elif rule == "area":
        for c in range(3):
            np.add.at(out, faces[:, c], cross)
    elif rule == "angle":
        corners = [(v0, v1, v2), (v1, v2, v0), (v2, v0, v1)]
        for c, (a, b, cc) in enumerate(corners):
            e1, e2 = b - a, cc - a
            n1 = np.linalg.norm(e1, axis=1)
            n2 = np.linalg.norm(e2, axis=1)
            cosang = np.einsum("ij,ij->i", e1, e2) / np.maximum(n1 * n2, 1e-30)
            ang = np.arccos(np.clip(cosang, -1.0, 1.0))
            np.add.at(out, faces[:, c], unit * ang[:, None])
    else:
        raise ValueError(rule)
    n = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, n, out=np.zeros_like(out), where=n > 0)


def import_shapes(mi, loaded: LoadedScene, model: LocalModel, unsupported: str, departures: Departures):
    """Shapes, materials, mesh tables and the shape lookup; classify each shape and BSDF in ``departures``."""
    import drjit as dr
    label = loaded.label
    shapes, materials = [], []
    pos_all, nrm_all, faces_all = [], [], []
    v_off = f_off = 0
    reg_ids = []
    for idx, sh in enumerate(loaded.scene.shapes()):
        sid = sh.id() or f"shape{idx}"
        mat = map_bsdf(sh.bsdf(), shape_id=sid, scene_path=label, unsupported=unsupported)
        if model.two_sided and not mat.two_sided:
            from dataclasses import replace
            mat = replace(mat, two_sided=True)
        em = sh.emitter()
        info = ShapeInfo(id=sid, kind=sh.class_name(), is_mesh=bool(sh.is_mesh()), face_offset=f_off,
                         face_count=0, vertex_count=0, emitter=(em.id() if em is not None else None))
        if sh.is_mesh():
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
            raise InputError(label, f"shape '{sid}' is an analytic {sh.class_name()} with exact normals; "
                                    f"{model.shading} shading needs a triangle mesh: pass --set tessellate=N "
                                    "(e.g. 32) or use a mesh")
        shapes.append(info)
        materials.append(mat)
        reg_ids.append(int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(sh)))[0]))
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
    return shapes, materials, mesh, mi.UInt32(lookup)


def _face_normals(P, F):
    v0, v1, v2 = (P[F[:, c]] for c in range(3))
    cross = np.cross(v1 - v0, v2 - v0)
    n = np.linalg.norm(cross, axis=1, keepdims=True)
    return np.divide(cross, n, out=np.zeros_like(cross), where=n > 0)


