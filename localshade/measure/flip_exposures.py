"""HDR-FLIP's exposure range (Andersson et al. 2021, "Visualizing Errors in Rendered High Dynamic
Range Images", Eurographics 2021 short papers): the start and stop exposures of the exposure sweep
from the reference's luminance, and the number of exposures.  Re-exported by
:mod:`localshade.measure.metrics`."""
from __future__ import annotations

import math

import numpy as np

FLIP_TONEMAPPERS = ("aces", "hable", "reinhard")

#: Rec.709 luminance weights
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def _sel(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    return x[m]


def _tonemapper_x(tonemapper: str, t: float = 0.85) -> float:
    """Linear input x whose tone-mapped value is ``t`` (FLIP's exposure rule, Andersson et al. 2021).

    The tone mappers are rational polynomials (k0 x² + k1 x + k2)/(k3 x² + k4 x + k5).
    """
    if tonemapper == "reinhard":
        return t / (1.0 - t)
    if tonemapper == "hable":
        a, b, c, d, e, f, white = 0.15, 0.50, 0.10, 0.20, 0.02, 0.30, 11.2
        k0, k1, k2, k3, k4, k5 = a * f - a * e, c * b * f - b * e, 0.0, a * f, b * f, d * f * f
        scale = (k3 * white ** 2 + k4 * white + k5) / (k0 * white ** 2 + k1 * white + k2)
        k0, k1, k2, k3, k4 = 4 * k0 * scale, 2 * k1 * scale, k2 * scale, 4 * k3, 2 * k4
    else:  # aces (Narkowicz's fit, with FLIP's 0.6 pre-exposure folded in)
        k0, k1, k2, k3, k4, k5 = 0.6 * 0.6 * 2.51, 0.6 * 0.03, 0.0, 0.6 * 0.6 * 2.43, 0.6 * 0.59, 0.14
    c0 = (k1 - k4 * t) / (k0 - k3 * t)
    c1 = (k2 - k5 * t) / (k0 - k3 * t)
    return -0.5 * c0 + math.sqrt((0.5 * c0) ** 2 - c1)


def _check_tonemapper(tonemapper) -> str:
    tm = str(tonemapper).lower()
    if tm not in FLIP_TONEMAPPERS:
        raise ValueError(f"flip: unknown tonemapper {tonemapper!r} (choose from {', '.join(FLIP_TONEMAPPERS)})")
    return tm


def flip_exposures(reference, *, mask=None, tonemapper: str = "aces") -> tuple[float, float]:
    r"""Start and stop exposures for HDR-FLIP, chosen from the reference alone.

    Parameters
    ----------
    reference : array_like
        H×W×3 linear RGB reference.
    mask : array_like of bool, optional
        H×W; only these pixels' luminances enter the rule.
    tonemapper : {"aces", "hable", "reinhard"}

    Returns
    -------
    (start, stop) : tuple of float
        Exposures in stops (log2 scale factors), ``start <= stop``.

    Notes
    -----
    FLIP's own automatic rule (Andersson et al., "Visualizing Errors in Rendered High Dynamic
    Range Images", Eurographics 2021): with :math:`Y` the Rec. 709 luminance of the reference and
    :math:`x_{0.85}` the input the tone mapper maps to 0.85,

    .. math::

        c_\mathrm{start} = \log_2 \frac{x_{0.85}}{\max Y}, \qquad
        c_\mathrm{stop} = \log_2 \frac{x_{0.85}}{\operatorname{median} Y}

    where the median is the upper middle element (``sorted(Y)[n // 2]``, as FLIP's C++ code).
    Without a mask and with a positive median this reproduces ``flip_evaluator``'s own choice
    exactly.  localshade departs from it in two cases only: a zero median (mostly black images)
    uses the median of the *positive* luminances instead of FLIP's clamp to ~1e-7 (which gives
    some 23 stops of exposures), and an all-black reference gives ``(0, 0)``.
    """
    tm = _check_tonemapper(tonemapper)
    r = np.asarray(reference, dtype=np.float64)
    if r.ndim != 3 or r.shape[-1] != 3:
        raise ValueError(f"flip: reference must be H×W×3, got shape {r.shape}")
    m = np.ones(r.shape[:2], bool) if mask is None else np.asarray(mask, bool)
    y = np.clip(_sel(r, m), 0.0, None) @ _LUMA
    y = y[np.isfinite(y)]
    if y.size == 0 or not y.max() > 0:
        return 0.0, 0.0
    x = _tonemapper_x(tm)

    def upper_median(v):
        return float(np.partition(v, v.size // 2)[v.size // 2])

    y_lo = upper_median(y)
    if not y_lo > 0:
        y_lo = upper_median(y[y > 0])
    return float(np.log2(x / y.max())), float(np.log2(x / y_lo))


def flip_num_exposures(start: float, stop: float) -> int:
    """FLIP's number of exposures for a range: ``max(2, ceil(stop − start))``."""
    return max(2, int(math.ceil(stop - start)))
