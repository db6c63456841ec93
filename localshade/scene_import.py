"""Mitsuba scene → local scene description (:class:`~localshade.scene_description.LocalScene`).

The one module that reads Mitsuba emitters, shapes and sensors for the local model.  Emitter
mapping (DESIGN §2):

==========================  ==================================================================
Mitsuba emitter             local light
==========================  ==================================================================
``point``                   point light, intensity I (W/sr)
``spot``                    spot light: I, axis = to_world·+z, cutoff/beam half-angles (deg)
``directional``             directional light, irradiance E (W/m²), travel direction
``area`` (on a shape)       k×k stratified point lights on the surface, I(θ) = L·A/k²·cosθ,
                            one-sided (zero behind the emitter)
``constant``                ambient Ia = π·L
``envmap``                  ambient Ia = π·(solid-angle mean of the map's radiance)·scale
==========================  ==================================================================
"""
from __future__ import annotations

import math

import numpy as np

from .config import LocalModel
from .errors import InputError, UnsupportedError
from .materials import map_bsdf
from .scene_description import Light, LocalScene, MeshData, ShapeInfo
from .scenes import LoadedScene


def _vec(v):
    a = np.array(v, dtype=np.float64).reshape(-1)
    return tuple(float(x) for x in a[:3]) if a.size >= 3 else (float(a[0]),) * 3


def _rgb(params, key, default=None):
    if key not in params:
        return default
    a = np.array(params[key], dtype=np.float64).reshape(-1)
    return (float(a[0]),) * 3 if a.size == 1 else tuple(float(x) for x in a[:3])


def _xform_point(m, p):
    r = m @ np.array([p[0], p[1], p[2], 1.0])
    return tuple(float(x) for x in r[:3] / r[3])


def _xform_dir(m, d):
    r = m[:3, :3] @ np.array(d, dtype=np.float64)
    n = np.linalg.norm(r)
    return tuple(float(x) for x in r / n)


def _matrix(t):
    return np.array(t.matrix, dtype=np.float64).reshape(-1, 4, 4)[0]


def _check_light_value(label, eid, name, value):
    if value is None or not all(math.isfinite(x) and x >= 0 for x in value):
        raise InputError(label, f"emitter '{eid}': {name} must be finite and >= 0, got {value}")


# ---- lights ----------------------------------------------------------------------------------

def light_source_id(emitter, index: int) -> str:
    """A stable name for an emitter: its id, else its shape's id (area lights), else emitterN."""
    eid = emitter.id()
    if emitter.class_name() == "AreaLight":
        shape = emitter.get_shape()
        if shape is not None and shape.id() and (not eid or eid == "emitter"):
            return shape.id()
    return eid or f"emitter{index}"


def import_lights(mi, loaded: LoadedScene, model: LocalModel):
    """Return (lights, ambient_rgb, ambient_source, notes)."""
    label = loaded.label
    lights: list[Light] = []
    ambient = np.zeros(3)
    sources = []
    notes = []
    k = model.area_light_points
    for idx, em in enumerate(loaded.scene.emitters()):
        cls = em.class_name()
        eid = light_source_id(em, idx)
        params = dict(mi.traverse(em))
        common = dict(attenuation=model.attenuation_for(eid), flaps=tuple(model.flaps.get(eid, ())), source=eid)
        if cls == "PointLight":
            I = _rgb(params, "intensity.value")
            _check_light_value(label, eid, "intensity", I)
            lights.append(Light(id=eid, kind="point", intensity=I, position=_vec(params["position"]), **common))
        elif cls == "SpotLight":
            I = _rgb(params, "intensity.value")
            _check_light_value(label, eid, "intensity", I)
            m = _matrix(params["to_world"])
            cutoff = float(np.array(params["cutoff_angle"]).reshape(-1)[0])
            beam = float(np.array(params["beam_width"]).reshape(-1)[0])
            if not (math.isfinite(cutoff) and math.isfinite(beam) and 0 < cutoff <= 180 and 0 <= beam):
                raise InputError(label, f"emitter '{eid}': cone angles must be finite with 0 < cutoff_angle <= 180, "
                                        f"got cutoff_angle={cutoff}, beam_width={beam}")
            lights.append(Light(id=eid, kind="spot", intensity=I, position=_xform_point(m, (0, 0, 0)),
                                direction=_xform_dir(m, (0, 0, 1)), cutoff_deg=cutoff,
                                beam_width_deg=min(beam, cutoff), **common))
        elif cls == "DirectionalEmitter":
            E = _rgb(params, "irradiance.value")
            _check_light_value(label, eid, "irradiance", E)
            m = _matrix(params["to_world"])
            lights.append(Light(id=eid, kind="directional", intensity=E, direction=_xform_dir(m, (0, 0, 1)), **common))
        elif cls == "AreaLight":
            L = _rgb(params, "radiance.value")
            shape = em.get_shape()
            if L is None:
                L = _mean_texture_radiance(params)
                notes.append(f"area emitter '{eid}': textured radiance replaced by its mean {L}")
            _check_light_value(label, eid, "radiance", L)
            lights += _area_points(mi, shape, L, eid, k, common)
        elif cls == "ConstantBackgroundEmitter":
            L = _rgb(params, "radiance.value")
            _check_light_value(label, eid, "radiance", L)
            ambient += math.pi * np.array(L)
            sources.append(f"constant '{eid}': Ia = π·L = {tuple(round(math.pi * x, 6) for x in L)}")
        elif cls == "EnvironmentMapEmitter":
            L = _envmap_mean(params)
            _check_light_value(label, eid, "radiance", L)
            ambient += math.pi * np.array(L)
            sources.append(f"envmap '{eid}': Ia = π·mean(L) = {tuple(round(math.pi * x, 6) for x in L)}")
        else:
            raise UnsupportedError(label, f"emitter '{eid}' of type '{cls}' has no local-model equivalent "
                                          "(supported: point, spot, directional, area, constant, envmap)")
    ids = [l.id for l in lights]
    for key in list(model.attenuation_by_light) + list(model.flaps):
        if key not in ids and not any(l.source == key for l in lights):
            raise InputError(label, f"model setting names light '{key}', which is not in the scene "
                                    f"(lights: {', '.join(sorted(set(l.source for l in lights))) or 'none'})")
    return lights, tuple(float(x) for x in ambient), "; ".join(sources), notes


def _area_points(mi, shape, L, eid, k, common):
    """k×k stratified points on ``shape``, each an I(θ) = L·A/k²·cosθ one-sided point light."""
    j, i = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    u = ((i.reshape(-1) + 0.5) / k).astype(np.float32)
    v = ((j.reshape(-1) + 0.5) / k).astype(np.float32)
    ps = shape.sample_position(0.0, mi.Point2f(u, v))
    area = float(np.array(shape.surface_area()).reshape(-1)[0])
    # components may come back with width 1 where constant (a planar emitter's normal)
    col = lambda a: np.broadcast_to(np.array(a, dtype=np.float64).reshape(-1), (k * k,))  # noqa: E731
    pos = np.stack([col(ps.p.x), col(ps.p.y), col(ps.p.z)], axis=1)
    nrm = np.stack([col(ps.n.x), col(ps.n.y), col(ps.n.z)], axis=1)
    out = []
    for q in range(k * k):
        I = tuple(c * area / (k * k) for c in L)
        lid = eid if k == 1 else f"{eid}#{q}"
        out.append(Light(id=lid, kind="point", intensity=I, position=tuple(float(x) for x in pos[q]),
                         normal=tuple(float(x) for x in nrm[q]), **common))
    return out


def _envmap_mean(params):
    data = None
    for key in ("data", "bitmap"):
        if key in params:
            data = np.array(params[key], dtype=np.float64)
    if data is None:
        raise UnsupportedError("envmap", "cannot read the environment map's pixels")
    h = data.shape[0]
    theta = (np.arange(h) + 0.5) / h * math.pi
    w = np.sin(theta)[:, None]
    rgb = data[..., :3] if data.shape[-1] >= 3 else np.repeat(data[..., :1], 3, axis=-1)
    mean = (rgb * w[..., None]).sum(axis=(0, 1)) / (w.sum() * data.shape[1])
    scale = float(np.array(params.get("scale", 1.0)).reshape(-1)[0])
    return tuple(float(x) * scale for x in mean)


def _mean_texture_radiance(params):
    for key, val in params.items():
        if key.startswith("radiance.") and key.endswith("data"):
            a = np.array(val, dtype=np.float64)
            return tuple(float(x) for x in a.reshape(-1, a.shape[-1]).mean(axis=0)[:3])
    return None


# ---- meshes ----------------------------------------------------------------------------------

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


def import_shapes(mi, loaded: LoadedScene, model: LocalModel, unsupported: str):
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


def import_scene(loaded: LoadedScene, model: LocalModel, *, unsupported: str = "error") -> LocalScene:
    """Build the local scene description for ``loaded`` under ``model``."""
    import mitsuba as mi
    if unsupported not in ("error", "mask"):
        raise InputError("--unsupported", f"expected 'error' or 'mask', got '{unsupported}'")
    lights, ambient, amb_src, notes = import_lights(mi, loaded, model)
    shapes, materials, mesh, lookup = import_shapes(mi, loaded, model, unsupported)
    m = _matrix(loaded.sensor.world_transform())
    return LocalScene(lights=lights, materials=materials, shapes=shapes, mesh=mesh, ambient=ambient,
                      ambient_source=amb_src, shape_lookup=lookup,
                      camera_position=_xform_point(m, (0, 0, 0)), camera_forward=_xform_dir(m, (0, 0, 1)),
                      camera_perspective=loaded.sensor.class_name() != "OrthographicCamera",
                      notes=notes)
