"""Mitsuba scene → local scene description (:class:`~localshade.local.description.LocalScene`).

The one entry point that reads a Mitsuba scene for the local model: lights and ambient
(:mod:`~localshade.local.light_import`), shapes, meshes and materials
(:mod:`~localshade.local.mesh_import`, :mod:`~localshade.local.materials`) and the camera.
"""
from __future__ import annotations

from localshade.errors import InputError
from localshade.local.config import LocalModel
from localshade.local.departures import Departures
from localshade.local.description import LocalScene
from localshade.local.light_import import import_lights, light_source_id
from localshade.local.mesh_import import import_shapes, vertex_normals
from localshade.local.traversal import matrix, xform_dir, xform_point
from localshade.scene.loading import LoadedScene

__all__ = ["import_scene", "light_source_id", "vertex_normals"]


def import_scene(loaded: LoadedScene, model: LocalModel, *, unsupported: str = "error") -> LocalScene:
    """Build the local scene description for ``loaded`` under ``model``."""
    import mitsuba as mi
    if unsupported not in ("error", "mask"):
        raise InputError("--unsupported", f"expected 'error' or 'mask', got '{unsupported}'")
    departures = Departures()
    lights, ambient, amb_src, notes = import_lights(mi, loaded, model, departures)
    shapes, materials, mesh, lookup = import_shapes(mi, loaded, model, unsupported, departures)
    m = matrix(loaded.sensor.world_transform())
    return LocalScene(lights=lights, materials=materials, shapes=shapes, mesh=mesh, ambient=ambient,
                      ambient_source=amb_src, shape_lookup=lookup,
                      camera_position=xform_point(m, (0, 0, 0)), camera_forward=xform_dir(m, (0, 0, 1)),
                      camera_perspective=loaded.sensor.class_name() != "OrthographicCamera",
                      notes=notes, departures=departures)
