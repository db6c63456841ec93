"""The NumPy baseline: the local model's shading written in NumPy, over the renderer's own hit data.

What is compared is *only the shading*: ambient + Σ over point lights (Lambert + Phong specular)
for the physical preset with Phong shading, on the same arrays, both sides.

1. :class:`HitProbe` (a ``local_phong`` subclass) renders one pass and writes, per pixel, what the
   integrator's shading sees for Phong shading: hit position ``P``, oriented shading normal
   ``N``, ``to_viewer = -ray.d``, ``Kd``, ``Ks``, the exponent ``n`` and the ``lit`` mask.
2. :func:`shade_drjit` shades those arrays with localshade's own code
   (:func:`localshade.local.shading.light_terms` → :mod:`localshade.local.lights`,
   :mod:`localshade.local.illumination`), combined exactly as the integrator combines the terms.
3. :func:`shade_numpy` does the same in float32 NumPy (structure of arrays, whole-array
   operations, no Python loop over pixels).
4. :func:`check_agreement` asserts both give the same numbers, so the baseline is honest; the
   Dr.Jit result is also checked against the render's own beauty (it must be the same code).

Supported by the NumPy side: point lights, ``specular = phong``, any normalisation, the specular
cosine on or off, physical or polynomial attenuation, ``ambient = constant`` — what the benchmark
scene uses; anything else raises ``NotImplementedError``.
"""
from __future__ import annotations

import math

import numpy as np

import localshade

localshade.init()

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

from localshade.local.integrator import LocalPhongIntegrator  # noqa: E402
from localshade.local.shading import EvalPoint, light_terms  # noqa: E402

INV_PI = 1.0 / math.pi
PROBE_CHANNELS = ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "V.X", "V.Y", "V.Z",
                  "kd.R", "kd.G", "kd.B", "ks.R", "ks.G", "ks.B", "n.Y", "lit.Y"]


class HitProbe(LocalPhongIntegrator):
    """Writes the shading inputs of Phong shading (see the module notes) instead of radiance."""

    def aov_names(self):
        return list(PROBE_CHANNELS)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        desc = self.desc
        if self.model.shading != "phong" or self._textured:
            raise NotImplementedError("HitProbe: Phong shading of untextured materials only")
        active = mi.Bool(active)
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True, active=active)
        hit = active & si.is_valid()
        shape = dr.gather(mi.UInt32, desc.shape_lookup, dr.reinterpret_array(mi.UInt32, si.shape), hit)
        kd = dr.gather(mi.Color3f, self.kd_table, shape, hit)
        ks = dr.gather(mi.Color3f, self.ks_table, shape, hit)
        n_exp = dr.gather(mi.Float, self.exponent_table, shape, hit)
        two_sided = dr.gather(mi.Bool, self._two, shape, hit)
        supported = dr.gather(mi.Bool, self._ok, shape, hit)
        to_viewer = -ray.d
        front = dr.dot(si.sh_frame.n, to_viewer) > 0.0
        lit = hit & supported & (front | two_sided)
        n = dr.select(~front & two_sided, -si.sh_frame.n, si.sh_frame.n)
        z = lambda v: dr.select(hit, v, 0.0)  # noqa: E731
        return mi.Spectrum(0.0), hit, [*z(si.p), *z(n), *z(to_viewer), *z(kd), *z(ks), z(n_exp),
                                       dr.select(lit, 1.0, 0.0)]


def extract_hits(loaded, model) -> tuple[dict, object]:
    """One 1-spp pass of :class:`HitProbe` over ``loaded``: (dict of flat float32 arrays, desc)."""
    from localshade.local.render import render_frame
    probe = HitProbe(mi.Properties())
    probe.configure(model, label=loaded.label)
    probe.prepare(loaded.scene, loaded.sensor, loaded)
    names = ["R", "G", "B", "A"] + probe.aov_names()
    from dataclasses import replace
    frame = render_frame(replace(loaded, spp=1), probe, seed=0, channel_names=names)
    h = {k: np.ascontiguousarray(frame.channels[k].reshape(-1), dtype=np.float32) for k in PROBE_CHANNELS}
    return h, probe.desc


def _check_supported(desc, model):
    for light in desc.lights:
        if light.kind != "point" or light.normal is not None or light.flaps:
            raise NotImplementedError(f"NumPy baseline: point lights only (light '{light.id}' is {light.kind})")
    if model.specular != "phong" or model.ambient not in ("constant", "none"):
        raise NotImplementedError("NumPy baseline: specular = phong and ambient constant/none only")


# ---- Dr.Jit: localshade's own shading code -----------------------------------------------------

def to_drjit(h: dict) -> dict:
    """The hit arrays as evaluated Dr.Jit arrays (done before any clock starts)."""
    f = {k: mi.Float(v) for k, v in h.items()}
    d = {"p": mi.Point3f(f["P.X"], f["P.Y"], f["P.Z"]), "n": mi.Normal3f(f["N.X"], f["N.Y"], f["N.Z"]),
         "v": mi.Vector3f(f["V.X"], f["V.Y"], f["V.Z"]), "kd": mi.Color3f(f["kd.R"], f["kd.G"], f["kd.B"]),
         "ks": mi.Color3f(f["ks.R"], f["ks.G"], f["ks.B"]), "n_exp": f["n.Y"], "lit": f["lit.Y"] > 0.5}
    dr.eval(d)
    dr.sync_thread()
    return d


def shade_drjit(d: dict, desc, model) -> mi.Color3f:
    """Ambient + diffuse + specular radiance, combined as ``LocalPhongIntegrator.sample`` does."""
    kd, ks, lit = d["kd"], d["ks"], d["lit"]
    ambient = mi.Color3f(0.0)
    if model.ambient == "constant":
        ia = dr.opaque(mi.Color3f, desc.ambient) + model.ambient_intensity
        ka = kd if model.ambient_ka == "diffuse" else kd + ks
        ambient = dr.select(lit, INV_PI * ka * ia, 0.0)
    diffuse = mi.Color3f(0.0)
    specular = mi.Color3f(0.0)
    for d_l, s_l in light_terms([EvalPoint(mi.Float(1.0), d["p"], d["n"], d["v"])], desc, d["n_exp"], model):
        diffuse += dr.select(lit, INV_PI * kd * d_l, 0.0)
        specular += dr.select(lit, INV_PI * ks * s_l, 0.0)
    return ambient + diffuse + specular


def run_drjit(d: dict, desc, model) -> np.ndarray:
    """Shade and evaluate (the timed unit); returns an (N, 3) float32 array (not timed)."""
    out = shade_drjit(d, desc, model)
    dr.eval(out)
    dr.sync_thread()
    return out


def as_numpy_rgb(out) -> np.ndarray:
    return np.stack([np.array(out[c], dtype=np.float32) for c in range(3)], axis=1)


# ---- NumPy -------------------------------------------------------------------------------------

def shade_numpy(h: dict, desc, model) -> np.ndarray:
    """The same shading in float32 NumPy; returns an (N, 3) array of radiance."""
    _check_supported(desc, model)
    f32 = np.float32
    px, py, pz = h["P.X"], h["P.Y"], h["P.Z"]
    nx, ny, nz = h["N.X"], h["N.Y"], h["N.Z"]
    vx, vy, vz = h["V.X"], h["V.Y"], h["V.Z"]
    kd = (h["kd.R"], h["kd.G"], h["kd.B"])
    ks = (h["ks.R"], h["ks.G"], h["ks.B"])
    n_exp = h["n.Y"]
    lit = h["lit.Y"] > 0.5
    inv_pi = f32(INV_PI)
    out = [np.zeros_like(px) for _ in range(3)]
    if model.ambient == "constant":
        for c in range(3):
            ia = f32(desc.ambient[c]) + f32(model.ambient_intensity)
            ka = kd[c] if model.ambient_ka == "diffuse" else kd[c] + ks[c]
            out[c] += np.where(lit, inv_pi * ka * ia, f32(0))
    if model.normalisation == "none":
        norm = None
    else:
        norm = (n_exp + f32(2.0)) * f32(0.5)
    for light in desc.lights:
        lx, ly, lz = (f32(x) for x in light.position)
        dx, dy, dz = lx - px, ly - py, lz - pz
        dist = np.sqrt(dx * dx + dy * dy + dz * dz)
        inv = f32(1.0) / dist
        dx *= inv
        dy *= inv
        dz *= inv                                      # to_light, unit
        if light.attenuation is None:
            fatt = f32(1.0) / (dist * dist)
        else:
            c1, c2, c3 = (f32(x) for x in light.attenuation)
            fatt = f32(1.0) / (c1 + c2 * dist + c3 * (dist * dist))
            if model.attenuation_clamp:
                fatt = np.minimum(fatt, f32(1.0))
        ndl_raw = nx * dx + ny * dy + nz * dz
        ndl = np.maximum(ndl_raw, f32(0.0))
        two = f32(2.0) * ndl_raw                       # R = 2 (N·L) N - L (illumination.reflect)
        rdv = (two * nx - dx) * vx + (two * ny - dy) * vy + (two * nz - dz) * vz
        cos_a = np.maximum(rdv, f32(0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.power(cos_a, n_exp)
        if norm is not None:
            s *= norm
        s = np.where(cos_a > 0, s, f32(0.0))
        if model.specular_cosine:
            s *= ndl
        s = np.where(ndl > 0, s, f32(0.0))
        for c in range(3):
            received = f32(light.intensity[c]) * fatt
            out[c] += np.where(lit, inv_pi * kd[c] * (ndl * received), f32(0.0))
            out[c] += np.where(lit, inv_pi * ks[c] * (s * received), f32(0.0))
    return np.stack(out, axis=1)


def check_agreement(a: np.ndarray, b: np.ndarray, *, rel_tol: float = 1e-4) -> dict:
    """Max abs/rel difference of two (N, 3) radiance arrays; raises if beyond ``rel_tol`` of the peak."""
    diff = np.abs(a.astype(np.float64) - b.astype(np.float64))
    peak = float(max(np.max(np.abs(a)), 1e-12))
    out = {"max_abs_diff": float(np.max(diff)), "peak": peak, "max_diff_over_peak": float(np.max(diff) / peak),
           "rel_tol": rel_tol}
    if not np.all(np.isfinite(a)) or not np.all(np.isfinite(b)) or out["max_diff_over_peak"] > rel_tol:
        raise AssertionError(f"NumPy and Dr.Jit shading disagree: max |Δ| = {out['max_abs_diff']:.3g} "
                             f"({out['max_diff_over_peak']:.3g} of the peak {peak:.3g}; allowed {rel_tol:g})")
    return out
