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

Every BSDF and each of its slots is classified (:mod:`localshade.local.departures`): ``phong``
and ``diffuse`` are *exact* (their textures are evaluated per hit: ``Material.kd_texture``,
``ks_texture``, ``exponent_texture``); every other row is *approximate*, named with what departs.
A textured slot that cannot be evaluated per hit from Python (Ks, n, α, η, k of the built-in
BSDFs) is replaced by the texture's mean, and that is a named departure, never a silent 0.  A
traversed parameter the mapping does not read is a departure too (``parameter 'x' not used by
the local model``).

Anything else (dielectrics, blends, measured BSDFs, …) raises :class:`UnsupportedError`
naming the shape and the BSDF, unless the caller asks for ``unsupported="mask"``: then the
shape renders black and its pixels are excluded from every metric.
"""
from __future__ import annotations

import math

import numpy as np

from localshade.errors import UnsupportedError
from localshade.local.departures import Departures, Params, traversed
from localshade.local.description import Material
from localshade.local.traversal import as_rgb, as_scalar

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


SUPPORTED = ("phong", "diffuse", "plastic", "roughplastic", "conductor", "roughconductor", "principled")
WRAPPERS = ("twosided", "bumpmap", "normalmap")
DELTA_WHY = ("a delta lobe has no finite Phong equivalent; under delta lights Mitsuba's direct shows no "
             "highlight from it")


def bsdf_label(bsdf, shape_id: str) -> str:
    """The BSDF's name in departure records: its id, or ``<shape>.bsdf`` for an unnamed inline one."""
    bid = bsdf.id() if bsdf is not None else ""
    return bid if bid and bid != "bsdf" else f"{shape_id}.bsdf"


def _fmt3(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def texture_mean(params: Params, name: str):
    """RGB mean of the texture in slot ``name`` from its traversed values (bitmap pixels, the two
    colours of a checkerboard, …), or None when no value can be read.  Consumes the slot."""
    keys = params.keys_under(name)
    params.consume(name)
    data = [k for k in keys if k.endswith(".data") or k == name + ".data"]
    try:
        if data:
            a = np.array(params.values[params.prefix + data[0]], dtype=np.float64)
            a = a.reshape(-1, a.shape[-1]) if a.ndim >= 2 else a.reshape(-1, 1)
            m = a.mean(axis=0)
            return (float(m[0]),) * 3 if m.size == 1 else tuple(float(x) for x in m[:3])
        vals = [as_rgb(params.values[params.prefix + k], None) for k in keys if k.endswith(".value")]
        vals = [v for v in vals if v is not None]
        if vals:
            return tuple(float(np.mean([v[c] for v in vals])) for c in range(3))
    except Exception:
        return None
    return None


class _Slots:
    """Reads a BSDF's slots through :class:`Params` and classifies each in ``departures``."""

    def __init__(self, params: Params, departures: Departures, label: str):
        self.p, self.dep, self.label = params, departures, label

    def obj(self, slot: str) -> str:
        return f"bsdf '{self.label}'.{slot}"

    def constant(self, slot: str, default, *, scalar: bool = False, use: str = ""):
        """A slot read as a constant: its value, or (textured) the texture mean, named as a departure."""
        p = self.p
        if p.is_texture(slot):
            mean = texture_mean(p, slot)
            if mean is None:
                mean = default if not scalar else (default,) * 3
                how = f"texture replaced by the default {mean if scalar else _fmt3(mean)}"
            else:
                how = f"texture replaced by its mean {_fmt3(mean)}"
            self.dep.approximate(self.obj(slot), how + (f" ({use})" if use else ""),
                                 "a textured " + slot + " cannot be evaluated per hit by the local model")
            return sum(mean) / 3.0 if scalar else tuple(mean)
        raw = p.get(slot + ".value") if (slot + ".value") in p else p.get(slot)
        val = as_scalar(raw, default) if scalar else as_rgb(raw, default)
        self.dep.exact(self.obj(slot), f"constant {val:.6g}" if scalar else f"constant {_fmt3(val)}")
        return val

    def per_hit(self, slot: str, default):
        """A slot the local model evaluates per hit when textured: (constant value, textured?)."""
        p = self.p
        if p.is_texture(slot):
            p.consume(slot)
            self.dep.exact(self.obj(slot), "texture evaluated per hit")
            return default, True
        return self.constant(slot, default), False


def _masked_or_refused(plugin, shape_id, scene_path, unsupported, departures, label):
    where = scene_path or "scene"
    obj = f"bsdf '{label}' (shape '{shape_id}')"
    if unsupported == "mask":
        if departures is not None:
            departures.unsupported(obj, f"{plugin} has no local Phong equivalent: rendered black, masked out of "
                                        "the metrics", "--unsupported mask")
        return Material(kd=(0.0,) * 3, ks=(0.0,) * 3, exponent=1.0, supported=False,
                        mapping=f"unsupported ({plugin}): masked out of metrics", bsdf=plugin)
    raise UnsupportedError(where, f"shape '{shape_id}' uses BSDF '{plugin}', which has no local Phong "
                                  "equivalent (supported: phong, diffuse, plastic, roughplastic, conductor, "
                                  "roughconductor, principled, twosided); use --unsupported mask to render on "
                                  "and exclude its pixels from the metrics")


def _microfacet_exponent(alpha: float, approx: list) -> float:
    """n = 2/α² − 2 for a Beckmann lobe of roughness α, with its departure recorded in ``approx``."""
    n = exponent_from_alpha(alpha)
    approx.append((f"microfacet lobe (α={alpha:g}) mapped to Phong n = 2/α²−2 = {n:.1f}",
                   "Walter et al. 2007 eq. 33: equal only near the peak"))
    return n


def _delta_exponent(what: str, approx: list) -> float:
    """:data:`N_SMOOTH` for a smooth (delta) lobe, with its departure recorded in ``approx``."""
    approx.append((f"smooth {what}: delta lobe mapped to n = {N_SMOOTH:g}", DELTA_WHY))
    return N_SMOOTH


def map_bsdf(bsdf, *, shape_id: str, scene_path: str = "", unsupported: str = "error",
             departures: Departures | None = None) -> Material:
    """Map one Mitsuba BSDF object to local Phong parameters (see the module table).

    Every slot and the BSDF as a whole are classified in ``departures`` (a throw-away record when
    None): ``bsdf '<id>' (shape '<shape>')`` for the mapping, ``bsdf '<id>'.<slot>`` for each slot,
    plus one departure per traversed parameter the mapping did not read.
    """
    dep = departures if departures is not None else Departures()
    label = bsdf_label(bsdf, shape_id)
    obj = f"bsdf '{label}' (shape '{shape_id}')"
    if bsdf is None:
        dep.exact(obj, "no BSDF: black")
        return Material(kd=(0.0,) * 3, ks=(0.0,) * 3, exponent=1.0, mapping="no BSDF: black", bsdf="none")
    cls = bsdf.class_name()
    plugin = CLASS_TO_PLUGIN.get(cls, cls)
    values = traversed(bsdf)
    if plugin == "BSDF":  # a Python BSDF plugin (e.g. localshade's phong): recognise it by its parameters
        plugin = _classify(values, "") or getattr(type(bsdf), "__name__", "BSDF")
    two_sided = False
    prefix = ""
    kind = plugin
    extra = []          # departures of the wrapper, recorded once the mapping is known
    if plugin in WRAPPERS:
        two_sided = plugin == "twosided"
        nested = sorted({k.split(".")[0] for k in values if "." in k})
        prefix = next((p + "." for p in nested if p.startswith(("brdf_0", "nested_bsdf", "bsdf"))), "")
        kind = _classify(values, prefix) if prefix else ""
    elif plugin not in SUPPORTED:
        kind = ""
    if not kind:
        return _masked_or_refused(plugin, shape_id, scene_path, unsupported, departures, label)
    outer = Params(values=values)
    if plugin in WRAPPERS:
        if plugin == "twosided" and any(k.startswith("brdf_1.") for k in values):
            outer.consume("brdf_1")
            extra.append(("the back side's BRDF (brdf_1) is not used: both sides shade with brdf_0",
                          "the local model has one material per shape"))
        if plugin in ("bumpmap", "normalmap"):
            for name in {k.split(".")[0] for k in values} - {prefix[:-1]}:
                outer.consume(name)
            extra.append((f"{plugin}'s normal perturbation ignored: shading uses the geometric/interpolated normal",
                          "the local model does not perturb normals"))
    params = Params(values=values, prefix=prefix)
    slots = _Slots(params, dep, label)
    kd_tex = ks_tex = n_tex = None
    approx = []   # (detail, why) of the mapping as a whole
    if kind == "phong":
        inner = _python_bsdf(bsdf, plugin, prefix)
        kd, kd_t = slots.per_hit("diffuse_reflectance", (0.5,) * 3)
        if kd_t:
            kd_tex = bsdf   # eval_diffuse_reflectance works through the wrappers too
        ks_obj = getattr(inner, "m_specular", None)
        n_obj = getattr(inner, "m_exponent", None)
        if params.is_texture("specular_reflectance") and ks_obj is not None:
            ks, _ = slots.per_hit("specular_reflectance", (0.2,) * 3)
            ks_tex = ks_obj
        else:  # constant, or a texture a wrapper hides from Python: its mean, named
            ks = slots.constant("specular_reflectance", (0.2,) * 3)
        if params.is_texture("exponent") and n_obj is not None:
            params.consume("exponent")
            dep.exact(slots.obj("exponent"), "texture evaluated per hit")
            n, n_tex = 30.0, n_obj
        else:
            n = slots.constant("exponent", 30.0, scalar=True)
        how = "exact"
    elif kind == "diffuse":
        kd, kd_t = slots.per_hit("reflectance", (0.5,) * 3)
        ks, n = (0.0,) * 3, 1.0
        kd_tex = bsdf if kd_t else None
        how = "Kd = reflectance (exact)"
    elif kind in ("plastic", "roughplastic"):
        kd, kd_t = slots.per_hit("diffuse_reflectance", (0.5,) * 3)
        kd_tex = bsdf if kd_t else None
        eta = slots.constant("eta", 1.49, scalar=True)
        f0 = f0_dielectric(eta)
        ks = (f0,) * 3
        if "specular_reflectance" in params or params.keys_under("specular_reflectance"):
            spec = slots.constant("specular_reflectance", (1.0,) * 3)
            ks = tuple(f0 * s for s in spec)
        approx.append(("Kd = diffuse_reflectance, Ks = F0(η): the coating's angle-dependent Fresnel and "
                       "internal scattering are not modelled", "Phong has no dielectric coating"))
        if kind == "roughplastic":
            alpha = slots.constant("alpha", 0.1, scalar=True)
            n = _microfacet_exponent(alpha, approx)
            how = f"Kd = diffuse_reflectance, Ks = F0(η={eta:.3f}) = {f0:.4f}, n = 2/α²−2 = {n:.1f} (α={alpha:g})"
        else:
            n = _delta_exponent("plastic", approx)
            how = f"Kd = diffuse_reflectance, Ks = F0(η={eta:.3f}) = {f0:.4f}, smooth: n = {n:g}"
    elif kind in ("conductor", "roughconductor"):
        eta = slots.constant("eta", (0.0,) * 3)
        k = slots.constant("k", (1.0,) * 3)
        spec = slots.constant("specular_reflectance", (1.0,) * 3) if params.keys_under("specular_reflectance") \
            else (1.0,) * 3
        f0 = f0_conductor(eta, k)
        kd, ks = (0.0,) * 3, tuple(a * b for a, b in zip(f0, spec))
        approx.append(("metal: Ks = F0(η,k)·specular_reflectance, Fresnel at normal incidence only",
                       "Phong has no angle-dependent Fresnel"))
        if kind == "roughconductor":
            if params.keys_under("alpha"):
                alpha = slots.constant("alpha", 0.1, scalar=True)
            else:
                au = slots.constant("alpha_u", 0.1, scalar=True)
                av = slots.constant("alpha_v", 0.1, scalar=True)
                alpha = 0.5 * (au + av)
                if abs(au - av) > 1e-12:
                    approx.append((f"anisotropic roughness αu={au:g}, αv={av:g} averaged to α={alpha:g}",
                                   "the Phong lobe is isotropic"))
            n = _microfacet_exponent(alpha, approx)
            how = f"metal: Kd = 0, Ks = F0(η,k)·specular_reflectance, n = 2/α²−2 = {n:.1f} (α={alpha:g})"
        else:
            n = _delta_exponent("conductor", approx)
            how = f"metal: Kd = 0, Ks = F0(η,k)·specular_reflectance, smooth: n = {n:g}"
    else:  # principled
        base, base_t = slots.per_hit("base_color", (0.5,) * 3)
        kd_tex = bsdf if base_t else None
        metallic = slots.constant("metallic", 0.0, scalar=True)
        if "eta" in params:   # principled takes its F0 from eta when given: specular = F0(η)/0.08
            eta = slots.constant("eta", 1.5, scalar=True)
            specular = f0_dielectric(eta) / 0.08
        else:
            specular = slots.constant("specular", 0.5, scalar=True)
        rough = slots.constant("roughness", 0.5, scalar=True)
        if base_t and metallic != 0.0:
            approx.append(("textured base_color with metallic > 0: Kd per hit, Ks from the constant default",
                           "Ks cannot be evaluated per hit for principled"))
        kd = tuple(b * (1.0 - metallic) for b in base)
        ks = tuple((1 - metallic) * 0.08 * specular + metallic * b for b in base)
        n = exponent_from_alpha(rough * rough)
        approx.append(("Kd = base_color·(1−metallic), Ks = lerp(0.08·specular, base_color, metallic), "
                       f"n = 2/α²−2 = {n:.1f} (α = roughness²)", "Disney principled is not a Phong lobe"))
        for name in ("clearcoat", "sheen", "spec_trans", "anisotropic", "flatness", "spec_tint"):
            if not params.keys_under(name):
                continue
            if params.is_texture(name):
                slots.constant(name, 0.0, scalar=True)   # named: texture mean, not evaluated
                approx.append((f"textured {name} ignored", "the local model has no such lobe"))
                continue
            v = as_scalar(params.get(name + ".value") if name + ".value" in params else params.get(name), 0.0)
            if v != 0.0:
                dep.approximate(slots.obj(name), f"{name} = {v:g} ignored", "the local model has no such lobe")
            else:
                dep.exact(slots.obj(name), "0: lobe off")
        for name, owner in (("clearcoat_gloss", "clearcoat"), ("sheen_tint", "sheen")):
            if params.keys_under(name):
                params.consume(name)  # irrelevant unless its lobe is on, which is named above
        how = (f"Kd = base_color·(1−metallic), Ks = lerp(0.08·specular, base_color, metallic), "
               f"n = 2/α²−2 = {n:.1f} (α = roughness² = {rough * rough:g}); approximate")
    for name, val in (("Kd", kd), ("Ks", ks)):
        if not all(math.isfinite(x) and x >= 0 for x in val):
            raise UnsupportedError(scene_path or "scene", f"shape '{shape_id}': BSDF '{plugin}' gives {name} = {val}, "
                                                          "which is not finite and >= 0")
    if not (math.isfinite(n) and n >= 0):
        raise UnsupportedError(scene_path or "scene", f"shape '{shape_id}': BSDF '{plugin}' gives exponent {n}")
    if plugin in ("bumpmap", "normalmap"):
        how += f"; {plugin}'s normal perturbation ignored"
    # the whole BSDF: exact only when the mapping and every slot are
    approx = extra + approx
    for detail, why in approx:
        dep.approximate(obj, detail, why)
    params.record_unused(dep, obj)
    outer.read |= params.read
    if plugin in WRAPPERS:
        outer.consume(prefix[:-1])   # the nested BSDF's own unused keys were reported above
        outer.record_unused(dep, obj)
    if not dep.status(obj) or dep.status(obj) == "exact":
        slot_status = {e.status for e in dep.about(f"bsdf '{label}'")}
        if slot_status <= {"exact"}:
            dep.exact(obj, f"{note_of(plugin, kind)}: {how}")
    tex = kd_tex
    return Material(kd=kd, ks=ks, exponent=n, two_sided=two_sided, kd_texture=tex, ks_texture=ks_tex,
                    exponent_texture=n_tex,
                    mapping=how + ("; two-sided" if two_sided else "") + ("; Kd textured" if tex is not None else "")
                    + ("; Ks textured" if ks_tex is not None else "")
                    + ("; n textured" if n_tex is not None else ""),
                    bsdf=note_of(plugin, kind))


def note_of(plugin: str, kind: str) -> str:
    return f"{plugin}" + (f"({kind})" if kind != plugin else "")


def _python_bsdf(bsdf, plugin: str, prefix: str):
    """The Python ``phong`` object (itself, or the one a ``twosided``/``bumpmap`` wraps), or None."""
    if plugin == "phong" or not prefix:
        return bsdf
    return None
