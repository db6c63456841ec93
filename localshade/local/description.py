"""The local scene description: what the local model knows about a scene, as plain data.

Built once per render by :mod:`localshade.local.scene_import` from a Mitsuba scene; read by
:mod:`localshade.local.lights`, :mod:`localshade.local.illumination` and :mod:`localshade.local.shading`.
Nothing here refers to Mitsuba emitters or BSDFs, so the physics of the local model can be
tested without them.

Conventions: world space; directions are unit vectors; ``to_light`` and ``to_viewer`` point
*away* from the shaded point (pbrt's and Mitsuba's ``wi``/``wo`` are avoided on purpose).
Light quantities are textbook intensities per RGB channel: ``intensity`` in W·sr⁻¹ for point,
spot and area-approximation lights, irradiance in W·m⁻² for directional lights.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from localshade.local.departures import Departures

LightKind = Literal["point", "spot", "directional"]


@dataclass(frozen=True)
class Light:
    """One local light (a handful per scene; Python floats, unrolled into the kernel)."""

    id: str
    kind: LightKind
    intensity: tuple[float, float, float]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: travel direction for directional lights; beam axis for spots
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    cutoff_deg: float = 180.0
    beam_width_deg: float = 180.0
    #: for points standing in for a flat area-emitter cell: I(θ) = intensity · max(cos θ, 0) about
    #: ``normal``; ``None``: isotropic (point and spot lights, the centre of a sphere emitter)
    normal: tuple[float, float, float] | None = None
    #: the Mitsuba emitter this light comes from (several lights may share one)
    source: str = ""
    attenuation: tuple[float, float, float] | None = None
    flaps: tuple[tuple[float, float, float, float], ...] = ()
    #: projector spot: the spot's ``texture`` (an ``mi.Texture``) multiplies the intensity at
    #: :math:`(u, v) = (½ + ½\,x/(z\tan δ),\; ½ + ½\,y/(z\tan δ))`, ``(x, y, z)`` the direction
    #: light → point in the spot's local frame (Mitsuba's ``spot``, δ the cutoff angle)
    texture: Any = field(default=None, compare=False)
    #: a point standing in for a spherical emitter sits at its centre: shadow rays stop this
    #: far short of ``position`` (at the sphere's surface), so the emitter does not shadow itself
    radius: float = 0.0
    #: rows of the inverse of the spot's ``to_world`` linear part (world → local directions)
    to_local: tuple[tuple[float, float, float], ...] | None = None


@dataclass(frozen=True)
class Material:
    """Local Phong parameters of one shape (see :mod:`localshade.local.materials`)."""

    kd: tuple[float, float, float]
    ks: tuple[float, float, float]
    exponent: float
    two_sided: bool = False
    #: object whose ``eval_diffuse_reflectance(si, active)`` replaces ``kd`` at each point
    #: (the BSDF itself; ``None``: constant)
    kd_texture: Any = None
    #: ``mi.Texture`` whose ``eval(si, active)`` replaces ``ks`` at each point (``None``: constant)
    ks_texture: Any = None
    #: ``mi.Texture`` whose ``eval_1(si, active)`` replaces ``exponent`` at each point
    exponent_texture: Any = None
    #: how this came from the scene's BSDF, for ``localshade info``
    mapping: str = ""
    bsdf: str = ""
    supported: bool = True


@dataclass
class MeshData:
    """All triangle meshes concatenated, world space, as Dr.Jit arrays.

    ``faces`` hold global vertex indices; face ``f`` of shape ``s`` is row
    ``face_offset[s] + f``.  ``vertex_normals`` follow the model's ``vertex_normals`` rule.
    """

    positions: Any      # mi.Point3f, one per vertex
    vertex_normals: Any  # mi.Normal3f, unit
    faces: Any          # mi.Vector3u
    face_normals: Any   # mi.Normal3f, unit, geometric (right-handed winding)
    vertex_count: int = 0
    face_count: int = 0
    #: shape groups (``shapegroup`` + ``instance``): the meshes inside a group are stored once,
    #: in the group's space, and placed per hit by the instance's ``to_world``.
    #: ``instance_lookup`` maps the Mitsuba registry id of ``si.instance`` to a slot (0: not
    #: instanced); ``instance_rows``/``instance_normal_rows`` hold, per slot, the three rows of
    #: the 3×4 affine matrix and of the normal matrix :math:`M^{-T}` (``mi.Vector4f`` each; slot
    #: 0 is the identity).  ``None`` where the scene has no instances.
    instance_lookup: Any = None
    instance_rows: Any = None
    instance_normal_rows: Any = None


@dataclass
class ShapeInfo:
    id: str
    kind: str             # Mitsuba class name, e.g. PLYMesh, Sphere
    is_mesh: bool
    face_offset: int
    face_count: int
    vertex_count: int
    emitter: str | None = None
    #: inside a shape group (its mesh is in the group's space; see :class:`MeshData`)
    instanced: bool = False


@dataclass
class LocalScene:
    """Everything the local model needs, produced once per render."""

    lights: list[Light]
    materials: list[Material]      # one per shape, same order as ``shapes``
    shapes: list[ShapeInfo]
    mesh: MeshData | None
    #: ambient intensity Ia (textbook units, = π · mean environment radiance), RGB
    ambient: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ambient_source: str = ""
    #: Mitsuba registry id of each shape → index into ``shapes`` (a Dr.Jit UInt32 table)
    shape_lookup: Any = None
    camera_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_forward: tuple[float, float, float] = (0.0, 0.0, 1.0)
    #: False for an orthographic camera, where screen-space and world-space interpolation agree
    camera_perspective: bool = True
    notes: list[str] = field(default_factory=list)
    #: how each object of the scene is reproduced (:mod:`localshade.local.departures`)
    departures: Departures = field(default_factory=Departures)
