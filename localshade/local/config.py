"""The local-model configuration: every choice the classic model leaves open, typed.

A :class:`LocalModel` is frozen; presets are :data:`PRESETS` (``textbook``, ``physical``) and
any field is overridden by ``KEY=VALUE`` strings (:func:`apply_overrides`), the same syntax the
CLI's ``--set`` and a suite's ``[case.set]`` use.

Units: the textbook intensity ``I`` becomes radiance ``L = I/π`` (``docs/design.md`` §2), so with
``Kd = ρd`` the Lambert term equals Mitsuba's diffuse BSDF exactly.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields, replace
from typing import Literal, get_args

from localshade.errors import InputError

Shading = Literal["unlit", "flat", "gouraud", "phong"]
Specular = Literal["phong", "blinn", "none"]
Normalisation = Literal["none", "energy", "energy_approx"]
SpotFalloff = Literal["mitsuba", "cone", "warn"]
Ambient = Literal["none", "constant"]
AmbientKa = Literal["diffuse", "diffuse+specular"]
Interpolation = Literal["perspective", "affine"]
VertexNormals = Literal["mesh", "uniform", "area", "angle"]

#: (c1, c2, c3) of fatt = min(1/(c1 + c2·d + c3·d²), 1); ``None`` means the physical 1/d² (no clamp).
Attenuation = "tuple[float, float, float] | None"


@dataclass(frozen=True)
class LocalModel:
    """Configuration of the local illumination model.

    ===================  ==========================================================  ==========
    field                meaning                                                     physical
    ===================  ==========================================================  ==========
    shading              ``unlit`` (Kd only), ``flat`` (one illumination per face:   phong
                         face normal at the centroid), ``gouraud`` (illumination at
                         the vertices, colours interpolated), ``phong`` (normals
                         interpolated, illumination per sample)
    specular             ``phong`` :math:`(R·V)^n`, ``blinn`` :math:`(N·H)^n`,        phong
                         ``none``
    normalisation        ``none``: :math:`K_s (R·V)^n`; ``energy``: modified Phong    energy
                         :math:`ρ_s (n+2)/(2π) \\cos^n α` (Lafortune & Willems 1994),
                         Blinn exact :math:`(n+2)(n+4)/(8π(2^{-n/2}+n))`;
                         ``energy_approx``: Blinn :math:`(n+8)/(8π)`
    specular_cosine      multiply the specular term by N·L (missing in the textbook)  True
    attenuation          default (c1, c2, c3) for every light, or None = 1/d²         None
    attenuation_by_light per-light-id (c1, c2, c3) overrides                          {}
    attenuation_clamp    apply the seed's ``min(…, 1)``                               —
    spot_falloff         ``mitsuba`` (linear in angle), ``cone`` (hard cone at the    mitsuba
                         cutoff δ), ``warn`` (:math:`\\cos^p` of the angle to the axis,
                         zero outside δ; Warn 1983)
    warn_exponent        p for ``warn``                                              —
    ambient              ``constant``: :math:`K_a I_a` once, :math:`I_a = π L_{env}`   constant
    ambient_ka           Ka = ``diffuse`` (ρd) or ``diffuse+specular`` (ρd+ρs: the      diffuse+spec
                         unoccluded environment of the phong BSDF at normal incidence)
    ambient_intensity    extra Ia (textbook intensity) added to the scene's env        0
    shadows              visibility to each light (shadow rays); the local model has    False
                         none
    interpolation        ``perspective``-correct or screen-space ``affine``            perspective
    vertex_normals       ``mesh`` (the file's normals, face normals if none),           mesh
                         ``uniform`` (average of adjacent face normals, the seed),
                         ``area``- or ``angle``-weighted averages
    area_light_points    k: an area emitter becomes k×k stratified point lights         1
    tessellate           sphere/disk → triangle mesh with this many segments (0: refuse  0
                         flat/Gouraud on analytic shapes)
    flaps                per-light-id list of homogeneous planes (A,B,C,D):              {}
                         light reaches P only where P·N >= 0 for all
    two_sided            shade back faces with the flipped normal                       False
    ===================  ==========================================================  ==========
    """

    shading: Shading = "phong"
    specular: Specular = "phong"
    normalisation: Normalisation = "energy"
    specular_cosine: bool = True
    attenuation: tuple[float, float, float] | None = None
    attenuation_by_light: dict = field(default_factory=dict)
    attenuation_clamp: bool = True
    spot_falloff: SpotFalloff = "mitsuba"
    warn_exponent: float = 8.0
    ambient: Ambient = "constant"
    ambient_ka: AmbientKa = "diffuse+specular"
    ambient_intensity: float = 0.0
    shadows: bool = False
    interpolation: Interpolation = "perspective"
    vertex_normals: VertexNormals = "mesh"
    area_light_points: int = 1
    tessellate: int = 0
    flaps: dict = field(default_factory=dict)
    two_sided: bool = False

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            opts = _choices(f.name)
            if opts and v not in opts:
                raise InputError(f"model.{f.name}", f"'{v}' is not one of {', '.join(opts)}")
        for name in ("warn_exponent", "ambient_intensity"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"model.{name}", f"must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.area_light_points, int) and 1 <= self.area_light_points <= 64):
            raise InputError("model.area_light_points", f"must be an integer in 1..64, got {self.area_light_points!r}")
        if not (isinstance(self.tessellate, int) and (self.tessellate == 0 or 3 <= self.tessellate <= 4096)):
            raise InputError("model.tessellate", f"must be 0 or an integer in 3..4096, got {self.tessellate!r}")
        _check_attenuation("model.attenuation", self.attenuation)
        for k, v in self.attenuation_by_light.items():
            _check_attenuation(f"model.attenuation.{k}", v)
        for k, planes in self.flaps.items():
            for p in planes:
                if len(p) != 4 or not all(math.isfinite(x) for x in p):
                    raise InputError(f"model.flaps.{k}", f"each flap plane needs 4 finite numbers A,B,C,D, got {p!r}")

    def attenuation_for(self, light_id: str):
        """(c1, c2, c3) for ``light_id`` or None for the physical 1/d²."""
        return self.attenuation_by_light.get(light_id, self.attenuation)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        return d


_CHOICES = {
    "shading": get_args(Shading), "specular": get_args(Specular),
    "normalisation": get_args(Normalisation), "spot_falloff": get_args(SpotFalloff),
    "ambient": get_args(Ambient), "ambient_ka": get_args(AmbientKa),
    "interpolation": get_args(Interpolation), "vertex_normals": get_args(VertexNormals),
}


def _choices(name):
    return _CHOICES.get(name)


def _check_attenuation(where, c):
    if c is None:
        return
    if len(c) != 3 or not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in c):
        raise InputError(where, f"attenuation needs three finite constants c1,c2,c3 >= 0, got {c!r}")
    if c[0] == c[1] == c[2] == 0:
        raise InputError(where, "attenuation constants c1, c2, c3 are all zero (1/0)")


#: The seed's formulas: unnormalised Phong lobe, no N·L on the specular term, the clamped
#: polynomial attenuation (here c = (0, 0, 1): inverse square, clamped at 1 inside d < 1),
#: a hard cone, Ka = Kd, no shadows.
TEXTBOOK = LocalModel(shading="phong", specular="phong", normalisation="none", specular_cosine=False,
                      attenuation=(0.0, 0.0, 1.0), attenuation_clamp=True, spot_falloff="cone",
                      ambient="constant", ambient_ka="diffuse", shadows=False)

#: Every term radiometrically consistent, still local (no shadows).
PHYSICAL = LocalModel()

PRESETS = {"textbook": TEXTBOOK, "physical": PHYSICAL}


def preset(name: str) -> LocalModel:
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError("--model", f"unknown preset '{name}' (choose from {', '.join(PRESETS)})") from None


# ---- KEY=VALUE overrides -------------------------------------------------------------------

def _parse_bool(key, s):
    t = str(s).strip().lower()
    if t in ("1", "true", "yes", "on"):
        return True
    if t in ("0", "false", "no", "off"):
        return False
    raise InputError(f"--set {key}", f"expected true/false, got '{s}'")


def _parse_float(key, s):
    try:
        v = float(s)
    except (TypeError, ValueError):
        raise InputError(f"--set {key}", f"expected a number, got '{s}'") from None
    if not math.isfinite(v) or v < 0:
        raise InputError(f"--set {key}", f"must be a finite number >= 0, got '{s}'")
    return v


def _parse_int(key, s):
    try:
        return int(str(s))
    except ValueError:
        raise InputError(f"--set {key}", f"expected an integer, got '{s}'") from None


def _parse_triple(key, s):
    if isinstance(s, (list, tuple)):
        parts = list(s)
    else:
        t = str(s).strip()
        if t.lower() in ("physical", "inverse_square", "none"):
            return None
        parts = t.split(",")
    if len(parts) != 3:
        raise InputError(f"--set {key}", f"expected c1,c2,c3 (three numbers) or 'physical', got '{s}'")
    return tuple(_parse_float(key, p) for p in parts)


def _parse_planes(key, s):
    if isinstance(s, (list, tuple)):
        planes = [list(p) for p in s]
    else:
        planes = [p.split(",") for p in str(s).split(";") if p.strip()]
    out = []
    for p in planes:
        try:
            vals = tuple(float(x) for x in p)
        except ValueError:
            raise InputError(f"--set {key}", f"flap planes are 'A,B,C,D;A,B,C,D', got '{s}'") from None
        if len(vals) != 4 or not all(math.isfinite(x) for x in vals):
            raise InputError(f"--set {key}", f"each flap plane needs 4 finite numbers, got '{s}'")
        out.append(vals)
    return tuple(out)


def apply_overrides(model: LocalModel, items) -> LocalModel:
    """Return ``model`` with ``KEY=VALUE`` overrides applied.

    ``items`` is an iterable of ``"KEY=VALUE"`` strings or a mapping.  Keys are field names;
    ``attenuation.<light_id>=c1,c2,c3`` and ``flaps.<light_id>=A,B,C,D;...`` address one light.
    Unknown keys raise :class:`InputError` with the valid names.
    """
    pairs = list(items.items()) if isinstance(items, dict) else []
    if not isinstance(items, dict):
        for it in items:
            if "=" not in it:
                raise InputError(f"--set {it}", "expected KEY=VALUE")
            k, v = it.split("=", 1)
            pairs.append((k.strip(), v.strip()))
    names = {f.name: f for f in fields(LocalModel)}
    changes: dict = {}
    att = dict(model.attenuation_by_light)
    flaps = dict(model.flaps)
    for key, val in pairs:
        base, _, light = key.partition(".")
        if base == "attenuation" and light:
            att[light] = _parse_triple(key, val)
            continue
        if base == "flaps" and light:
            flaps[light] = _parse_planes(key, val)
            continue
        if key not in names or key in ("attenuation_by_light", "flaps"):
            import difflib
            near = difflib.get_close_matches(key, names, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise InputError(f"--set {key}", f"unknown local-model setting{hint}; valid: "
                             + ", ".join(n for n in names if n not in ("attenuation_by_light",)))
        # the kind of a field is the type of its default (field annotations are strings here,
        # and other libraries may resolve them in place)
        typ = type(getattr(PHYSICAL, key)).__name__
        if key == "attenuation":
            changes[key] = _parse_triple(key, val)
        elif typ == "bool":
            changes[key] = val if isinstance(val, bool) else _parse_bool(key, val)
        elif typ == "float":
            changes[key] = float(val) if isinstance(val, (int, float)) and not isinstance(val, bool) else _parse_float(key, val)
        elif typ == "int":
            changes[key] = val if isinstance(val, int) and not isinstance(val, bool) else _parse_int(key, val)
        else:
            changes[key] = str(val)
    changes["attenuation_by_light"] = att
    changes["flaps"] = flaps
    return replace(model, **changes)
