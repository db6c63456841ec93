"""Tests of the ``phong`` BSDF plugin (:mod:`localshade.reference.phong_bsdf`).

What is checked, and how:

* sampling against the pdf: Mitsuba's own Pearson chi² test (``mitsuba.chi2``), at several
  incident angles and exponents, and the same test *rejecting* two deliberately wrong pdfs;
* ``eval`` and ``pdf`` against the closed-form expressions, evaluated in float64;
* energy: the mean sample weight (a white-furnace estimate of the albedo) against
  ``ρd + ρs · A(θi, n)`` with :func:`~localshade.reference.phong_bsdf.phong_lobe_albedo`;
* a small render with Mitsuba's ``direct`` integrator and a point light;
* parameter validation and the energy-conservation warning.

Conventions are Mitsuba's: local shading frame, ``si.wi`` towards the viewer, ``wo`` towards the
light (the sampled direction).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import localshade
from localshade.errors import InputError

# Chi² cases: every one must pass; the significance level is Šidák-corrected over all of them.
CHI2_ANGLES = (0.0, 30.0, 60.0, 80.0)
CHI2_EXPONENTS = (1.0, 10.0, 100.0)
CHI2_MIXES = ((0.5, 0.5),)                      # (ρd, ρs): both lobes sampled about equally
CHI2_EXTRA = ((45.0, 10.0, (0.0, 0.8)),         # pure Phong lobe
              (45.0, 0.0, (0.3, 0.6)))          # n = 0: uniform over the mirror hemisphere
CHI2_COUNT = len(CHI2_ANGLES) * len(CHI2_EXPONENTS) * len(CHI2_MIXES) + len(CHI2_EXTRA)
CHI2_SAMPLES = 1_000_000
CHI2_RES = 101                                  # Mitsuba's default; odd on purpose
CHI2_IRES = 16  # trapezoid points per cell side; the default 4 misses ~2% of an n = 100 lobe


@pytest.fixture(scope="module")
def mi():
    """The Mitsuba module, with the ``llvm_ad_rgb`` variant and localshade's plugins."""
    return localshade.init("llvm_ad_rgb")


@pytest.fixture(scope="module")
def phong(mi):
    """The :mod:`localshade.reference.phong_bsdf` module (it can only be imported after ``init``)."""
    from localshade.reference import phong_bsdf
    return phong_bsdf


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------

def direction(theta_deg: float, phi_deg: float = 0.0) -> list[float]:
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def phong_dict(rho_d=0.5, rho_s=0.5, n=30.0, bsdf_type="phong") -> dict:
    def spectrum(v):
        return {"type": "rgb", "value": list(v)} if isinstance(v, (tuple, list)) else float(v)
    return {"type": bsdf_type, "diffuse_reflectance": spectrum(rho_d),
            "specular_reflectance": spectrum(rho_s), "exponent": float(n)}


def make_si(mi, wi, count: int):
    import drjit as dr
    si = dr.zeros(mi.SurfaceInteraction3f, count)
    si.wi = mi.Vector3f(wi)
    return si


def run_chi2(mi, bsdf: dict, theta_deg: float, test_count: int):
    from mitsuba import chi2
    sample_func, pdf_func = chi2.BSDFAdapter(bsdf["type"], bsdf, wi=direction(theta_deg))
    test = chi2.ChiSquareTest(domain=chi2.SphericalDomain(), sample_func=sample_func,
                              pdf_func=pdf_func, sample_dim=3, sample_count=CHI2_SAMPLES,
                              res=CHI2_RES, ires=CHI2_IRES)
    # quiet=True: on failure ChiSquareTest would otherwise write chi2_data.py into the cwd.
    passed = test.run(significance_level=0.01, test_count=test_count, quiet=True)
    return passed, test


def eval_rtol(n: float) -> float:
    """Relative tolerance of float32 ``eval`` against float64: 1e-6, widened for sharp lobes.

    ``cos α`` is a float32 dot product (relative error up to ~1e-7), and ``cosⁿα`` multiplies
    that error by n; n <= 20 is held to 1e-6.
    """
    return 1e-6 * max(1.0, n / 20.0)


def expected_eval(wi, wo, rho_d, rho_s, n):
    """Closed form of ``f · cos θo`` in float64 (per channel), from the float32 directions."""
    wi = np.asarray(wi, dtype=np.float32).astype(np.float64)
    wo = np.asarray(wo, dtype=np.float32).astype(np.float64)
    rho_d = np.float32(rho_d).astype(np.float64)   # the plugin stores float32 values
    rho_s = np.float32(rho_s).astype(np.float64)
    n = float(np.float32(n))
    if wi[2] <= 0 or wo[2] <= 0:
        return np.zeros(np.broadcast(rho_d, rho_s).shape or (1,)), 0.0, 0.0, 0.0
    mirror = np.array([-wi[0], -wi[1], wi[2]])
    cos_alpha = float(np.dot(wo, mirror))
    lobe = cos_alpha ** n if cos_alpha > 0 else 0.0
    f = rho_d / math.pi + rho_s * (n + 2.0) / (2.0 * math.pi) * lobe
    return f * wo[2], cos_alpha, lobe, wo[2]


# ---------------------------------------------------------------------------------------------
# (a) Chi² goodness of fit of sample() against pdf()
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("rho", CHI2_MIXES, ids=lambda r: f"rd{r[0]}-rs{r[1]}")
@pytest.mark.parametrize("exponent", CHI2_EXPONENTS, ids=lambda n: f"n{n:g}")
@pytest.mark.parametrize("theta", CHI2_ANGLES, ids=lambda t: f"theta{t:g}")
def test_chi2_sampling_matches_pdf(mi, phong, theta, exponent, rho):
    passed, test = run_chi2(mi, phong_dict(rho[0], rho[1], exponent), theta, CHI2_COUNT)
    print(f"chi2 phong θi={theta:g}° n={exponent:g} ρd={rho[0]} ρs={rho[1]}: "
          f"p-value = {test.p_value:.4g}\n{test.messages}")
    assert passed, test.messages


@pytest.mark.parametrize("theta,exponent,rho", CHI2_EXTRA,
                         ids=lambda v: str(v).replace(" ", ""))
def test_chi2_sampling_matches_pdf_special_lobes(mi, phong, theta, exponent, rho):
    passed, test = run_chi2(mi, phong_dict(rho[0], rho[1], exponent), theta, CHI2_COUNT)
    print(f"chi2 phong θi={theta:g}° n={exponent:g} ρd={rho[0]} ρs={rho[1]}: "
          f"p-value = {test.p_value:.4g}\n{test.messages}")
    assert passed, test.messages


# ---------------------------------------------------------------------------------------------
# (b) The chi² test has teeth: it rejects wrong pdfs
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wrong_pdf_plugins(mi, phong):
    """Two broken variants of the plugin: same sampler, wrong ``pdf``."""
    import drjit as dr

    class LobeNormWrong(phong.PhongBSDF):
        """pdf of the lobe normalised with n instead of n + 1."""

        def pdf(self, ctx, si, wo, active=True):
            rho_d, rho_s, n = self._lobes(si, active)
            p = self._glossy_probability(rho_d, rho_s, True, True)
            cos_o = mi.Frame3f.cos_theta(wo)
            cos_alpha = dr.dot(wo, mi.reflect(si.wi))
            lobe = dr.select(cos_alpha > 0, dr.power(dr.maximum(cos_alpha, 1e-30), n), 0.0)
            value = (1 - p) * cos_o * dr.inv_pi + p * n * dr.inv_two_pi * lobe
            return dr.select((cos_o > 0) & (mi.Frame3f.cos_theta(si.wi) > 0), value, 0.0)

    class ExtraCosine(phong.PhongBSDF):
        """The right pdf multiplied by cos θo (a classic solid-angle/projected mix-up)."""

        def pdf(self, ctx, si, wo, active=True):
            return super().pdf(ctx, si, wo, active) * mi.Frame3f.cos_theta(wo)

    mi.register_bsdf("phong_wrong_norm", lambda props: LobeNormWrong(props))
    mi.register_bsdf("phong_wrong_cos", lambda props: ExtraCosine(props))
    return ("phong_wrong_norm", "phong_wrong_cos")


@pytest.mark.parametrize("which", [0, 1], ids=["lobe-pdf-uses-n", "pdf-times-cos"])
def test_chi2_rejects_wrong_pdf(mi, wrong_pdf_plugins, which):
    name = wrong_pdf_plugins[which]
    passed, test = run_chi2(mi, phong_dict(0.5, 0.5, 10.0, bsdf_type=name), 30.0, 1)
    print(f"chi2 {name} θi=30° n=10: p-value = {test.p_value:.4g}\n{test.messages}")
    assert not passed, f"chi² accepted a wrong pdf ({name}), p = {test.p_value}"
    assert test.p_value < 1e-6 or test.fail


# ---------------------------------------------------------------------------------------------
# (c) eval / pdf against the closed form
# ---------------------------------------------------------------------------------------------

EVAL_CASES = [
    # (θi, φi), (θo, φo), ρd, ρs, n
    ((0.0, 0.0), (0.0, 0.0), 0.5, 0.2, 30.0),      # at the mirror direction: cos α = 1
    ((30.0, 0.0), (30.0, 180.0), 0.5, 0.2, 30.0),  # mirror direction, oblique
    ((30.0, 0.0), (40.0, 170.0), 0.25, 0.7, 10.0),
    ((60.0, 45.0), (50.0, 200.0), 0.1, 0.9, 1.0),
    ((10.0, 0.0), (70.0, 90.0), 0.4, 0.4, 2.0),
    ((45.0, 0.0), (45.0, 0.0), 0.3, 0.6, 5.0),     # back-scatter: cos α = 0 → lobe is 0
    ((20.0, 0.0), (25.0, 175.0), 0.0, 1.0, 100.0),
    ((45.0, 0.0), (80.0, 60.0), 0.3, 0.6, 0.0),    # n = 0: uniform over the mirror hemisphere
]


@pytest.mark.parametrize("case", EVAL_CASES, ids=lambda c: f"wi{c[0]}-wo{c[1]}-n{c[4]:g}")
def test_eval_and_pdf_match_closed_form(mi, phong, case):
    (ti, pi_), (to, po), rho_d, rho_s, n = case
    wi, wo = direction(ti, pi_), direction(to, po)
    bsdf = mi.load_dict(phong_dict(rho_d, rho_s, n))
    si = make_si(mi, wi, 1)
    ctx = mi.BSDFContext()
    value = np.asarray(bsdf.eval(ctx, si, mi.Vector3f(wo)), dtype=np.float64).ravel()
    pdf = float(np.asarray(bsdf.pdf(ctx, si, mi.Vector3f(wo)))[0])

    want, cos_alpha, lobe, cos_o = expected_eval(wi, wo, rho_d, rho_s, n)
    p_glossy = float(np.float32(rho_s)) / (float(np.float32(rho_d)) + float(np.float32(rho_s)))
    want_pdf = (1 - p_glossy) * cos_o / math.pi + p_glossy * (n + 1) / (2 * math.pi) * lobe
    rel = np.max(np.abs(value - want) / np.maximum(np.abs(want), 1e-30))
    print(f"eval {value} vs closed form {want} (rel. err. {rel:.2g}); pdf {pdf} vs {want_pdf}; "
          f"cos α = {cos_alpha:.6f}")
    np.testing.assert_allclose(value, want, rtol=eval_rtol(n), atol=1e-12)
    np.testing.assert_allclose(pdf, want_pdf, rtol=eval_rtol(n), atol=1e-12)

    value2, pdf2 = bsdf.eval_pdf(ctx, si, mi.Vector3f(wo))
    np.testing.assert_allclose(np.asarray(value2).ravel(), value, rtol=1e-7)
    np.testing.assert_allclose(np.asarray(pdf2).ravel(), pdf, rtol=1e-7)


def test_eval_is_per_channel(mi, phong):
    rho_d, rho_s = (0.6, 0.2, 0.1), (0.1, 0.3, 0.5)
    wi, wo = direction(35.0, 10.0), direction(30.0, 185.0)
    bsdf = mi.load_dict(phong_dict(rho_d, rho_s, 20.0))
    value = np.asarray(bsdf.eval(mi.BSDFContext(), make_si(mi, wi, 1), mi.Vector3f(wo))).ravel()
    want = expected_eval(wi, wo, np.array(rho_d), np.array(rho_s), 20.0)[0]
    print("eval per channel", value, "closed form", want)
    np.testing.assert_allclose(value, want, rtol=1e-6)


@pytest.mark.parametrize("wi,wo", [(direction(30.0), direction(100.0, 180.0)),   # wo below
                                   (direction(120.0), direction(30.0)),           # wi below
                                   (direction(150.0), direction(150.0, 180.0)),   # both below
                                   (direction(30.0), [-1.0, 0.0, 0.0]),           # wo grazing
                                   ([1.0, 0.0, 0.0], direction(30.0, 180.0))])    # wi grazing
def test_zero_below_the_horizon(mi, phong, wi, wo):
    bsdf = mi.load_dict(phong_dict(0.5, 0.5, 1.0))
    si = make_si(mi, wi, 1)
    ctx = mi.BSDFContext()
    value, pdf = bsdf.eval_pdf(ctx, si, mi.Vector3f(wo))
    print("below horizon:", value, pdf)
    assert np.all(np.asarray(value) == 0) and np.all(np.asarray(pdf) == 0)


def test_back_side_sample_is_zero(mi, phong):
    import drjit as dr
    bsdf = mi.load_dict(phong_dict(0.5, 0.5, 10.0))
    count = 1024
    rng = np.random.default_rng(3)
    si = make_si(mi, direction(120.0), count)
    bs, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(rng.random(count)),
                             mi.Point2f(rng.random(count), rng.random(count)))
    assert dr.all(dr.all(weight == 0, axis=None))
    assert dr.all(bs.pdf == 0)


def test_component_selection(mi, phong):
    """component 0 = diffuse, 1 = glossy; the other lobe is neither evaluated nor sampled."""
    import drjit as dr
    rho_d, rho_s, n = 0.4, 0.5, 8.0
    wi, wo = direction(30.0), direction(35.0, 180.0)
    bsdf = mi.load_dict(phong_dict(rho_d, rho_s, n))
    si = make_si(mi, wi, 1)
    _, _, lobe, cos_o = expected_eval(wi, wo, rho_d, rho_s, n)
    rd, rs = float(np.float32(rho_d)), float(np.float32(rho_s))
    for component, want, want_pdf, flag in (
            (0, rd / math.pi * cos_o, cos_o / math.pi, mi.BSDFFlags.DiffuseReflection),
            (1, rs * (n + 2) / (2 * math.pi) * lobe * cos_o, (n + 1) / (2 * math.pi) * lobe,
             mi.BSDFFlags.GlossyReflection)):
        ctx = mi.BSDFContext()
        ctx.component = component
        value, pdf = bsdf.eval_pdf(ctx, si, mi.Vector3f(wo))
        print(f"component {component}: eval {value} want {want}; pdf {pdf} want {want_pdf}")
        np.testing.assert_allclose(np.asarray(value).ravel(), want, rtol=1e-6)
        np.testing.assert_allclose(np.asarray(pdf).ravel(), want_pdf, rtol=1e-6)

        count = 4096
        rng = np.random.default_rng(component)
        bs, _ = bsdf.sample(ctx, make_si(mi, wi, count), mi.Float(rng.random(count)),
                            mi.Point2f(rng.random(count), rng.random(count)))
        assert dr.all(bs.sampled_component == component)
        assert dr.all(bs.sampled_type == +flag)

    ctx = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.Transmission)
    value, pdf = bsdf.eval_pdf(ctx, si, mi.Vector3f(wo))
    assert np.all(np.asarray(value) == 0) and np.all(np.asarray(pdf) == 0)


def test_flags(mi, phong):
    bsdf = mi.load_dict(phong_dict())
    flags = bsdf.flags()
    assert mi.has_flag(flags, mi.BSDFFlags.DiffuseReflection)
    assert mi.has_flag(flags, mi.BSDFFlags.GlossyReflection)
    assert mi.has_flag(flags, mi.BSDFFlags.FrontSide)
    assert not mi.has_flag(flags, mi.BSDFFlags.Transmission)
    assert not mi.has_flag(flags, mi.BSDFFlags.BackSide)
    assert bsdf.component_count() == 2
    assert "PhongBSDF" in str(bsdf)


# ---------------------------------------------------------------------------------------------
# (d) Energy: white-furnace estimate of the albedo from the sampler's weights
# ---------------------------------------------------------------------------------------------

def test_lobe_albedo_closed_forms(phong):
    # A = 1 at normal incidence for every n; n = 0 gives (1 + cos θi) / 2; n → ∞ gives cos θi.
    for n in (0.0, 1.0, 10.0, 1000.0):
        assert phong.phong_lobe_albedo(1.0, n) == pytest.approx(1.0, abs=1e-12)
    c = np.cos(np.radians([10.0, 30.0, 60.0, 80.0]))
    np.testing.assert_allclose(phong.phong_lobe_albedo(c, 0.0), (1 + c) / 2, rtol=1e-9)
    np.testing.assert_allclose(phong.phong_lobe_albedo(c[:3], 1e5), c[:3], rtol=1e-3)
    grid = phong.phong_lobe_albedo(np.linspace(0, 1, 11)[:, None], [0.0, 1.0, 10.0, 100.0])
    assert np.all(grid <= 1 + 1e-12) and np.all(grid >= 0)
    assert np.all(np.diff(grid, axis=0) >= -1e-12)           # rises towards normal incidence


@pytest.mark.parametrize("exponent", (1.0, 10.0, 100.0), ids=lambda n: f"n{n:g}")
@pytest.mark.parametrize("theta", (0.0, 30.0, 60.0, 80.0), ids=lambda t: f"theta{t:g}")
def test_white_furnace_albedo(mi, phong, theta, exponent):
    rho_d, rho_s = np.array([0.2, 0.5, 0.7]), np.array([0.8, 0.5, 0.3])   # ρd + ρs = 1
    bsdf = mi.load_dict(phong_dict(tuple(rho_d), tuple(rho_s), exponent))
    count = 1 << 19
    rng = np.random.default_rng(int(theta * 1000 + exponent))
    wi = direction(theta, 20.0)
    si = make_si(mi, wi, count)
    ctx = mi.BSDFContext()
    bs, weight = bsdf.sample(ctx, si, mi.Float(rng.random(count)),
                             mi.Point2f(rng.random(count), rng.random(count)))
    w = np.asarray(weight, dtype=np.float64).reshape(3, -1) if np.asarray(weight).shape[0] == 3 \
        else np.asarray(weight, dtype=np.float64).T
    estimate = w.mean(axis=1)
    sigma = w.std(axis=1) / math.sqrt(count)
    albedo = phong.phong_lobe_albedo(math.cos(math.radians(theta)), exponent)
    want = np.float32(rho_d).astype(np.float64) + np.float32(rho_s).astype(np.float64) * albedo
    print(f"furnace θi={theta:g}° n={exponent:g}: estimate {estimate} ± {sigma}, "
          f"closed form ρd + ρs·A = {want} (A = {albedo:.6f})")
    assert np.all(np.isfinite(w)) and np.all(w >= 0)
    assert np.all(np.abs(estimate - want) <= 5 * sigma + 1e-4)
    assert np.all(estimate <= 1 + 5 * sigma + 1e-4)

    # The weight is eval / pdf at the sampled direction.
    value, pdf = bsdf.eval_pdf(ctx, si, bs.wo)
    v = np.asarray(value, dtype=np.float64)
    v = v.reshape(3, -1) if v.shape[0] == 3 else v.T
    p = np.asarray(pdf, dtype=np.float64)
    ok = p > 0
    np.testing.assert_allclose(w[:, ok], v[:, ok] / p[ok], rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(np.asarray(bs.pdf)[ok], p[ok], rtol=1e-5)


# ---------------------------------------------------------------------------------------------
# (e) A render with Mitsuba's direct integrator
# ---------------------------------------------------------------------------------------------

RENDER_RES = 61            # odd: one pixel is centred on the sphere's apex (~0.46° wide)
LIGHT_INTENSITY = 16.0     # W/sr; the apex is 4 units from the light → irradiance 1 W/m²


def sphere_scene(mi, bsdf: dict):
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "direct"},
        "sensor": {
            "type": "perspective", "fov": 28.0,       # the sphere subtends 23°: corners are empty
            "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": RENDER_RES, "height": RENDER_RES,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": 4},
        },
        "ball": {"type": "sphere", "radius": 1.0, "bsdf": bsdf},
        # Co-located with the camera: at the apex, wi = wo = n, so cos α = 1.
        "light": {"type": "point", "position": [0, 0, 5],
                  "intensity": {"type": "uniform", "value": LIGHT_INTENSITY}},
    })


def test_render_point_light_direct(mi, phong):
    rho_d, rho_s, n = 0.5, 0.3, 10.0
    image = np.asarray(mi.render(sphere_scene(mi, phong_dict(rho_d, rho_s, n)), seed=1))
    centre = image[RENDER_RES // 2, RENDER_RES // 2]
    # Apex: L = I / d² · f(n, n) · cos 0 = 1 · (ρd/π + ρs (n+2)/(2π)).
    want = LIGHT_INTENSITY / 16.0 * (rho_d / math.pi + rho_s * (n + 2) / (2 * math.pi))
    print(f"render: centre pixel {centre}, apex closed form {want:.6f}; "
          f"min {image.min():.4g} max {image.max():.4g}; corner {image[0, 0]}")
    assert image.shape == (RENDER_RES, RENDER_RES, 3)
    assert np.all(np.isfinite(image)) and np.all(image >= 0)
    assert np.all(image[0, 0] == 0)                               # background: nothing there
    np.testing.assert_allclose(centre, want, rtol=1e-2)           # the pixel spans ~0.4°
    assert image.max() <= want * 1.001                            # the apex is the brightest

    # Without the lobe it is exactly Mitsuba's Lambertian BSDF (same samples, same seed).
    lambert = np.asarray(mi.render(sphere_scene(mi, {"type": "diffuse", "reflectance": 0.5}),
                                   seed=1))
    ours = np.asarray(mi.render(sphere_scene(mi, phong_dict(0.5, 0.0, n)), seed=1))
    print(f"render: phong(ρs=0) vs diffuse, max |Δ| = {np.abs(ours - lambert).max():.3g}")
    np.testing.assert_allclose(ours, lambert, rtol=1e-5, atol=1e-7)


# ---------------------------------------------------------------------------------------------
# (f) Parameter validation and (g) the energy warning
# ---------------------------------------------------------------------------------------------

def make_props(mi, **values):
    props = mi.Properties("phong")
    for key, value in values.items():
        props[key] = value
    return props


@pytest.mark.parametrize("key,value", [
    ("exponent", -1.0), ("exponent", float("nan")), ("exponent", float("inf")),
    ("diffuse_reflectance", -0.1), ("diffuse_reflectance", float("nan")),
    ("specular_reflectance", -0.5), ("specular_reflectance", float("inf")),
])
def test_bad_parameters_raise_input_error(mi, phong, key, value):
    with pytest.raises(InputError, match=f"phong BSDF: '{key}' must be") as info:
        phong.PhongBSDF(make_props(mi, **{key: value}))
    print(info.value)
    # Through Mitsuba's parser the same message arrives inside a RuntimeError.
    with pytest.raises(RuntimeError, match=f"phong BSDF: '{key}' must be"):
        mi.load_dict({"type": "phong", key: value})


def test_exponent_message_names_value(mi, phong):
    with pytest.raises(InputError) as info:
        phong.PhongBSDF(make_props(mi, exponent=-2.5))
    assert str(info.value) == "phong BSDF: 'exponent' must be a finite number >= 0, got -2.5"


def test_energy_warning(mi, phong):
    with pytest.warns(phong.EnergyConservationWarning, match="energy is not conserved") as record:
        mi.load_dict(phong_dict(0.8, 0.5, 10.0))
    print(record[0].message)
    with pytest.warns(phong.EnergyConservationWarning, match=r"\[1.1, 0.7, 0.4\]"):
        mi.load_dict(phong_dict((0.9, 0.5, 0.2), (0.2, 0.2, 0.2), 10.0))


def test_no_energy_warning_at_one(mi, phong):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mi.load_dict(phong_dict(0.8, 0.2, 10.0))      # 0.8f + 0.2f = 1.000000015
        mi.load_dict(phong_dict(0.5, 0.2, 10.0))
        mi.load_dict({"type": "phong"})                # defaults 0.5 + 0.2


def test_traverse_and_update(mi, phong):
    bsdf = mi.load_dict(phong_dict(0.5, 0.3, 10.0))
    params = mi.traverse(bsdf)
    keys = set(params.keys())
    print(params)
    assert {"diffuse_reflectance.value", "specular_reflectance.value", "exponent.value"} <= keys
    wi, wo = direction(30.0), direction(32.0, 182.0)
    si = make_si(mi, wi, 1)
    params["exponent.value"] = 40.0
    params.update()
    value = np.asarray(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(wo))).ravel()
    want = expected_eval(wi, wo, 0.5, 0.3, 40.0)[0]
    np.testing.assert_allclose(value, want, rtol=eval_rtol(40.0))


def test_update_with_bad_value_raises(mi, phong):
    params = mi.traverse(mi.load_dict(phong_dict(0.5, 0.3, 10.0)))
    params["exponent.value"] = -1.0
    with pytest.raises(InputError, match="'exponent' must be a finite number >= 0, got -1"):
        params.update()


def test_energy_warning_points_at_the_caller(mi, phong):
    with pytest.warns(phong.EnergyConservationWarning) as record:
        mi.load_dict(phong_dict(0.9, 0.9, 10.0))
    assert record[0].filename == __file__, record[0].filename


def test_docstring_xml_example_loads(mi, phong):
    import re
    xml = re.search(r'(<bsdf type="phong".*?</bsdf>)', phong.PhongBSDF.__doc__, re.S).group(1)
    bsdf = mi.load_string(xml.replace('<bsdf type="phong"', '<bsdf version="3.0.0" type="phong"'))
    params = mi.traverse(bsdf)
    print(params)
    np.testing.assert_allclose(np.asarray(params["diffuse_reflectance.value"]).ravel(),
                               [0.6, 0.1, 0.1], rtol=1e-6)
    assert float(np.asarray(params["exponent.value"]).ravel()[0]) == pytest.approx(50.0)
