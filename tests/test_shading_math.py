"""Unit tests of the local shading math on small Dr.Jit arrays, against scalar textbook formulas.

Calls the functions of :mod:`localshade.local.illumination` and :mod:`localshade.local.lights`
directly — no scene, no ``mi.render`` — the way Mitsuba tests each plugin on its own.  Each test
prints both numbers.  Formulas (``docs/design.md`` §2): Lambert ``(N·L)⁺``; Phong ``((R·V)⁺)ⁿ``,
``R = 2(N·L)N − L``, energy-normalised ×(n+2)/2; Blinn-Phong ``((N·H)⁺)ⁿ``, ``H = (L+V)/|L+V|``,
×(n+2)(n+4)/(8(2^(−n/2)+n)) exact or ×(n+8)/8 approximate; the specular cosine ×N·L;
attenuation ``min(1/(c1 + c2·d + c3·d²), 1)``; spot falloff linear in angle (Mitsuba), hard cone,
Warn ``cosᵖθ``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st


@pytest.fixture(scope="module")
def m(mi):
    """The modules under test, imported once the variant is set."""
    import drjit as dr
    from localshade.local import config, illumination, lights
    from localshade.local.description import Light
    return dataclasses.make_dataclass("M", ["mi", "dr", "config", "ill", "lights", "Light"])(
        mi, dr, config, illumination, lights, Light)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _vec(m, vs):
    """A Dr.Jit Vector3f from a list of 3-vectors."""
    a = np.asarray(vs, float).reshape(-1, 3)
    return m.mi.Vector3f(a[:, 0], a[:, 1], a[:, 2])


def _np(x):
    return np.asarray(x, float).reshape(-1)


def _model(m, **kw):
    return dataclasses.replace(m.config.PHYSICAL, **kw)


# ---- scalar textbook formulas -------------------------------------------------------------------

def phong_s(n_, l, v, e, *, norm="none", cosine=False):
    n_, l, v = _unit(n_), _unit(l), _unit(v)
    ndl = float(n_ @ l)
    if ndl <= 0:
        return 0.0
    r = 2 * ndl * n_ - l
    c = max(float(r @ v), 0.0)
    s = 0.0 if c == 0 else c ** e
    s *= {"none": 1.0, "energy": (e + 2) / 2}[norm]
    return s * ndl if cosine else s


def blinn_s(n_, l, v, e, *, norm="none", cosine=False):
    n_, l, v = _unit(n_), _unit(l), _unit(v)
    ndl = float(n_ @ l)
    if ndl <= 0:
        return 0.0
    h = _unit(l + v)
    c = max(float(n_ @ h), 0.0)
    s = 0.0 if c == 0 else c ** e
    s *= {"none": 1.0, "energy": (e + 2) * (e + 4) / (8 * (2 ** (-e / 2) + e)),
          "energy_approx": (e + 8) / 8}[norm]
    return s * ndl if cosine else s


CASES = [  # normal, to_light, to_viewer
    ((0, 0, 1), (0, 0.3, 1), (0.2, -0.1, 1)),
    ((0, 0, 1), (1, 0, 1), (-1, 0, 1)),              # mirror configuration: R = V
    ((0, 1, 1), (0.5, 1, 0.2), (-0.3, 0.8, 1)),
    ((0, 0, 1), (1, 0, 0.05), (0, 1, 0.4)),          # grazing light
]


def _spec(m, model, n_, l, v, e):
    ndl = m.dr.maximum(m.dr.dot(_vec(m, n_), _vec(m, l)), 0.0)
    return float(_np(m.ill.specular_factor(ndl, _vec(m, n_), _vec(m, l), _vec(m, v), m.mi.Float(e), model))[0])


def test_lambert_is_the_clamped_cosine(m):
    ns = [_unit(c[0]) for c in CASES] + [_unit((0, 0, 1))]
    ls = [_unit(c[1]) for c in CASES] + [_unit((0, 0.2, -1))]          # last: light behind
    got = _np(m.ill.terms(_vec(m, ns), _vec(m, ls), _vec(m, ls), m.mi.Float(10.0), _model(m)).diffuse)
    want = [max(float(n_ @ l), 0.0) for n_, l in zip(ns, ls)]
    print("Lambert", got, want)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("specular, norm, cosine", [
    ("phong", "none", False), ("phong", "energy", False), ("phong", "energy", True),
    ("blinn", "none", False), ("blinn", "energy", False), ("blinn", "energy_approx", False),
    ("blinn", "energy", True)])
@pytest.mark.parametrize("e", [1.0, 10.0, 100.0])
def test_specular_lobe_against_the_textbook(m, specular, norm, cosine, e):
    model = _model(m, specular=specular, normalisation=norm, specular_cosine=cosine)
    ref = phong_s if specular == "phong" else blinn_s
    for n_, l, v in CASES:
        n_, l, v = _unit(n_), _unit(l), _unit(v)
        got = _spec(m, model, n_, l, v, e)
        want = ref(n_, l, v, e, norm=norm, cosine=cosine)
        print(specular, norm, cosine, e, got, want)
        assert got == pytest.approx(want, rel=2e-5, abs=1e-7)


def test_mirror_direction_peaks_the_phong_lobe(m):
    n_, l = _unit((0, 0, 1)), _unit((1, 0, 1))
    r = _np(m.ill.reflect(_vec(m, l), _vec(m, n_)))
    print("R", r)
    np.testing.assert_allclose(r, _unit((-1, 0, 1)), atol=1e-6)
    assert _spec(m, _model(m, normalisation="none", specular_cosine=False), n_, l, r, 50.0) == pytest.approx(1.0, rel=1e-5)


@pytest.mark.parametrize("constants, clamp", [((1.0, 0.0, 0.0), True), ((0.0, 0.0, 1.0), True),
                                              ((0.5, 0.2, 0.1), True), ((0.5, 0.2, 0.1), False),
                                              (None, True)])
def test_attenuation(m, constants, clamp):
    d = np.array([0.25, 0.5, 1.0, 2.0, 7.5])
    got = _np(m.lights.attenuation(m.mi.Float(d), constants, clamp=clamp))
    if constants is None:
        want = 1 / d ** 2
    else:
        c1, c2, c3 = constants
        want = 1 / (c1 + c2 * d + c3 * d ** 2)
        want = np.minimum(want, 1.0) if clamp else want
    print("fatt", got, want)
    np.testing.assert_allclose(got, want, rtol=1e-6)


def _spot(m, cutoff=40.0, beam=20.0):
    return m.Light(id="s", kind="spot", intensity=(1.0, 1.0, 1.0), position=(0, 0, 0), direction=(0, 0, -1),
                   cutoff_deg=cutoff, beam_width_deg=beam)


@pytest.mark.parametrize("falloff", ["mitsuba", "cone", "warn"])
def test_spot_falloff(m, falloff):
    theta = np.radians([0.0, 10.0, 19.9, 25.0, 30.0, 39.0, 41.0, 80.0])
    model = _model(m, spot_falloff=falloff, warn_exponent=8.0)
    got = _np(m.lights.spot_falloff(m.mi.Float(np.cos(theta)), _spot(m), model))
    cut, beam = math.radians(40.0), math.radians(20.0)
    if falloff == "mitsuba":
        want = np.where(theta <= beam, 1.0, (cut - theta) / (cut - beam))
    elif falloff == "cone":
        want = np.ones_like(theta)
    else:
        want = np.cos(theta) ** 8.0
    want = np.where(theta < cut, want, 0.0)
    print(falloff, got, want)
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6)


def test_point_light_sample(m):
    light = m.Light(id="p", kind="point", intensity=(4.0, 2.0, 1.0), position=(0, 0, 3), attenuation=(0.0, 0.0, 1.0))
    p = m.mi.Point3f([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    s = m.lights.sample_light(light, p, _model(m, attenuation_clamp=True))
    d = np.array([3.0, math.sqrt(10.0)])
    got = np.array([_np(s.intensity.x), _np(s.intensity.y)])
    want = np.array([4.0 / d ** 2, 2.0 / d ** 2])
    print("I·fatt", got, want)
    np.testing.assert_allclose(got, want, rtol=1e-6)
    np.testing.assert_allclose(_np(s.to_light.z), 3.0 / d, rtol=1e-6)


# ---- properties ------------------------------------------------------------------------------

_dir = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(max_examples=40, deadline=None)
@given(n_=_dir, l=_dir, v=_dir, e=st.floats(0.5, 200.0))
def test_negative_cosines_clamp(m, n_, l, v, e):
    n_, l, v = _unit(n_), _unit(l), _unit(v)
    t = m.ill.terms(_vec(m, n_), _vec(m, l), _vec(m, v), m.mi.Float(e),
                    _model(m, specular="phong", normalisation="energy", specular_cosine=True))
    dif, spe = float(_np(t.diffuse)[0]), float(_np(t.specular)[0])
    assert dif >= 0 and spe >= 0 and math.isfinite(spe)
    if float(n_ @ l) <= 0:                               # back face as seen from the light
        assert dif == 0 and spe == 0


@settings(max_examples=40, deadline=None)
@given(l=_dir, v=_dir, e=st.floats(0.5, 200.0))
def test_normalised_phong_lobe_is_reciprocal(m, l, v, e):
    """The BRDF ρs(n+2)/(2π)cosⁿα is symmetric in its two directions: R(L)·V = R(V)·L."""
    n_ = _unit((0, 0, 1))
    l, v = _unit(np.abs(l) * (1, 1, 1)), _unit(np.abs(v) * (1, 1, 1))   # both in the upper hemisphere
    model = _model(m, specular="phong", normalisation="energy", specular_cosine=False)
    a, b = _spec(m, model, n_, l, v, e), _spec(m, model, n_, v, l, e)
    assert a == pytest.approx(b, rel=1e-4, abs=1e-6)


@pytest.mark.parametrize("e", [1.0, 10.0, 100.0])
@pytest.mark.parametrize("incident_deg", [0.0, 45.0, 80.0])
def test_physical_preset_reflects_at_most_the_incident_energy(m, e, incident_deg):
    """Directional albedo of the physical specular term, ∫ s/π dω over the hemisphere (midpoint
    rule), is at most 1 (``s`` already holds the N·L of the outgoing direction)."""
    nt, nphi = 400, 400
    th = (np.arange(nt) + 0.5) * (math.pi / 2) / nt
    ph = (np.arange(nphi) + 0.5) * 2 * math.pi / nphi
    T, P = np.meshgrid(th, ph, indexing="ij")
    dirs = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    a = math.radians(incident_deg)
    view = np.tile([math.sin(a), 0.0, math.cos(a)], (len(dirs), 1))
    normal = np.tile([0.0, 0.0, 1.0], (len(dirs), 1))
    model = m.config.PHYSICAL
    t = m.ill.terms(_vec(m, normal), _vec(m, dirs), _vec(m, view), m.mi.Float(e), model)
    dw = (np.sin(T) * (math.pi / 2 / nt) * (2 * math.pi / nphi)).reshape(-1)
    albedo = float(np.sum(_np(t.specular) / math.pi * dw))
    print(f"n={e} θi={incident_deg}: specular albedo {albedo:.5f}")
    assert 0 < albedo <= 1.0 + 1e-3
    if incident_deg == 0.0:
        # closed form at normal incidence: R·V = cos θ, so (n+2)/(2π) ∫ cosⁿ⁺¹θ dω = 1 exactly
        assert albedo == pytest.approx(1.0, rel=2e-3)
    else:
        assert albedo < 1.0            # the lobe is cut by the horizon


def test_zero_to_the_zero_at_grazing(m):
    """``dr.power(0, 0)`` is NaN for Dr.Jit arrays (1 only for Python scalars); the specular factor
    must still be 0, never NaN, at a zero cosine with exponent 0."""
    dr, mi = m.dr, m.mi
    print("dr.power(Float(0), Float(0)) =", dr.power(mi.Float(0.0), mi.Float(0.0)),
          " dr.power(0.0, 0.0) =", dr.power(0.0, 0.0))
    assert math.isnan(float(_np(dr.power(mi.Float(0.0), mi.Float(0.0)))[0]))
    assert dr.power(0.0, 0.0) == 1.0
    n_, l = _unit((0, 0, 1)), _unit((1, 0, 1))
    v = _unit((0, 1, 0))                        # R·V = 0 exactly: R = (−1, 0, 1)/√2
    for spec in ("phong", "blinn"):
        model = _model(m, specular=spec, normalisation="none", specular_cosine=False)
        got = _spec(m, model, n_, l, v if spec == "phong" else _unit((0, 0, -1)), 0.0)
        print(spec, "s at zero cosine, n = 0:", got)
        assert got == 0.0


def test_back_faces_get_no_light(m):
    """A surface facing away from the light (N·L < 0) receives neither diffuse nor specular light,
    whatever the viewer, in both presets."""
    n_ = _unit((0, 0, 1))
    l = _unit((0.3, 0.0, -1.0))
    for preset in (m.config.TEXTBOOK, m.config.PHYSICAL):
        for v in (_unit((0, 0, 1)), _unit((0.3, 0, -1)), _unit((-0.3, 0, 1))):
            t = m.ill.terms(_vec(m, n_), _vec(m, l), _vec(m, v), m.mi.Float(10.0), preset)
            assert float(_np(t.diffuse)[0]) == 0.0 and float(_np(t.specular)[0]) == 0.0
