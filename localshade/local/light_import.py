"""Mitsuba emitters → local lights and the ambient term.

Emitter mapping (``docs/design.md`` §2):

==========================  ==================================================================
Mitsuba emitter             local light
==========================  ==================================================================
``point``                   point light, intensity I (W/sr)
``spot``                    spot light: I, axis = to_world·+z, cutoff/beam half-angles (deg)
``directional``             directional light, irradiance E (W/m²), travel direction
``area`` on a ``sphere``    one isotropic point at the centre, I = L·π r²
``area`` on a mesh          k² equal-area cells, each a point at the cell's area-weighted
                            centroid, I(θ) = L·|Σ A_f n_f|·cosθ about its mean normal
                            (= L·A_cell·cosθ, one-sided, where flat)
``area`` on a ``disk``      k×k equal-area cells of the concentric map, I(θ) = L·A/k²·cosθ
``area``, other shapes      k×k cells of ``sample_position`` (a named departure: not derived)
``constant``                ambient Ia = π·L
``envmap``                  ambient Ia = π·(solid-angle mean of the map's radiance)·scale
==========================  ==================================================================

The stand-in intensities from first principles (Lambertian emitters of radiance L):

* **flat emitter** (rectangle, disk, flat mesh) of area A and normal n: seen from afar in the
  direction ω, its projected area is A·cosθ (θ between n and ω), so
  :math:`I(θ) = \\int_A L\\cosθ\\,dA = L·A·\\cosθ` for θ < 90°, zero behind;
* **sphere** of radius r: from any direction its projected area is the disk π r², so
  :math:`I = L·π r^2` in every direction, radiated from the centre (the total flux
  4π·I = 4π² r² L = π L · 4π r² is that of a Lambertian surface of area 4π r²);
* **non-flat mesh** cell: the far-field intensity of a convex patch is
  :math:`L \\sum_f A_f \\max(n_f·ω, 0)`; one cosine lobe about the mean normal with
  :math:`|\\sum_f A_f n_f|` reproduces it along the mean normal only (a departure, recorded).
"""
from __future__ import annotations

import math

import numpy as np

from localshade.errors import InputError, UnsupportedError
from localshade.local.config import LocalModel
from localshade.local.departures import Departures
from localshade.local.description import Light
from localshade.local.traversal import matrix, rgb, vec3, xform_dir, xform_point
from localshade.scene.loading import LoadedScene


def _check_light_value(label, eid, name, value):
    if value is None or not all(math.isfinite(x) and x >= 0 for x in value):
        raise InputError(label, f"emitter '{eid}': {name} must be finite and >= 0, got {value}")


def light_source_id(emitter, index: int) -> str:
    """A stable name for an emitter: its id, else its shape's id (area lights), else emitterN."""
    eid = emitter.id()
    if emitter.class_name() == "AreaLight":
        shape = emitter.get_shape()
        if shape is not None and shape.id() and (not eid or eid == "emitter"):
            return shape.id()
    return eid or f"emitter{index}"


def import_lights(mi, loaded: LoadedScene, model: LocalModel, departures: Departures):
    """Return (lights, ambient_rgb, ambient_source, notes); classify each emitter in ``departures``."""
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
            I = rgb(params, "intensity.value")
            _check_light_value(label, eid, "intensity", I)
            lights.append(Light(id=eid, kind="point", intensity=I, position=vec3(params["position"]), **common))
            departures.exact(f"emitter '{eid}'", "point light, I (W/sr), 1/d²")
        elif cls == "SpotLight":
            I = rgb(params, "intensity.value")
            _check_light_value(label, eid, "intensity", I)
            m = matrix(params["to_world"])
            cutoff = float(np.array(params["cutoff_angle"]).reshape(-1)[0])
            beam = float(np.array(params["beam_width"]).reshape(-1)[0])
            if not (math.isfinite(cutoff) and math.isfinite(beam) and 0 < cutoff <= 180 and 0 <= beam):
                raise InputError(label, f"emitter '{eid}': cone angles must be finite with 0 < cutoff_angle <= 180, "
                                        f"got cutoff_angle={cutoff}, beam_width={beam}")
            texture = _spot_texture(mi, em)
            to_local = tuple(tuple(float(x) for x in row) for row in np.linalg.inv(m[:3, :3]))
            lights.append(Light(id=eid, kind="spot", intensity=I, position=xform_point(m, (0, 0, 0)),
                                direction=xform_dir(m, (0, 0, 1)), cutoff_deg=cutoff,
                                beam_width_deg=min(beam, cutoff), texture=texture,
                                to_local=to_local if texture is not None else None, **common))
            if texture is not None:
                departures.exact(f"emitter '{eid}'", "projector spot: the spot's texture evaluated per point "
                                                     "(uv from the local direction, as Mitsuba's spot)")
            else:
                departures.exact(f"emitter '{eid}'", "spot light, Mitsuba's linear falloff")
        elif cls == "DirectionalEmitter":
            E = rgb(params, "irradiance.value")
            _check_light_value(label, eid, "irradiance", E)
            m = matrix(params["to_world"])
            lights.append(Light(id=eid, kind="directional", intensity=E, direction=xform_dir(m, (0, 0, 1)), **common))
            departures.exact(f"emitter '{eid}'", "directional light, irradiance E (W/m²)")
        elif cls == "AreaLight":
            L = rgb(params, "radiance.value")
            shape = _scene_shape(mi, loaded.scene, em.get_shape())
            if L is None:
                L = _mean_texture_radiance(params)
                notes.append(f"area emitter '{eid}': textured radiance replaced by its mean {L}")
                departures.approximate(f"emitter '{eid}'", f"textured radiance replaced by its mean {L}",
                                       "a point stand-in has one intensity")
            _check_light_value(label, eid, "radiance", L)
            points, formula = _area_points(mi, shape, L, eid, k, common)
            lights += points
            departures.approximate(f"emitter '{eid}'", f"area light replaced by {len(points)} point(s): {formula}",
                                   "the local model has point lights only")
        elif cls == "ConstantBackgroundEmitter":
            L = rgb(params, "radiance.value")
            _check_light_value(label, eid, "radiance", L)
            ambient += math.pi * np.array(L)
            sources.append(f"constant '{eid}': Ia = π·L = {tuple(round(math.pi * x, 6) for x in L)}")
            # exact only where nothing occludes the sky: Mitsuba's direct integrator shadows it
            departures.approximate(f"emitter '{eid}'", "constant environment as an unoccluded ambient term Ia = π·L",
                                   "the local ambient term has no occlusion")
        elif cls == "EnvironmentMapEmitter":
            L = _envmap_mean(params)
            _check_light_value(label, eid, "radiance", L)
            ambient += math.pi * np.array(L)
            sources.append(f"envmap '{eid}': Ia = π·mean(L) = {tuple(round(math.pi * x, 6) for x in L)}")
            departures.approximate(f"emitter '{eid}'", "mean radiance as ambient: Ia = π·(solid-angle mean of L)",
                                   "the map's directional variation is dropped")
        else:
            departures.unsupported(f"emitter '{eid}'", f"{cls}: no local-model equivalent", "refused")
            raise UnsupportedError(label, f"emitter '{eid}' of type '{cls}' has no local-model equivalent "
                                          "(supported: point, spot, directional, area, constant, envmap)")
    ids = [l.id for l in lights]
    for key in list(model.attenuation_by_light) + list(model.flaps):
        if key not in ids and not any(l.source == key for l in lights):
            raise InputError(label, f"model setting names light '{key}', which is not in the scene "
                                    f"(lights: {', '.join(sorted(set(l.source for l in lights))) or 'none'})")
    return lights, tuple(float(x) for x in ambient), "; ".join(sources), notes


def _scene_shape(mi, scene, shape):
    """The scene's own (fully typed) object for ``shape``: ``get_shape()`` returns a plain
    ``Shape`` handle without the mesh accessors."""
    import drjit as dr
    reg = lambda s: int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s)))[0])  # noqa: E731
    target = reg(shape)
    return next((s for s in scene.shapes() if reg(s) == target), shape)


def _spot_texture(mi, emitter):
    """The spot's ``texture`` object where it is spatially varying (a projector), else None.

    Mitsuba multiplies by the texture only when it varies over (u, v); the default is a uniform
    spectrum of 1.  The object is reached through the traversal (the emitter has no accessor).
    """
    for key, value in mi.traverse(emitter).properties.items():
        node = value[2]
        if key.startswith("texture.") and isinstance(node, mi.Texture) and node.is_spatially_varying():
            return node
    return None


def _area_points(mi, shape, L, eid, k, common):
    """Point stand-ins for an area emitter of radiance ``L`` on ``shape``; returns (lights, formula).

    See the module notes: a sphere is one isotropic point at its centre with I = L·π r²; a
    triangle mesh (``rectangle``, ``cube``, OBJ/PLY, …) is split into k² cells of equal area
    (:func:`_area_cells`), each one point at the cell's area-weighted centroid radiating
    I(θ) = L·|Σ_f A_f n_f|·cos θ about the cell's mean normal (= L·A_cell·cos θ where the cell is
    flat); a ``disk`` is k×k equal-area cells of its concentric parameterisation; other analytic
    shapes are k×k cells of ``sample_position`` (not derived: a departure named as such).
    """
    cls = shape.class_name()
    area = float(np.array(shape.surface_area()).reshape(-1)[0])
    if cls == "Sphere":
        m = matrix(mi.traverse(shape)["to_world"])
        r2 = area / (4.0 * math.pi)
        I = tuple(c * math.pi * r2 for c in L)
        return ([Light(id=eid, kind="point", intensity=I, position=xform_point(m, (0, 0, 0)),
                       radius=math.sqrt(r2), **common)],
                "sphere: one isotropic point at the centre, I = L·π r² (k ignored: exact outside the sphere "
                "for any k, but no penumbra)")
    if shape.is_mesh():
        cells = _area_cells(shape, k)
        out = []
        for q, (pos, vec) in enumerate(cells):
            size = float(np.linalg.norm(vec))
            if size <= 0:
                continue
            I = tuple(c * size for c in L)
            out.append(Light(id=eid if len(cells) == 1 else f"{eid}#{q}", kind="point", intensity=I,
                             position=tuple(float(x) for x in pos), normal=tuple(float(x) for x in vec / size),
                             **common))
        return out, ("k² equal-area cells of the mesh, each a point at its centroid with "
                     "I(θ) = L·|Σ A_f n_f|·cosθ about its mean normal (L·A_cell·cosθ where flat)")
    j, i = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    u = ((i.reshape(-1) + 0.5) / k).astype(np.float32)
    v = ((j.reshape(-1) + 0.5) / k).astype(np.float32)
    ps = shape.sample_position(0.0, mi.Point2f(u, v))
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
    if cls == "Disk":
        return out, "disk: k×k equal-area cells (concentric map), each I(θ) = L·A/k²·cosθ at the cell's centre"
    return out, (f"{cls}: k×k cells of sample_position, each I(θ) = L·A/k²·cosθ (not derived for this shape: "
                 "curved emitters radiate differently)")


def _subtriangles(P, F, target):
    """Split every triangle into s² congruent sub-triangles (s from ``target`` in all); return
    their centroids (M×3) and area vectors A·n (M×3) — exact area weights for any s."""
    s = max(1, int(math.ceil(math.sqrt(target / max(len(F), 1)))))
    s = min(s, 64)
    v0, v1, v2 = (P[F[:, c]] for c in range(3))
    avec = 0.5 * np.cross(v1 - v0, v2 - v0) / (s * s)
    bary = []
    for a in range(s):
        for b in range(s - a):
            bary.append(((a + 1 / 3) / s, (b + 1 / 3) / s))
            if a + b < s - 1:
                bary.append(((a + 2 / 3) / s, (b + 2 / 3) / s))
    bary = np.array(bary)
    cent = (v0[:, None, :] + bary[None, :, 0, None] * (v1 - v0)[:, None, :]
            + bary[None, :, 1, None] * (v2 - v0)[:, None, :])
    return cent.reshape(-1, 3), np.repeat(avec, len(bary), axis=0)


def _equal_split(order, weights, parts):
    """Indices of ``order`` cut into ``parts`` runs of (nearly) equal total weight."""
    cum = np.cumsum(weights[order])
    edges = np.searchsorted(cum, cum[-1] * np.arange(1, parts) / parts)
    return np.split(order, edges)


def _area_cells(shape, k):
    """k² cells of equal area over a triangle mesh emitter: (centroid, Σ A_f n_f) per cell.

    The mesh is cut into k slabs of equal area along its principal axis (area-weighted PCA of
    the surface), each slab into k cells along the second axis; k = 1 is the whole emitter
    (its area-weighted centroid and mean normal).
    """
    P = np.array(shape.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
    F = np.array(shape.faces_buffer(), dtype=np.int64).reshape(-1, 3)
    cent, avec = _subtriangles(P, F, 256 * k * k)
    w = np.linalg.norm(avec, axis=1)
    if k == 1:
        return [(w @ cent / w.sum(), avec.sum(axis=0))]
    mean = w @ cent / w.sum()
    d = cent - mean
    cov = (d * w[:, None]).T @ d
    _, vecs = np.linalg.eigh(cov)
    e1, e2 = vecs[:, 2], vecs[:, 1]
    cells = []
    for slab in _equal_split(np.argsort(d @ e1, kind="stable"), w, k):
        for cell in _equal_split(slab[np.argsort(d[slab] @ e2, kind="stable")], w, k):
            if len(cell):
                cells.append((w[cell] @ cent[cell] / w[cell].sum(), avec[cell].sum(axis=0)))
    return cells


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


