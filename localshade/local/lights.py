"""Light evaluation at shading points: direction, attenuation, spot falloff, flaps.

Pure Dr.Jit math over arrays of points; one call per light (a handful per scene, unrolled
into one kernel).  Returns the *received* textbook intensity :math:`I'_L = I_L · f_{att}(d)`
(per RGB channel) and the unit direction ``to_light``.

Attenuation (seed, with Foley's min): :math:`f_{att}(d) = \\min(1/(c_1 + c_2 d + c_3 d^2), 1)`;
physical: :math:`1/d^2` (what Mitsuba's point and spot emitters do).

Spot falloff, θ = angle between the beam axis and the direction light → point:

* ``mitsuba``: 1 for θ ≤ beam_width, :math:`(δ-θ)/(δ-\\text{beam\\_width})` out to the cutoff δ,
  0 beyond (Mitsuba's ``spot``, linear in angle);
* ``cone``: 1 inside the cone of half-angle δ, 0 outside (the seed's cone);
* ``warn``: :math:`\\cos^p θ` inside δ, 0 outside (Warn 1983).

Flaps (seed): the light reaches P only where :math:`P_h · N_i ≥ 0` for every homogeneous plane
:math:`N_i = (A, B, C, D)`, :math:`P_h = (x, y, z, 1)`.

Every per-light number (position, direction, intensity, attenuation constants, cone angles, flap
planes) enters the kernel through :func:`drjit.opaque` (made once per value:
:func:`localshade.local.constants.opaque`), not as a literal: a study that sweeps a light's
intensity, position or attenuation then reuses one compiled kernel instead of compiling one per
value.  Derived constants (cosines of the cone angles, ``1/(δ - beam_width)``) are still
computed in Python, in double precision, exactly as before, and only then made opaque, so the
values in the kernel are unchanged.  Model settings (``warn_exponent``: ``dr.power`` with a
Python number takes a different code path) stay literals.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

from localshade.local.config import LocalModel
from localshade.local.constants import opaque
from localshade.local.description import Light


@dataclass
class LightSample:
    """What one light delivers at a batch of points."""

    to_light: mi.Vector3f     # unit, from the point towards the light
    intensity: mi.Color3f     # I_L · f_att (· falloff), textbook units


def _opaque(x: float) -> mi.Float:
    """A per-light scalar as a kernel input rather than a literal (see the module notes)."""
    return opaque(mi.Float, float(x))


def attenuation(d, constants, *, clamp: bool = True):
    """:math:`f_{att}(d)`; ``constants`` None → :math:`1/d^2`."""
    if constants is None:
        return dr.rcp(dr.square(d))
    c1, c2, c3 = (_opaque(c) for c in constants)
    f = dr.rcp(c1 + c2 * d + c3 * dr.square(d))
    return dr.minimum(f, 1.0) if clamp else f


def spot_falloff(cos_theta, light: Light, model: LocalModel):
    """Spot falloff for cos θ (θ from the beam axis); see the module notes."""
    cutoff = math.radians(light.cutoff_deg)
    cos_cutoff = math.cos(cutoff)
    inside = cos_theta > _opaque(cos_cutoff)
    if model.spot_falloff == "cone":
        f = mi.Float(1.0)
    elif model.spot_falloff == "warn":
        f = dr.power(dr.maximum(cos_theta, 0.0), model.warn_exponent)
    else:
        beam = math.radians(light.beam_width_deg)
        if cutoff - beam <= 0:
            f = mi.Float(1.0)
        else:
            lin = (_opaque(cutoff) - dr.acos(dr.clip(cos_theta, -1.0, 1.0))) * _opaque(1.0 / (cutoff - beam))
            f = dr.select(cos_theta >= _opaque(math.cos(beam)), 1.0, lin)
    return dr.select(inside, f, 0.0)


def projection(light: Light, from_light, position, active) -> mi.Color3f:
    """The projector spot's texture in the direction ``from_light`` (light → point, world).

    As Mitsuba's ``spot``: the direction is taken to the spot's local frame (inverse of
    ``to_world``), :math:`u = ½ + ½\\,x/(z\\tan δ)`, :math:`v = ½ + ½\\,y/(z\\tan δ)`, and the
    texture is evaluated there, only where the falloff is non-zero (elsewhere 0).
    """
    rows = [opaque(mi.Vector3f, r) for r in light.to_local]
    x, y, z = (dr.dot(r, from_light) for r in rows)
    uv_factor = _opaque(math.tan(math.radians(light.cutoff_deg)))
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.p = position
    si.uv = mi.Point2f(0.5 + 0.5 * x / (z * uv_factor), 0.5 + 0.5 * y / (z * uv_factor))
    active = mi.Bool(active[0] | active[1] | active[2])
    return dr.select(active, mi.Color3f(light.texture.eval(si, active)), 0.0)


def flap_mask(p, planes) -> mi.Bool:
    """True where ``p`` is on the non-negative side of every homogeneous plane."""
    m = mi.Bool(True)
    for plane in planes:
        a, b, c, d = (_opaque(x) for x in plane)
        m &= (p.x * a + p.y * b + p.z * c + d) >= 0.0
    return m


def sample_light(light: Light, p: mi.Point3f, model: LocalModel) -> LightSample:
    """Evaluate ``light`` at points ``p``."""
    I = opaque(mi.Color3f, light.intensity)
    if light.kind == "directional":
        to_light = -opaque(mi.Vector3f, light.direction)
        received = I
    else:
        position = opaque(mi.Point3f, light.position)
        delta = position - p
        dist = dr.norm(delta)
        to_light = delta / dist
        received = I * attenuation(dist, light.attenuation, clamp=model.attenuation_clamp)
        if light.kind == "spot":
            received *= spot_falloff(dr.dot(-to_light, opaque(mi.Vector3f, light.direction)), light, model)
            if light.texture is not None:
                received *= projection(light, -to_light, position, received != 0.0)
        if light.normal is not None:  # a point standing in for an area emitter: I(θ) = I·cosθ
            received *= dr.maximum(dr.dot(opaque(mi.Vector3f, light.normal), -to_light), 0.0)
    if light.flaps:
        received = dr.select(flap_mask(p, light.flaps), received, 0.0)
    return LightSample(to_light=to_light, intensity=received)
