"""Image metrics: hand-computed values, identities, symmetry, scaling, masks and input checks."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from localshade.measure import metrics as M

# r = [[1, 2], [3, 4]], t differs only in the last pixel by +2.
R = np.array([[1.0, 2.0], [3.0, 4.0]])
T = np.array([[1.0, 2.0], [3.0, 6.0]])


# ---- hand-computed values -------------------------------------------------------------------------

def test_mae_by_hand():
    assert M.mae(R, T) == pytest.approx(2.0 / 4)


def test_rmse_by_hand():
    assert M.rmse(R, T) == pytest.approx(math.sqrt(4.0 / 4))


def test_relmse_by_hand_and_eps_recorded():
    assert M.relmse(R, T) == pytest.approx((4.0 / (16.0 + 0.01)) / 4)
    assert M.relmse(R, T, eps=1.0) == pytest.approx((4.0 / 17.0) / 4)
    assert M.compute("relmse", R, T).parameters == {"eps": 0.01}


def test_smape_by_hand():
    assert M.smape(R, T) == pytest.approx((2.0 / (6.0 + 4.0 + 0.01)) / 4)
    assert M.compute("smape", R, T, eps=0.5).parameters["eps"] == 0.5


def test_smape_range_is_below_one():
    r = np.array([[0.0, 1000.0]])
    t = np.array([[1000.0, 0.0]])
    v = M.smape(r, t)
    assert 0.99 < v < 1.0


def test_psnr_by_hand_default_peak_recorded():
    res = M.compute("psnr", R, T)
    # MSE = 1, peak = max(reference) = 4 -> 10 log10(16)
    assert res.value == pytest.approx(10 * math.log10(16.0))
    assert res.parameters["peak"] == 4.0
    assert "max of reference" in res.parameters["peak_rule"]


def test_psnr_explicit_peak():
    res = M.compute("psnr", R, T, peak=10.0)
    assert res.value == pytest.approx(20.0)
    assert res.parameters == {"peak": 10.0, "peak_rule": "given"}


def test_psnr_peak_over_mask_only():
    mask = np.array([[True, True], [True, False]])
    # masked: identical pixels -> inf whatever the peak, so use a different test image
    t = R + 1.0
    res = M.compute("psnr", R, t, mask=mask)
    assert res.parameters["peak"] == 3.0
    assert res.value == pytest.approx(10 * math.log10(9.0))


def test_psnr_without_peak_on_black_reference_raises():
    with pytest.raises(ValueError, match="peak"):
        M.psnr(np.zeros((2, 2)), np.ones((2, 2)))


def test_max_abs_by_hand():
    assert M.max_abs(R, T) == 2.0


def test_p99_abs_by_hand():
    # |Δ| sorted = [0, 0, 0, 2]; linear percentile at rank 0.99·3 = 2.97 -> 0.97·2
    assert M.p99_abs(R, T) == pytest.approx(1.94)
    assert M.percentile_abs(R, T, q=50) == 0.0
    assert M.percentile_abs(R, T, q=100) == 2.0


def test_p99_over_pixels_and_channels():
    rng = np.random.default_rng(3)
    r, t = rng.random((5, 7, 3)), rng.random((5, 7, 3))
    assert M.p99_abs(r, t) == pytest.approx(np.percentile(np.abs(t - r), 99))


def test_fail_fraction_by_hand():
    # pixel (1,1): |Δ| = 2 > 0.1 and 2/4 = 0.5 > 0.1 -> fails; others identical
    assert M.fail_fraction(R, T, abs_tol=0.1, rel_tol=0.1) == 0.25
    assert M.fail_fraction(R, T, abs_tol=0.1, rel_tol=0.6) == 0.0   # relative 0.5 is not > 0.6
    assert M.fail_fraction(R, T, abs_tol=2.5, rel_tol=0.0) == 0.0   # absolute 2 is not > 2.5


def test_fail_fraction_any_channel_counts_a_pixel_once():
    r = np.ones((2, 2, 3))
    t = r.copy()
    t[0, 0, :] += 1.0        # all three channels of one pixel
    t[1, 1, 2] += 1.0        # one channel of another
    assert M.fail_fraction(r, t, abs_tol=0.5, rel_tol=0.5) == 0.5


def test_fail_fraction_zero_reference_is_relatively_infinite():
    r = np.zeros((1, 2))
    t = np.array([[0.2, 0.0]])
    assert M.fail_fraction(r, t, abs_tol=0.1, rel_tol=1e6) == 0.5


def test_fail_fraction_requires_tolerances():
    with pytest.raises(ValueError, match="abs_tol, rel_tol"):
        M.compute("fail_fraction", R, T)


# ---- properties (hypothesis) -------------------------------------------------------------------------

_vals = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False, width=32)
_pos = st.floats(min_value=0.125, max_value=10.0, allow_nan=False, width=32)
_shape = st.tuples(st.integers(1, 6), st.integers(1, 6), st.sampled_from([1, 3]))


@st.composite
def _pair(draw, elements=_vals):
    shape = draw(_shape)
    return (draw(arrays(np.float64, shape, elements=elements)),
            draw(arrays(np.float64, shape, elements=elements)))


@given(_pair())
def test_identical_images_give_zero_and_infinite_psnr(pair):
    x, _ = pair
    for name in ("mae", "rmse", "relmse", "smape", "max_abs", "p99_abs"):
        assert M.compute(name, x, x).value == 0.0, name
    assert M.psnr(x, x, peak=1.0) == math.inf


@given(_pair())
def test_symmetric_metrics(pair):
    a, b = pair
    for name in ("mae", "rmse", "max_abs", "smape"):
        assert M.compute(name, a, b).value == pytest.approx(M.compute(name, b, a).value, rel=1e-12, abs=1e-300), name


@given(_pair(), st.floats(min_value=1e-3, max_value=1e3))
def test_mae_rmse_max_scale_linearly(pair, k):
    a, b = pair
    for name in ("mae", "rmse", "max_abs", "p99_abs"):
        assert M.compute(name, k * a, k * b).value == pytest.approx(k * M.compute(name, a, b).value,
                                                                    rel=1e-9, abs=1e-12), name


@given(_pair(_pos), st.floats(min_value=0.05, max_value=20.0))
def test_relmse_scale_invariant_as_eps_vanishes(pair, k):
    a, b = pair
    eps = 1e-12
    assert M.relmse(k * a, k * b, eps=eps) == pytest.approx(M.relmse(a, b, eps=eps), rel=1e-6)
    # and exactly invariant when ε scales with k² (the regulariser is in squared units)
    assert M.relmse(k * a, k * b, eps=0.01 * k * k) == pytest.approx(M.relmse(a, b, eps=0.01), rel=1e-9)


@given(_pair(_pos), st.floats(min_value=0.05, max_value=20.0))
def test_psnr_scale_invariant_with_default_peak(pair, k):
    a, b = pair
    if np.array_equal(a, b):
        return
    assert M.psnr(k * a, k * b) == pytest.approx(M.psnr(a, b), rel=1e-9)


@settings(max_examples=50)
@given(_pair())
def test_rmse_bounds(pair):
    a, b = pair
    assert M.mae(a, b) <= M.rmse(a, b) * (1 + 1e-12) + 1e-300
    assert M.rmse(a, b) <= M.max_abs(a, b) * (1 + 1e-12) + 1e-300


# ---- masks -------------------------------------------------------------------------------------------

def test_mask_excludes_pixels():
    r = np.zeros((3, 3, 3))
    t = np.zeros((3, 3, 3))
    t[1, 1] = 100.0                       # a huge error in one pixel ...
    mask = np.ones((3, 3), bool)
    mask[1, 1] = False                    # ... that the mask leaves out
    for name in ("mae", "rmse", "smape", "max_abs", "p99_abs"):
        assert M.compute(name, r, t, mask=mask).value == 0.0, name
    assert M.compute("mae", r, t, mask=mask).pixels == 8


def test_mask_equals_metric_on_selected_pixels():
    rng = np.random.default_rng(0)
    r, t = rng.random((4, 5, 3)), rng.random((4, 5, 3))
    mask = rng.random((4, 5)) > 0.4
    assert M.mae(r, t, mask=mask) == pytest.approx(np.abs(t[mask] - r[mask]).mean())
    assert M.relmse(r, t, mask=mask) == pytest.approx(((t[mask] - r[mask]) ** 2 / (r[mask] ** 2 + 0.01)).mean())


def test_empty_mask_raises():
    with pytest.raises(ValueError, match="no pixels"):
        M.mae(R, T, mask=np.zeros((2, 2), bool))


def test_mask_must_be_boolean_and_h_by_w():
    with pytest.raises(ValueError, match="boolean"):
        M.mae(R, T, mask=np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"\(3, 2\)"):
        M.mae(R, T, mask=np.ones((3, 2), bool))


def test_non_finite_values_raise_unless_masked_out():
    t = T.copy()
    t[0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        M.mae(R, t)
    mask = np.ones((2, 2), bool)
    mask[0, 0] = False
    assert M.mae(R, t, mask=mask) == pytest.approx(2.0 / 3)


# ---- input checks and dispatcher -----------------------------------------------------------------

def test_shape_mismatch_names_both_shapes():
    with pytest.raises(ValueError) as exc:
        M.rmse(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)))
    assert "(4, 4, 3)" in str(exc.value) and "(4, 5, 3)" in str(exc.value)


def test_unknown_metric_lists_valid_names():
    with pytest.raises(ValueError) as exc:
        M.compute("ssim", R, T)
    for name in ("mae", "rmse", "relmse", "smape", "psnr", "max_abs", "p99_abs", "flip", "fail_fraction"):
        assert name in str(exc.value)


def test_unknown_option_lists_accepted():
    with pytest.raises(ValueError, match=r"accepted: eps"):
        M.compute("relmse", R, T, peak=1.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_eps_must_be_positive(bad):
    with pytest.raises(ValueError, match="eps"):
        M.relmse(R, T, eps=bad)


def test_registry_covers_the_documented_metrics():
    assert set(M.METRICS) >= {"mae", "rmse", "relmse", "smape", "psnr", "max_abs", "p99_abs", "flip",
                              "fail_fraction"}
    assert M.spec("psnr").better == "higher"
    assert M.spec("rmse").better == "lower"


def test_result_to_dict_is_plain():
    d = M.compute("psnr", R, T).to_dict()
    assert d["name"] == "psnr" and d["pixels"] == 4 and d["parameters"]["peak"] == 4.0


# ---- FLIP -----------------------------------------------------------------------------------------

def _rgb(seed=0, shape=(16, 16)):
    return np.random.default_rng(seed).random(shape + (3,)) * 2.0


def test_flip_identical_is_zero():
    x = _rgb()
    res = M.compute("flip", x, x)
    assert res.value == 0.0
    assert res.error_map.shape == (16, 16) and res.error_map.dtype == np.float32
    assert not res.error_map.any()


def test_flip_different_is_positive_and_records_exposures():
    r = _rgb()
    t = r.copy()
    t[4:8, 4:8] += 1.0
    res = M.compute("flip", r, t)
    assert 0.0 < res.value < 1.0
    p = res.parameters
    assert p["start_exposure"] <= p["stop_exposure"]
    assert p["num_exposures"] >= 2 and p["tonemapper"] == "aces" and p["ppd"] > 0
    assert res.error_map[5, 5] > 0 and res.error_map[15, 15] == pytest.approx(0.0, abs=1e-3)
    assert M.flip(r, t) == pytest.approx(res.value)


def test_flip_default_exposures_are_flips_own_rule():
    import flip_evaluator

    r = _rgb(1)
    t = r * 1.1
    _, _, auto = flip_evaluator.evaluate(r.astype(np.float32), t.astype(np.float32), "HDR",
                                         applyMagma=False)
    start, stop = M.flip_exposures(r)
    assert start == pytest.approx(auto["startExposure"], abs=1e-5)
    assert stop == pytest.approx(auto["stopExposure"], abs=1e-5)
    assert M.flip_num_exposures(start, stop) == auto["numExposures"]


def test_flip_pinned_exposures_are_used():
    r = _rgb(2)
    t = r * 1.3
    res = M.compute("flip", r, t, exposures=(-2.0, 1.0))
    assert (res.parameters["start_exposure"], res.parameters["stop_exposure"]) == (-2.0, 1.0)
    assert res.parameters["num_exposures"] == 3
    assert res.parameters["exposure_rule"] == "given"


def test_flip_mask_keeps_excluded_error_from_spreading():
    r = _rgb(3, (24, 24))
    t = r.copy()
    t[10:14, 10:14] += 5.0
    mask = np.ones((24, 24), bool)
    mask[8:16, 8:16] = False
    res = M.compute("flip", r, t, mask=mask)
    assert res.value == 0.0


def test_flip_bad_inputs_raise_instead_of_exiting():
    r = _rgb()
    with pytest.raises(ValueError, match="start <= stop"):
        M.flip(r, r, exposures=(1.0, 0.0))
    with pytest.raises(ValueError, match="3"):
        M.flip(r[..., 0], r[..., 0])
    with pytest.raises(ValueError, match="tonemapper"):
        M.flip(r, r, tonemapper="filmic")
    with pytest.raises(ValueError, match="num_exposures"):
        M.flip(r, r, num_exposures=1)


def test_flip_black_reference_does_not_exit():
    r = np.zeros((8, 8, 3))
    t = np.ones((8, 8, 3))
    assert M.flip_exposures(r) == (0.0, 0.0)
    assert M.flip(r, t) > 0
