"""Mitsuba scene → local scene description (:class:`~localshade.local.description.LocalScene`).

The one entry point that reads a Mitsuba scene for the local model: lights and ambient
(:mod:`~localshade.local.light_import`), shapes, meshes and materials
(:mod:`~localshade.local.mesh_import`, :mod:`~localshade.local.materials`) and the camera.

It also classifies every object once (:mod:`localshade.local.departures`, ``docs/design.md`` §6):
the sensor, film, sampler and the scene's integrator here; emitters, shapes, instances and BSDFs
by the importers that read them.  Objects shared identically by both renderers (the rebuilt box
filter, the sampler, the scene's own integrator, which neither renderer runs) are *exact*, with
what was replaced in the detail: they change the image of both sides alike, not the comparison.
Whatever an importer did not classify is classified here (:func:`_classify_rest`), so no object
of the scene goes unrecorded.
"""
from __future__ import annotations

from localshade.errors import InputError
from localshade.local.config import LocalModel
from localshade.local.departures import Departures, Params
from localshade.local.description import LocalScene
from localshade.local.light_import import import_lights, light_source_id
from localshade.local.materials import map_bsdf
from localshade.local.mesh_import import import_shapes, vertex_normals
from localshade.local.traversal import as_rgb, matrix, xform_dir, xform_point
from localshade.scene.loading import LoadedScene

__all__ = ["import_scene", "light_source_id", "vertex_normals", "classify_camera"]

#: sensor parameters the shared sensor rebuild reads (``localshade.scene.loading``); the rest of a
#: static camera (shutter times) does not change a still image of a static scene
_SENSOR_READ = ("near_clip", "far_clip", "x_fov", "principal_point_offset_x", "principal_point_offset_y",
                "to_world", "aperture_radius", "focus_distance", "shutter_open", "shutter_open_time")


def import_scene(loaded: LoadedScene, model: LocalModel, *, unsupported: str = "error") -> LocalScene:
    """Build the local scene description for ``loaded`` under ``model``."""
    import mitsuba as mi
    if unsupported not in ("error", "mask"):
        raise InputError("--unsupported", f"expected 'error' or 'mask', got '{unsupported}'")
    departures = Departures()
    classify_camera(mi, loaded, departures)
    lights, ambient, amb_src, notes = import_lights(mi, loaded, model, departures)
    shapes, materials, mesh, lookup = import_shapes(mi, loaded, model, unsupported, departures)
    _classify_rest(mi, loaded, model, departures)
    m = matrix(loaded.sensor.world_transform())
    return LocalScene(lights=lights, materials=materials, shapes=shapes, mesh=mesh, ambient=ambient,
                      ambient_source=amb_src, shape_lookup=lookup,
                      camera_position=xform_point(m, (0, 0, 0)), camera_forward=xform_dir(m, (0, 0, 1)),
                      camera_perspective=loaded.sensor.class_name() != "OrthographicCamera",
                      notes=notes, departures=departures)


def _ints(v) -> tuple[int, ...]:
    return tuple(int(x) for x in v)


def classify_camera(mi, loaded: LoadedScene, departures: Departures) -> None:
    """Sensor, film, sampler and the scene's integrator."""
    base = loaded.scene.sensors()[0]
    used = loaded.sensor
    p = Params(base, exclude=("film", "sampler"))
    for key in _SENSOR_READ:
        p.get(key)
    departures.exact("sensor", f"{base.class_name()}: the same camera in both renderers")
    p.record_unused(departures, "sensor", why="the shared sensor rebuild does not carry it over")
    film, ufilm = base.film(), used.film()
    parts = [f"{film.class_name()} {'x'.join(map(str, _ints(film.size())))}"]
    if film.class_name() != "HDRFilm":
        departures.approximate("film", f"{film.class_name()} replaced by an RGBA hdrfilm in both renderers",
                               "localshade compares linear RGB images")
    rf = film.rfilter().class_name()
    if rf != "BoxFilter":
        parts.append(f"rfilter {rf} replaced by box in both renderers (registration)")
    if tuple(loaded.resolution) != _ints(film.crop_size()):
        parts.append(f"resolution overridden to {loaded.resolution[0]}x{loaded.resolution[1]}")
    crop = _ints(film.crop_offset()) != (0, 0) or _ints(film.crop_size()) != _ints(film.size())
    if crop:
        ox, oy = _ints(film.crop_offset())
        cw, ch = _ints(film.crop_size())
        w, h = _ints(film.size())
        honoured = (_ints(ufilm.crop_offset()) == (ox, oy) and _ints(ufilm.size()) == (w, h)
                    and _ints(ufilm.crop_size()) == (cw, ch))
        if honoured:
            parts.append(f"crop window {cw}x{ch}+{ox}+{oy} of {w}x{h} honoured")
        else:
            departures.approximate("film", f"crop window {cw}x{ch}+{ox}+{oy} of {w}x{h} not honoured: the whole "
                                           f"view is rendered at {ufilm.crop_size()[0]}x{ufilm.crop_size()[1]}",
                                   "the shared sensor rebuild drops the crop, in both renderers alike")
    departures.exact("film", "; ".join(parts))
    sampler = base.sampler()
    departures.exact("sampler", f"{sampler.class_name()} shared by both renderers at {loaded.spp} spp")
    integ = loaded.scene.integrator()
    if integ is not None:
        name = integ.class_name()
        departures.exact("integrator", f"the scene's {name} is run by neither renderer: the reference is "
                                       "localshade's (reference --integrator, default direct)")


def _classify_rest(mi, loaded: LoadedScene, model: LocalModel, departures: Departures) -> None:
    """Classify the emitters, shapes, instances and BSDFs the importers did not record."""
    for idx, em in enumerate(loaded.scene.emitters()):
        eid = light_source_id(em, idx)
        obj = f"emitter '{eid}'"
        if departures.has(obj):
            continue
        _classify_emitter(em, obj, model, departures)
    for idx, sh in enumerate(loaded.scene.shapes()):
        sid = sh.id() or f"shape{idx}"
        cls = sh.class_name()
        if cls == "Instance":
            if not (departures.has(f"instance '{sid}'") or departures.has(f"shape '{sid}'")):
                departures.approximate(f"instance '{sid}'", "the shapegroup's materials are not reproduced: the "
                                                           "instance shades with its own default BSDF",
                                       "instances are not resolved by the mesh import")
            continue
        if not departures.has(f"shape '{sid}'"):
            geo = "triangle mesh" if sh.is_mesh() else f"analytic {cls}"
            departures.exact(f"shape '{sid}'", geo)
        for side, medium in (("interior", sh.interior_medium()), ("exterior", sh.exterior_medium())):
            if medium is not None:
                departures.approximate(f"shape '{sid}'", f"{side} medium {medium.class_name()} ignored",
                                       "neither the local model nor Mitsuba's direct traces participating media")
        if not any(e.object.endswith(f"(shape '{sid}')") for e in departures.entries):
            map_bsdf(sh.bsdf(), shape_id=sid, scene_path=loaded.label, unsupported="mask", departures=departures)


def _classify_emitter(em, obj: str, model: LocalModel, departures: Departures) -> None:
    cls = em.class_name()
    p = Params(em)
    if cls == "PointLight":
        p.get("position"), p.consume("intensity")
        departures.exact(obj, "point light")
    elif cls == "SpotLight":
        for k in ("to_world", "cutoff_angle", "beam_width"):
            p.get(k)
        p.consume("intensity")
        textured = p.is_texture("texture")
        scale = as_rgb(p.get("texture.value"), (1.0,) * 3)
        p.consume("texture")
        if textured or any(abs(c - 1.0) > 1e-7 for c in scale):
            departures.approximate(obj, "projection texture ignored", "the local spot light has no texture")
        else:
            departures.exact(obj, "spot light, Mitsuba's linear-in-angle falloff")
    elif cls == "DirectionalEmitter":
        p.get("to_world"), p.consume("irradiance")
        departures.exact(obj, "directional light")
    elif cls == "AreaLight":
        p.consume("radiance")
        k = model.area_light_points
        departures.approximate(obj, f"area light replaced by {k * k} point light{'s' if k > 1 else ''}",
                               "the local model has point lights only")
    elif cls == "ConstantBackgroundEmitter":
        p.consume("radiance")
        departures.approximate(obj, "constant environment as an unoccluded ambient term Ia = π·L",
                               "the local ambient term has no occlusion")
    elif cls == "EnvironmentMapEmitter":
        p.consume("data", "bitmap", "scale", "to_world")
        departures.approximate(obj, "environment map as an unoccluded ambient term of its mean radiance",
                               "the local ambient term is constant")
    else:
        departures.unsupported(obj, f"{cls} has no local-model equivalent")
        return
    p.record_unused(departures, obj)
