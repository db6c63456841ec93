"""The energy-normalised modified Phong BSDF, registered with Mitsuba 3 as ``phong``.

Mitsuba 3 ships no Phong BSDF.  This module provides one so that the reference renderer and the
local model can be given *the same* material: the physically plausible ("modified") Phong model of
Lafortune & Willems (1994),

.. math::

    f(\\omega_i, \\omega_o) = \\frac{\\rho_d}{\\pi}
        + \\rho_s \\, \\frac{n + 2}{2\\pi} \\, \\max(0, \\cos\\alpha)^n ,

where :math:`\\alpha` is the angle between :math:`\\omega_o` and the mirror reflection of
:math:`\\omega_i` about the shading normal.

Contents

=============================  ===================================================================
:class:`PhongBSDF`             the Mitsuba plugin (its docstring is the manual)
:func:`phong_lobe_albedo`      directional albedo of the normalised lobe (pure NumPy, no Mitsuba)
:class:`EnergyConservationWarning`  issued when ``diffuse_reflectance + specular_reflectance > 1``
=============================  ===================================================================

Conventions: Mitsuba's.  All directions are unit vectors in the local shading frame (normal =
+z).  ``si.wi`` points from the surface *to the viewer* (the direction light leaves in, for
radiance transport) and ``wo`` points *to the light* (the direction that is sampled).  The model is
reciprocal, so the two roles only matter for the sampling code.

Import this module only after :func:`localshade.runtime.init` has set the Mitsuba variant: the
plugin class derives from the *variant's* ``mi.BSDF``.

Reference
---------
E. P. F. Lafortune and Y. D. Willems, "Using the modified Phong reflectance model for physically
based rendering", Technical Report CW 197, Department of Computer Science, K.U. Leuven, 1994.
"""
from __future__ import annotations

import functools
import math
import os
import sys
import warnings

import numpy as np

from localshade import runtime as _runtime
from localshade.errors import InputError, RuntimeSetupError

__all__ = ["PhongBSDF", "phong_lobe_albedo", "EnergyConservationWarning"]


class EnergyConservationWarning(UserWarning):
    """``diffuse_reflectance + specular_reflectance > 1``: more light can leave than arrives."""


# ---------------------------------------------------------------------------------------------
# Pure functions (NumPy, float64): the lobe's directional albedo
# ---------------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _gauss_legendre(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(nodes)


def phong_lobe_albedo(cos_theta_i, exponent, *, nodes: int = 96) -> np.ndarray:
    """Directional albedo of the normalised Phong lobe, clipped by the horizon.

    Parameters
    ----------
    cos_theta_i : float or array_like
        Cosine of the incident (viewing) angle to the normal, in ``[0, 1]``.
    exponent : float or array_like
        Phong exponent :math:`n \\ge 0` (broadcast against ``cos_theta_i``).
    nodes : int, optional
        Gauss-Legendre nodes for the one remaining 1-D integral.

    Returns
    -------
    numpy.ndarray
        :math:`A(\\theta_i, n) = \\int_{H^+} \\frac{n+2}{2\\pi}\\max(0,\\cos\\alpha)^n
        \\cos\\theta_o \\, d\\omega_o`, dimensionless, in ``[0, 1]``.  The whole BSDF's albedo
        is :math:`\\rho_d + \\rho_s A`, so ``diffuse_reflectance + specular_reflectance <= 1``
        is sufficient for energy conservation.

    Notes
    -----
    Write the integral in a frame around the mirror direction :math:`r` (polar angle
    :math:`\\theta'`, so :math:`\\cos\\alpha = \\cos\\theta'`), with :math:`c = \\cos\\theta_i`,
    :math:`s = \\sin\\theta_i` and :math:`u = \\cos\\theta'`.  Then
    :math:`\\cos\\theta_o = a + b\\cos\\phi'` with :math:`a = uc`, :math:`b = s\\sqrt{1-u^2}`.
    Where :math:`u \\ge s` the whole ring lies above the horizon; below it only
    :math:`|\\phi'| < \\arccos(-a/b)` does, and :math:`b^2 - a^2 = s^2 - u^2`:

    .. math::

        \\frac{2\\pi}{n+2} A = \\frac{2\\pi c\\,(1 - s^{n+2})}{n+2}
            + \\int_0^{s} u^n \\, 2\\left(a \\arccos(-a/b) + \\sqrt{s^2 - u^2}\\right) du .

    The first term is exact.  The second is integrated after :math:`u = s\\sin t`, which removes
    the square-root end-point singularity, by Gauss-Legendre quadrature over the part of
    :math:`t \\in [0, \\pi/2]` where :math:`\\sin^n t > e^{-40}` (the rest is negligible), so the
    cost does not grow with :math:`n`.  Relative error (against 1500 nodes, and against a
    brute-force 2-D quadrature to its own ~1e-7): below 1e-9 for :math:`n = 0` and
    :math:`n \\ge 1` at :math:`0 \\le \\theta_i \\le 89^\\circ`; up to ~3e-6 for
    :math:`0 < n < 1`, where :math:`u^n` is not smooth at 0.  At normal incidence :math:`A = 1` exactly; for :math:`n = 0`,
    :math:`A = (1 + c)/2`; as :math:`n \\to \\infty`, :math:`A \\to c`.
    """
    c = np.clip(np.asarray(cos_theta_i, dtype=np.float64), 0.0, 1.0)
    n = np.asarray(exponent, dtype=np.float64)
    if np.any(~np.isfinite(n)) or np.any(n < 0):
        raise InputError(None, "phong_lobe_albedo: 'exponent' must be a finite number >= 0, "
                               f"got {exponent!r}")
    c, n = np.broadcast_arrays(c, n)
    s = np.sqrt(np.maximum(0.0, 1.0 - c * c))
    x, w = _gauss_legendre(int(nodes))
    c_, s_, n_ = c[..., None], s[..., None], n[..., None]
    # Window [t0, pi/2]: below t0, sin(t)^n < e^-40.
    with np.errstate(divide="ignore"):
        t0 = np.arcsin(np.exp(-40.0 / n_))              # n = 0: exp(-inf) = 0, no window
    half = (0.5 * math.pi - t0) / 2.0
    t = t0 + (x + 1.0) * half
    w = w * half
    u = s_ * np.sin(t)
    a = u * c_
    b = s_ * np.sqrt(np.maximum(0.0, 1.0 - u * u))
    ratio = np.divide(a, b, out=np.zeros_like(a), where=b > 0)
    inner = 2.0 * (a * np.arccos(np.clip(-ratio, -1.0, 1.0)) + s_ * np.cos(t))
    with np.errstate(divide="ignore", invalid="ignore"):
        u_pow = np.where(u > 0, np.power(u, n_), np.where(n_ == 0, 1.0, 0.0))
    partial = np.sum(w * u_pow * inner * s_ * np.cos(t), axis=-1)
    full = 2.0 * math.pi * c * (1.0 - np.power(s, n + 2.0)) / (n + 2.0)
    return (n + 2.0) / (2.0 * math.pi) * (full + partial)


# ---------------------------------------------------------------------------------------------
# The Mitsuba plugin
# ---------------------------------------------------------------------------------------------

if _runtime.variant() is None:
    raise RuntimeSetupError(
        "localshade.reference.phong_bsdf needs a Mitsuba variant: call localshade.runtime.init() before "
        "importing it (init() also registers the 'phong' BSDF)")

import drjit as dr  # noqa: E402  (only after runtime.init() has pointed Dr.Jit at libLLVM)
import mitsuba as mi  # noqa: E402

_DIFFUSE = 0      # component index of the diffuse lobe
_GLOSSY = 1       # component index of the Phong lobe
_ENERGY_TOL = 1e-6  # float32 inputs: 0.8 + 0.2 rounds to 1.000000015


def _pow_clamped(c, n):
    """``max(c, 0) ** n`` that is finite for ``c == 0`` (Dr.Jit's ``power(0, 0)`` is NaN).

    At ``c <= 0`` the lobe is outside its support and the result is 0, for every ``n``.
    """
    return dr.select(c > 0, dr.power(dr.maximum(c, 1e-30), n), 0.0)


def _channel_mean(value):
    """Mean over the spectral channels, per lane (a Float)."""
    return dr.mean(value, axis=0) if dr.depth_v(value) > 1 else value


class PhongBSDF(mi.BSDF):
    """Energy-normalised modified Phong BSDF (``phong``): Lambert plus a normalised cosⁿ lobe.

    The physically plausible Phong model of Lafortune & Willems (1994), one-sided and purely
    reflective: a Lambertian term plus a cosine lobe around the mirror direction, normalised so
    that ``specular_reflectance`` is the lobe's albedo at normal incidence.

    Plugin parameters
    -----------------
    ========================  =================  =======================================  =======
    Name                      Type               Meaning                                  Default
    ========================  =================  =======================================  =======
    ``diffuse_reflectance``   spectrum/texture   :math:`\\rho_d`, albedo of the Lambertian  0.5
                              in ``[0, 1]``      term
    ``specular_reflectance``  spectrum/texture   :math:`\\rho_s`, albedo of the Phong     0.2
                              in ``[0, 1]``      lobe at normal incidence
    ``exponent``              float/texture      :math:`n \\ge 0`, lobe sharpness (0:      30
                              ``>= 0``           uniform over the mirror hemisphere)
    ========================  =================  =======================================  =======

    Model
    -----
    Units: sr⁻¹ for f; ρd, ρs and n are dimensionless::

        f(wi, wo) = ρd / π  +  ρs · (n + 2) / (2π) · max(0, cos α)ⁿ

    with α the angle between ``wo`` and the mirror reflection of ``wi`` about the shading normal,
    ``r = (-wi.x, -wi.y, wi.z)``.  Like every Mitsuba BSDF, :meth:`eval` returns
    ``f · cos θo`` (dimensionless), and it is zero when ``wi`` or ``wo`` is below the surface.
    The lobe's directional albedo is 1 at normal incidence and falls towards grazing angles,
    where the horizon clips it (:func:`phong_lobe_albedo`); hence ``ρd + ρs ≤ 1`` (per channel)
    conserves energy, and the constructor warns (:class:`EnergyConservationWarning`) where
    constant values exceed it.

    Sampling
    --------
    :meth:`sample`: ``sample1`` picks a lobe, ``sample2`` a direction.

    * the Phong lobe with probability ``P = mean(ρs) / (mean(ρd) + mean(ρs))`` (channel means at
      the shading point), else the diffuse lobe;
    * diffuse: cosine-weighted hemisphere, pdf ``cos θo / π``;
    * Phong lobe: ``cos α = u₁^(1/(n+1))``, ``φ = 2π u₂`` around ``r``, pdf
      ``(n + 1) / (2π) · cosⁿα``; a direction below the surface is a failed sample (weight 0);
    * returned pdf: the mixture ``(1 - P) cos θo / π + P (n + 1)/(2π) cosⁿα``; returned weight:
      ``f cos θo / pdf`` (both lobes evaluated: a multi-sample mixture, not the selected lobe).

    ``ctx.type_mask`` / ``ctx.component`` select the lobes: component 0 is the diffuse
    reflection, component 1 the glossy (Phong) reflection; with one lobe disabled the other is
    sampled with probability 1 and the disabled one neither evaluated nor counted in the pdf.

    Example
    -------
    Mitsuba XML (call :func:`localshade.runtime.init` first so that ``phong`` is registered)::

        <bsdf type="phong" id="red_plastic">
            <rgb name="diffuse_reflectance" value="0.6, 0.1, 0.1"/>
            <float name="specular_reflectance" value="0.3"/>
            <float name="exponent" value="50"/>
        </bsdf>

    or ``mi.load_dict({"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.6,
    0.1, 0.1]}, "specular_reflectance": 0.3, "exponent": 50.0})``.

    Limitations
    -----------
    What it does not do, deliberately:

    * no Fresnel term: ``ρs`` does not rise at grazing angles (it is the plain Phong model);
    * no transmission and no back side: it is black seen from below the surface (wrap it in
      ``twosided`` for sheets);
    * no energy compensation: the horizon-clipped lobe loses energy at grazing angles, as in the
      paper;
    * no ``anisotropic`` exponents (Lafortune's generalised cosine lobes are out of scope);
    * parameter checks (finite, ``>= 0``; the energy warning) apply only to constant values:
      a spatially varying texture is not scanned; a negative textured exponent is clamped to 0.

    Errors
    ------
    Parameter errors raise :class:`localshade.errors.InputError`, also from
    ``SceneParameters.update()``.  When the plugin is created through ``mi.load_dict`` /
    ``mi.load_file``, Mitsuba's parser re-raises it as a ``RuntimeError`` whose message contains
    the same text (and a traceback).

    References
    ----------
    E. P. F. Lafortune and Y. D. Willems, "Using the modified Phong reflectance model for
    physically based rendering", Technical Report CW 197, K.U. Leuven, 1994.
    """

    def __init__(self, props: mi.Properties):
        mi.BSDF.__init__(self, props)
        self.m_diffuse = props.get_texture("diffuse_reflectance", 0.5)
        self.m_specular = props.get_texture("specular_reflectance", 0.2)
        # Unbounded: in spectral variants a bounded texture would be clamped to [0, 1].
        self.m_exponent = props.get_unbounded_texture("exponent", 30.0)
        self._check_parameters()

        diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
        glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        textures = (self.m_diffuse, self.m_specular, self.m_exponent)
        if any(t.is_spatially_varying() for t in textures):
            diffuse |= mi.BSDFFlags.SpatiallyVarying
            glossy |= mi.BSDFFlags.SpatiallyVarying
        self.m_components = [diffuse, glossy]
        self.m_flags = diffuse | glossy

    # ---- Parameter checks -------------------------------------------------------------------

    @staticmethod
    def _constant_value(texture, scalar: bool):
        """The value of a spatially constant texture as a float64 array, else None."""
        if texture.is_spatially_varying() or not (mi.is_rgb or mi.is_monochromatic):
            return None  # spectral variants would need wavelengths; textures are not scanned
        with dr.suspend_grad():
            si = dr.zeros(mi.SurfaceInteraction3f, 1)
            value = texture.eval_1(si) if scalar else texture.eval(si)
        return np.atleast_1d(np.asarray(value, dtype=np.float64)).ravel()

    def _check_parameters(self) -> None:
        exponent = self._constant_value(self.m_exponent, scalar=True)
        if exponent is not None and not (np.all(np.isfinite(exponent)) and np.all(exponent >= 0)):
            raise InputError(None, "phong BSDF: 'exponent' must be a finite number >= 0, got "
                                   f"{_fmt(exponent)}")
        values = {}
        for key, texture in (("diffuse_reflectance", self.m_diffuse),
                             ("specular_reflectance", self.m_specular)):
            value = self._constant_value(texture, scalar=False)
            if value is not None and not (np.all(np.isfinite(value)) and np.all(value >= 0)):
                raise InputError(None, f"phong BSDF: '{key}' must be finite and >= 0 in every "
                                       f"channel, got {_fmt(value)}")
            values[key] = value
        rho_d, rho_s = values["diffuse_reflectance"], values["specular_reflectance"]
        if rho_d is not None and rho_s is not None and np.any(rho_d + rho_s > 1.0 + _ENERGY_TOL):
            warnings.warn(
                f"phong BSDF: diffuse_reflectance + specular_reflectance = {_fmt(rho_d + rho_s)}"
                " exceeds 1: the surface reflects more energy than it receives (energy is not "
                "conserved); scale the two so that their sum is <= 1",
                EnergyConservationWarning, stacklevel=_caller_stacklevel())

    # ---- Shared evaluation ------------------------------------------------------------------

    @staticmethod
    def _enabled(ctx) -> tuple[bool, bool]:
        return (ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, _DIFFUSE),
                ctx.is_enabled(mi.BSDFFlags.GlossyReflection, _GLOSSY))

    @staticmethod
    def _glossy_probability(rho_d, rho_s, has_diffuse: bool, has_glossy: bool):
        if not has_diffuse:
            return mi.Float(1.0)
        if not has_glossy:
            return mi.Float(0.0)
        m_d, m_s = _channel_mean(rho_d), _channel_mean(rho_s)
        total = m_d + m_s
        return dr.select(total > 0, m_s / dr.maximum(total, 1e-30), 0.0)

    def _lobes(self, si, active):
        """Textures at the shading point: (ρd, ρs, n), with n clamped at 0."""
        rho_d = self.m_diffuse.eval(si, active)
        rho_s = self.m_specular.eval(si, active)
        n = dr.maximum(self.m_exponent.eval_1(si, active), 0.0)
        return rho_d, rho_s, n

    def _eval_pdf(self, has_diffuse, has_glossy, si, wo, rho_d, rho_s, n, active):
        """``(f · cos θo, mixture pdf)``, both zero outside the two hemispheres."""
        cos_i = mi.Frame3f.cos_theta(si.wi)
        cos_o = mi.Frame3f.cos_theta(wo)
        active &= (cos_i > 0) & (cos_o > 0)

        cos_alpha = dr.dot(wo, mi.reflect(si.wi))
        lobe = _pow_clamped(cos_alpha, n) * dr.inv_two_pi          # cosⁿα / 2π
        prob_glossy = self._glossy_probability(rho_d, rho_s, has_diffuse, has_glossy)

        value = dr.zeros(mi.Spectrum)
        pdf = mi.Float(0.0)
        if has_diffuse:
            value += rho_d * dr.inv_pi
            pdf += (1.0 - prob_glossy) * cos_o * dr.inv_pi
        if has_glossy:
            value += rho_s * ((n + 2.0) * lobe)
            pdf += prob_glossy * (n + 1.0) * lobe
        value = dr.select(active, value * cos_o, 0.0)
        pdf = dr.select(active, pdf, 0.0)
        return value, pdf

    # ---- mi.BSDF interface ------------------------------------------------------------------

    def sample(self, ctx, si, sample1, sample2, active=True):
        has_diffuse, has_glossy = self._enabled(ctx)
        bs = dr.zeros(mi.BSDFSample3f)
        if not (has_diffuse or has_glossy):
            return bs, dr.zeros(mi.Spectrum)

        active = mi.Bool(active) & (mi.Frame3f.cos_theta(si.wi) > 0)
        rho_d, rho_s, n = self._lobes(si, active)
        prob_glossy = self._glossy_probability(rho_d, rho_s, has_diffuse, has_glossy)
        pick_glossy = active & (sample1 < prob_glossy)

        # ---- Diffuse lobe: cosine-weighted hemisphere ----
        wo_diffuse = mi.warp.square_to_cosine_hemisphere(sample2)

        # ---- Phong lobe: cosⁿ around the mirror direction ----
        cos_alpha = dr.power(sample2.x, dr.rcp(n + 1.0))
        sin_alpha = dr.safe_sqrt(1.0 - cos_alpha * cos_alpha)
        sin_phi, cos_phi = dr.sincos(dr.two_pi * sample2.y)
        around_mirror = mi.Vector3f(sin_alpha * cos_phi, sin_alpha * sin_phi, cos_alpha)
        wo_glossy = mi.Frame3f(mi.reflect(si.wi)).to_world(around_mirror)

        bs.wo = dr.select(pick_glossy, wo_glossy, wo_diffuse)
        bs.eta = 1.0
        bs.sampled_component = dr.select(pick_glossy, mi.UInt32(_GLOSSY), mi.UInt32(_DIFFUSE))
        bs.sampled_type = dr.select(pick_glossy, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                    mi.UInt32(+mi.BSDFFlags.DiffuseReflection))

        value, bs.pdf = self._eval_pdf(has_diffuse, has_glossy, si, bs.wo, rho_d, rho_s, n, active)
        active &= bs.pdf > 0
        weight = dr.select(active, value / dr.maximum(bs.pdf, 1e-30), 0.0)
        return bs, weight

    def eval(self, ctx, si, wo, active=True):
        return self.eval_pdf(ctx, si, wo, active)[0]

    def pdf(self, ctx, si, wo, active=True):
        return self.eval_pdf(ctx, si, wo, active)[1]

    def eval_pdf(self, ctx, si, wo, active=True):
        has_diffuse, has_glossy = self._enabled(ctx)
        if not (has_diffuse or has_glossy):
            return dr.zeros(mi.Spectrum), mi.Float(0.0)
        active = mi.Bool(active)
        rho_d, rho_s, n = self._lobes(si, active)
        return self._eval_pdf(has_diffuse, has_glossy, si, wo, rho_d, rho_s, n, active)

    def eval_diffuse_reflectance(self, si, active=True):
        return self.m_diffuse.eval(si, active)

    def traverse(self, callback):
        callback.put("diffuse_reflectance", self.m_diffuse, mi.ParamFlags.Differentiable)
        callback.put("specular_reflectance", self.m_specular, mi.ParamFlags.Differentiable)
        callback.put("exponent", self.m_exponent, mi.ParamFlags.Differentiable)

    def parameters_changed(self, keys):
        # Values may have been edited through mi.traverse(): check them again.
        self._check_parameters()

    def to_string(self):
        def indent(obj):
            return str(obj).replace("\n", "\n  ")
        return ("PhongBSDF[\n"
                f"  diffuse_reflectance = {indent(self.m_diffuse)},\n"
                f"  specular_reflectance = {indent(self.m_specular)},\n"
                f"  exponent = {indent(self.m_exponent)}\n"
                "]")


def _caller_stacklevel() -> int:
    """``stacklevel`` that points a warning at the first frame outside localshade and Mitsuba.

    The constructor is reached through Mitsuba's parser and :mod:`localshade.plugins`, so a
    fixed ``stacklevel`` would name one of those files instead of the user's ``load_dict`` call.
    """
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # localshade/
    inner = (package + os.sep, os.path.dirname(os.path.abspath(mi.__file__)))
    frame, level = sys._getframe(1), 1   # level 1 = the caller of warnings.warn
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(inner):
        frame, level = frame.f_back, level + 1
    return level


def _fmt(values: np.ndarray) -> str:
    """One number, or a list of per-channel numbers, for messages."""
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size == 1 or np.all(values == values[0]):
        return f"{values[0]:g}"
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"
