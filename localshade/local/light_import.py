"""Mitsuba emitters → local lights and the ambient term.

Emitter mapping (``docs/design.md`` §2):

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
            shape = em.get_shape()
            if L is None:
                L = _mean_texture_radiance(params)
                notes.append(f"area emitter '{eid}': textured radiance replaced by its mean {L}")
                departures.approximate(f"emitter '{eid}'", f"textured radiance replaced by its mean {L}",
                                       "a point stand-in has one intensity")
            _check_light_value(label, eid, "radiance", L)
            points, formula = _area_points(mi, shape, L, eid, k, common)
            lights += points
            departures.approximate(f"emitter '{eid}'", f"area light replaced by {k}×{k} points: {formula}",
                                   "the local model has point lights only")
        elif cls == "ConstantBackgroundEmitter":
            L = rgb(params, "radiance.value")
            _check_light_value(label, eid, "radiance", L)
            ambient += math.pi * np.array(L)
            sources.append(f"constant '{eid}': Ia = π·L = {tuple(round(math.pi * x, 6) for x in L)}")
            departures.exact(f"emitter '{eid}'", "constant environment: ambient Ia = π·L")
        elif cls == "EnvironmentMapEmitter":
            L = _envmap_mean(params)
            _check_light_value(label, eid, "radiance", L)
            ambient += math.pi * np.array(L)
            sources.append(f"envmap '{eid}': Ia = π·mean(L) = {tuple(round(math.pi * x, 6) for x in L)}")
            departures.approximate(f"emitter '{eid}'", "mean radiance as ambient: Ia = π·(solid-angle mean of L)",
                                   "the map's directional variation is dropped")
        else:
            raise UnsupportedError(label, f"emitter '{eid}' of type '{cls}' has no local-model equivalent "
                                          "(supported: point, spot, directional, area, constant, envmap)")
    ids = [l.id for l in lights]
    for key in list(model.attenuation_by_light) + list(model.flaps):
        if key not in ids and not any(l.source == key for l in lights):
            raise InputError(label, f"model setting names light '{key}', which is not in the scene "
                                    f"(lights: {', '.join(sorted(set(l.source for l in lights))) or 'none'})")
    return lights, tuple(float(x) for x in ambient), "; ".join(sources), notes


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
    return out, "I(θ) = L·A/k²·cosθ"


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


