"""Mitsuba BSDF → local Phong parameters (Kd, Ks, n): the mapping table.

=================  =========================  ===========================  =========================
Mitsuba BSDF       Kd                         Ks                           exponent n
=================  =========================  ===========================  =========================
``phong``          diffuse_reflectance        specular_reflectance         exponent (exact)
``diffuse``        reflectance                0                            —
``plastic``        diffuse_reflectance        F0(η) (white: *plastic*)     n_smooth
``roughplastic``   diffuse_reflectance        F0(η) (white)                2/α² − 2 (Beckmann)
``conductor``      0                          F0(η, k)·specular_refl.      n_smooth
                                              (tinted: *metal*)
``roughconductor`` 0                          F0(η, k)·specular_refl.      2/α² − 2, α = mean(αu, αv)
``principled``     base_color·(1 − metallic)  lerp(0.08·specular·white,    2/α² − 2, α = roughness²
                                              base_color, metallic)
``twosided``       the nested BRDF's          the nested BRDF's            the nested BRDF's; two-sided
``bumpmap``,       the nested BSDF's (the normal perturbation is ignored)
``normalmap``
=================  =========================  ===========================  =========================

F0 is the Fresnel reflectance at normal incidence: :math:`((η-1)/(η+1))^2` for a dielectric,
:math:`((η-1)^2+k^2)/((η+1)^2+k^2)` for a conductor.  The Beckmann↔Phong exponent relation
:math:`n = 2/α^2 - 2` is Walter et al. 2007, eq. 33.  Smooth (delta) lobes have no finite
Phong equivalent; they map to ``n_smooth`` = 10000 (α ≈ 0.014): under point lights Mitsuba's
``direct`` shows no highlight at all from a delta lobe, and that departure is measured, not hidden.
The textbook's *simple metal* (Ks shares the material colour) is the conductor row, its
*simple plastic* (Ks white) the plastic rows.

Anything else (dielectrics, blends, measured BSDFs, …) raises :class:`UnsupportedError`
naming the shape and the BSDF, unless the caller asks for ``unsupported="mask"``: then the
shape renders black and its pixels are excluded from every metric.
"""
from __future__ import annotations

import math

from localshade.errors import UnsupportedError
from localshade.local.description import Material

N_SMOOTH = 10000.0
N_MAX = 1.0e6

#: Mitsuba class name → plugin name, for messages and ``localshade info``.
CLASS_TO_PLUGIN = {
    "SmoothDiffuse": "diffuse", "SmoothPlastic": "plastic", "RoughPlastic": "roughplastic",
    "SmoothConductor": "conductor", "RoughConductor": "roughconductor", "Principled": "principled",
    "TwoSidedBRDF": "twosided", "BumpMap": "bumpmap", "NormalMap": "normalmap",
    "SmoothDielectric": "dielectric", "RoughDielectric": "roughdielectric",
    "ThinDielectric": "thindielectric", "BlendBSDF": "blendbsdf", "MaskBSDF": "mask",
    "Null": "null", "PhongBSDF": "phong", "PrincipledThin": "principledthin",
}


def exponent_from_alpha(alpha: float) -> float:
    """Phong exponent equivalent to a Beckmann roughness α: :math:`n = 2/α^2 - 2` (≥ 0)."""
    if alpha <= 0:
        return N_SMOOTH
    return float(min(max(2.0 / (alpha * alpha) - 2.0, 0.0), N_MAX))


def f0_dielectric(eta: float) -> float:
    return ((eta - 1.0) / (eta + 1.0)) ** 2


def f0_conductor(eta, k):
    return tuple(((e - 1) ** 2 + kk ** 2) / ((e + 1) ** 2 + kk ** 2) for e, kk in zip(eta, k))


def _rgb(v, default=(0.0, 0.0, 0.0)):
    """A traversed value (Dr.Jit array of 1 or 3 floats, or a float) → RGB tuple."""
    if v is None:
        return default
    try:
        import numpy as np
        a = np.array(v, dtype=np.float64).reshape(-1)
    except Exception:
        return default
    if a.size == 1:
        return (float(a[0]),) * 3
    if a.size >= 3:
        return tuple(float(x) for x in a[:3])
    return default


def _scalar(v, default=0.0):
    r = _rgb(v, (default,) * 3)
    return float(sum(r) / 3.0)


def _is_textured(params: dict, prefix: str, name: str) -> bool:
    """True when ``name`` is a texture (its traversed keys are not just ``name.value``)."""
    keys = [k for k in params if k.startswith(prefix + name + ".")]
    return bool(keys) and keys != [prefix + name + ".value"]


def _classify(params: dict, prefix: str) -> str:
    keys = {k[len(prefix):].split(".")[0] for k in params if k.startswith(prefix)}
    if "exponent" in keys and "specular_reflectance" in keys:
        return "phong"
    if "base_color" in keys:
        return "principled"
    if "eta" in keys and "k" in keys:
        return "roughconductor" if "alpha" in keys or "alpha_u" in keys else "conductor"
    if "diffuse_reflectance" in keys:
        return "roughplastic" if "alpha" in keys else "plastic"
    if "reflectance" in keys and len(keys) == 1:
        return "diffuse"
    if any(k.startswith("brdf_0") for k in keys):
        return "twosided"
    return ""


def map_bsdf(bsdf, *, shape_id: str, scene_path: str = "", unsupported: str = "error") -> Material:
    """Map one Mitsuba BSDF object to local Phong parameters (see the module table)."""
    import mitsuba as mi

    if bsdf is None:
        return Material(kd=(0.0,) * 3, ks=(0.0,) * 3, exponent=1.0, mapping="no BSDF: black", bsdf="none")
    cls = bsdf.class_name()
    plugin = CLASS_TO_PLUGIN.get(cls, cls)
    params = dict(mi.traverse(bsdf))
    if plugin == "BSDF":  # a Python BSDF plugin (e.g. localshade's phong): recognise it by its parameters
        plugin = _classify(params, "") or getattr(type(bsdf), "__name__", "BSDF")
    two_sided = False
    prefix = ""
    kind = plugin
    if plugin in ("twosided", "bumpmap", "normalmap"):
        two_sided = plugin == "twosided"
        nested = sorted({k.split(".")[0] for k in params if "." in k})
        prefix = next((p + "." for p in nested if p.startswith(("brdf_0", "nested_bsdf", "bsdf"))), "")
        kind = _classify(params, prefix) if prefix else ""
        if plugin == "twosided" and not prefix:
            kind = ""
        if plugin in ("bumpmap", "normalmap") and not kind:
            kind = ""
    elif plugin not in ("phong", "diffuse", "plastic", "roughplastic", "conductor", "roughconductor", "principled"):
        kind = ""
    if not kind:
        if unsupported == "mask":
            return Material(kd=(0.0,) * 3, ks=(0.0,) * 3, exponent=1.0, supported=False,
                            mapping=f"unsupported ({plugin}): masked out of metrics", bsdf=plugin)
        where = scene_path or "scene"
        raise UnsupportedError(where, f"shape '{shape_id}' uses BSDF '{plugin}', which has no local Phong "
                                      "equivalent (supported: phong, diffuse, plastic, roughplastic, conductor, "
                                      "roughconductor, principled, twosided); use --unsupported mask to render on "
                                      "and exclude its pixels from the metrics")
    p = lambda name: params.get(prefix + name)  # noqa: E731
    note = f"{plugin}" + (f"({kind})" if kind != plugin else "")
    tex = None
    if kind == "phong":
        n_raw = p("exponent.value") if p("exponent.value") is not None else p("exponent")
        kd, ks, n = _rgb(p("diffuse_reflectance.value")), _rgb(p("specular_reflectance.value")), _scalar(n_raw)
        if _is_textured(params, prefix, "diffuse_reflectance"):
            tex = bsdf
        how = "exact"
    elif kind == "diffuse":
        kd, ks, n = _rgb(p("reflectance.value"), (0.5,) * 3), (0.0,) * 3, 1.0
        if _is_textured(params, prefix, "reflectance"):
            tex = bsdf
        how = "Kd = reflectance (exact)"
    elif kind in ("plastic", "roughplastic"):
        eta = _scalar(p("eta"), 1.49)
        f0 = f0_dielectric(eta)
        kd = _rgb(p("diffuse_reflectance.value"), (0.5,) * 3)
        ks = (f0,) * 3
        if kind == "roughplastic":
            alpha = _scalar(p("alpha"), 0.1)
            n = exponent_from_alpha(alpha)
            how = f"Kd = diffuse_reflectance, Ks = F0(η={eta:.3f}) = {f0:.4f}, n = 2/α²−2 = {n:.1f} (α={alpha:g})"
        else:
            n = N_SMOOTH
            how = f"Kd = diffuse_reflectance, Ks = F0(η={eta:.3f}) = {f0:.4f}, smooth: n = {n:g}"
        if _is_textured(params, prefix, "diffuse_reflectance"):
            tex = bsdf
    elif kind in ("conductor", "roughconductor"):
        eta, k = _rgb(p("eta.value"), (0.0,) * 3), _rgb(p("k.value"), (1.0,) * 3)
        spec = _rgb(p("specular_reflectance.value"), (1.0,) * 3)
        f0 = f0_conductor(eta, k)
        kd, ks = (0.0,) * 3, tuple(a * b for a, b in zip(f0, spec))
        if kind == "roughconductor":
            if p("alpha.value") is not None or p("alpha") is not None:
                alpha = _scalar(p("alpha.value") if p("alpha.value") is not None else p("alpha"), 0.1)
            else:
                alpha = 0.5 * (_scalar(p("alpha_u.value"), 0.1) + _scalar(p("alpha_v.value"), 0.1))
            n = exponent_from_alpha(alpha)
            how = f"metal: Kd = 0, Ks = F0(η,k)·specular_reflectance, n = 2/α²−2 = {n:.1f} (α={alpha:g})"
        else:
            n = N_SMOOTH
            how = f"metal: Kd = 0, Ks = F0(η,k)·specular_reflectance, smooth: n = {n:g}"
    else:  # principled
        base = _rgb(p("base_color.value"), (0.5,) * 3)
        metallic = _scalar(p("metallic.value"), 0.0)
        specular = _scalar(p("specular"), 0.5)
        rough = _scalar(p("roughness.value"), 0.5)
        kd = tuple(b * (1.0 - metallic) for b in base)
        ks = tuple((1 - metallic) * 0.08 * specular + metallic * b for b in base)
        n = exponent_from_alpha(rough * rough)
        how = (f"Kd = base_color·(1−metallic), Ks = lerp(0.08·specular, base_color, metallic), "
               f"n = 2/α²−2 = {n:.1f} (α = roughness² = {rough * rough:g}); approximate")
        if _is_textured(params, prefix, "base_color"):
            tex = bsdf
    for name, val in (("Kd", kd), ("Ks", ks)):
        if not all(math.isfinite(x) and x >= 0 for x in val):
            raise UnsupportedError(scene_path or "scene", f"shape '{shape_id}': BSDF '{plugin}' gives {name} = {val}, "
                                                          "which is not finite and >= 0")
    if not (math.isfinite(n) and n >= 0):
        raise UnsupportedError(scene_path or "scene", f"shape '{shape_id}': BSDF '{plugin}' gives exponent {n}")
    if plugin in ("bumpmap", "normalmap"):
        how += f"; {plugin}'s normal perturbation ignored"
    return Material(kd=kd, ks=ks, exponent=n, two_sided=two_sided, kd_texture=tex,
                    mapping=how + ("; two-sided" if two_sided else "") + ("; Kd textured" if tex is not None else ""),
                    bsdf=note)
