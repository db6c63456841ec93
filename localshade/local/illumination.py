"""The illumination model: ambient, Lambert diffuse and Phong / Blinn-Phong specular.

Textbook form (seed, multiple lights; the ambient term contributes once):

.. math::  I = K_a I_a + \\sum_l I'_l \\,[K_d\\,(N·L_l) + K_s\\,s_l],
           \\qquad s_l = (R_l·V)^n \\text{ or } (N·H_l)^n

with every negative cosine clamped to zero.  Radiance is :math:`L = I/π` (``docs/design.md`` §2).

Departures this module switches on (``LocalModel``):

* ``normalisation="energy"``: modified Phong :math:`s = \\frac{n+2}{2} \\cos^n α`, i.e. the BRDF
  :math:`ρ_s \\frac{n+2}{2π}\\cos^n α` (Lafortune & Willems 1994); Blinn-Phong with the exact
  normalisation :math:`\\frac{(n+2)(n+4)}{8(2^{-n/2}+n)}` (×1/π in the BRDF), or ``energy_approx``
  :math:`\\frac{n+8}{8}` (Akenine-Möller et al.; up to 7.5 % high);
* ``specular_cosine``: multiply :math:`s` by :math:`N·L` (the textbook omits it).

Directions: ``to_light`` and ``to_viewer`` are unit vectors pointing away from the surface.
"""
from __future__ import annotations

from dataclasses import dataclass

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

from localshade.local.config import LocalModel


@dataclass
class Terms:
    """Per-light reflection factors, before the material's Kd and Ks (textbook units)."""

    diffuse: mi.Float    # I'·(N·L)⁺ is formed by the caller; this is (N·L)⁺
    specular: mi.Float   # s, including normalisation and the optional N·L


def reflect(to_light, normal):
    """Mirror ``to_light`` about ``normal``: :math:`R = 2(N·L)N - L`."""
    return 2.0 * dr.dot(normal, to_light) * normal - to_light


def blinn_normalisation(exponent, exact: bool = True):
    """π × the Blinn-Phong normalisation: :math:`(n+2)(n+4)/(8(2^{-n/2}+n))` or :math:`(n+8)/8`."""
    n = exponent
    if exact:
        return (n + 2.0) * (n + 4.0) / (8.0 * (dr.exp2(-0.5 * n) + n))
    return (n + 8.0) * 0.125


def specular_factor(n_dot_l, normal, to_light, to_viewer, exponent, model: LocalModel):
    """The specular factor :math:`s` (zero where the light is behind the surface)."""
    if model.specular == "none":
        return mi.Float(0.0)
    if model.specular == "blinn":
        h = dr.normalize(to_light + to_viewer)
        cos_a = dr.maximum(dr.dot(normal, h), 0.0)
        norm = (1.0 if model.normalisation == "none"
                else blinn_normalisation(exponent, exact=model.normalisation == "energy"))
    else:
        cos_a = dr.maximum(dr.dot(reflect(to_light, normal), to_viewer), 0.0)
        norm = 1.0 if model.normalisation == "none" else (exponent + 2.0) * 0.5
    s = norm * dr.power(cos_a, exponent)
    # a zero cosine gives zero light, for n = 0 too: dr.power(0, 0) is 1 for a Python exponent but
    # NaN for the Dr.Jit array exponents the integrator passes (exp2(0·log2 0) = exp2(NaN))
    s = dr.select(cos_a > 0.0, s, 0.0)
    if model.specular_cosine:
        s *= n_dot_l
    return dr.select(n_dot_l > 0.0, s, 0.0)


def terms(normal, to_light, to_viewer, exponent, model: LocalModel) -> Terms:
    """Diffuse and specular factors of one light at a batch of points."""
    n_dot_l = dr.maximum(dr.dot(normal, to_light), 0.0)
    return Terms(diffuse=n_dot_l,
                 specular=specular_factor(n_dot_l, normal, to_light, to_viewer, exponent, model))
