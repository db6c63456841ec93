r"""Image metrics: how far a test image is from a reference image, as one number.

Every metric takes the **reference first and the test second**, both as numpy arrays of the same
shape, H×W (one channel) or H×W×C; options are keyword-only.  A boolean H×W ``mask`` (``True`` =
measure this pixel) restricts every metric to the selected pixels; averages run over the selected
pixels *and* all their channels.  Values are linear radiance (W·m⁻²·sr⁻¹) or whatever the layer
holds; nothing is tone mapped except inside FLIP.

====================  ==============================================================  ======
name                  formula (r reference, t test, Δ = t − r, mean over mask × C)    better
====================  ==============================================================  ======
``mae``               mean |Δ|                                                        lower
``rmse``              sqrt(mean Δ²)                                                   lower
``relmse``            mean Δ² / (r² + ε), ε = 1e-2                                    lower
``smape``             mean |Δ| / (|t| + |r| + ε), ε = 1e-2, range [0, 1)              lower
``psnr``              10 log10(peak² / mean Δ²), peak = max r over the mask           higher
``max_abs``           max |Δ|                                                         lower
``p99_abs``           99th percentile of |Δ| (linear interpolation)                   lower
``percentile_abs``    q-th percentile of |Δ| (option ``q``, 0–100)                    lower
``fail_fraction``     fraction of pixels with a channel where |Δ| > abs_tol           lower
                      and |Δ|/|r| > rel_tol (idiff-style)
``flip``              mean HDR-FLIP (``flip_evaluator``), pinned exposures            lower
====================  ==============================================================  ======

Each metric is a function returning a ``float`` (:func:`mae`, :func:`psnr`, ...).  The same
metrics sit in a registry behind one validating dispatcher, :func:`compute`, which returns a
:class:`MetricResult` that also records the parameters actually used (ε, the PSNR peak, the FLIP
exposures) and, for FLIP, the per-pixel error map::

    >>> compute("psnr", ref, test, mask=covered).parameters
    {'peak': 3.25, 'peak_rule': 'max of reference over mask'}

Conventions shared by all metrics:

* shapes must match exactly (:class:`ValueError` naming both shapes); the mask must be a boolean
  H×W array;
* a mask that selects no pixel raises :class:`ValueError` (an average over nothing is not a
  number a threshold should ever see);
* NaN or infinite values among the measured pixels raise :class:`ValueError` with their count
  (a NaN metric compares ``False`` against every limit and would pass a gate silently);
* arithmetic is in float64 whatever the input precision.
"""
from __future__ import annotations

import inspect
import math
import numbers
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from localshade.measure.flip_exposures import (FLIP_TONEMAPPERS, _check_tonemapper, flip_exposures,  # noqa: F401
                                               flip_num_exposures)

__all__ = [
    "METRICS", "MetricResult", "MetricSpec", "compute", "compute_many", "spec",
    "mae", "rmse", "relmse", "smape", "psnr", "max_abs", "p99_abs", "percentile_abs", "flip",
    "fail_fraction", "flip_exposures", "flip_num_exposures", "prepare",
    "RELMSE_EPS", "SMAPE_EPS", "FLIP_PPD", "FLIP_TONEMAPPERS",
]

#: ε of relMSE (Rousselle et al. 2011), in the squared units of the image.
RELMSE_EPS = 1e-2
#: ε of SMAPE (Vogels et al. 2018), in the units of the image.
SMAPE_EPS = 1e-2
#: FLIP's default observer: a 0.7 m wide 3840-pixel monitor seen from 0.7 m (pixels per degree).
FLIP_PPD = 0.7 * 3840 / 0.7 * math.pi / 180
#: Rec. 709 luminance weights (what FLIP uses to pick exposures).


# ---- results and registry ----------------------------------------------------------------------

@dataclass(frozen=True)
class MetricResult:
    """One metric value with the parameters that produced it.

    Attributes
    ----------
    name : str
        Registry name of the metric (``"relmse"``).
    value : float
        The metric value.
    parameters : dict
        Every parameter the value depends on, resolved (e.g. ``{"eps": 0.01}``,
        ``{"peak": 3.2, "peak_rule": ...}``, FLIP's exposures), JSON-serialisable.
    pixels : int
        Number of pixels measured (selected by the mask).
    error_map : numpy.ndarray or None
        Per-pixel H×W float32 error where the metric has one (FLIP), else ``None``.
    """

    name: str
    value: float
    parameters: dict = field(default_factory=dict)
    pixels: int = 0
    error_map: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __float__(self) -> float:
        return float(self.value)

    def to_dict(self) -> dict:
        """``{"name", "value", "parameters", "pixels"}`` (the error map is left out)."""
        return {"name": self.name, "value": self.value, "parameters": dict(self.parameters),
                "pixels": self.pixels}


@dataclass(frozen=True)
class MetricSpec:
    """A registry entry: how to compute a metric and how to read it."""

    name: str
    func: Callable[..., MetricResult]
    options: Mapping[str, object]   # keyword -> default (``_REQUIRED`` when it has none)
    formula: str                    # one-line plain-text formula (for tables and --help)
    better: str                     # "lower" or "higher"
    unit: str                       # unit of the value ("image units", "dB", "fraction", ...)

    def required(self) -> list[str]:
        return [k for k, v in self.options.items() if v is _REQUIRED]


class _Required:
    def __repr__(self):
        return "<required>"


_REQUIRED = _Required()
_REGISTRY: dict[str, MetricSpec] = {}


def _register(name: str, *, formula: str, better: str = "lower", unit: str = "image units"):
    def deco(func):
        opts = {}
        for p in inspect.signature(func).parameters.values():
            if p.kind is inspect.Parameter.KEYWORD_ONLY:
                opts[p.name] = _REQUIRED if p.default is inspect.Parameter.empty else p.default
        _REGISTRY[name] = MetricSpec(name, func, opts, formula, better, unit)
        return func
    return deco


def spec(name: str) -> MetricSpec:
    """The registry entry of metric ``name`` (:class:`ValueError` listing valid names if unknown)."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown metric {name!r}; valid metrics are: {', '.join(_REGISTRY)}") from None


def compute(name: str, reference, test, *, mask=None, **opts) -> MetricResult:
    """Compute metric ``name`` between ``reference`` and ``test``: the one validating dispatcher.

    Parameters
    ----------
    name : str
        One of :data:`METRICS` (``mae, rmse, relmse, smape, psnr, max_abs, p99_abs,
        percentile_abs, flip, fail_fraction``).
    reference, test : array_like
        H×W or H×W×C images of the same shape (FLIP needs C = 3).
    mask : array_like of bool, optional
        H×W; ``True`` selects the pixels to measure.  Default: all pixels.
    **opts
        The metric's keyword options (e.g. ``eps`` for relMSE, ``peak`` for PSNR); see the
        metric's own function.

    Returns
    -------
    MetricResult
        The value and the parameters actually used.

    Raises
    ------
    ValueError
        Unknown metric (the message lists the valid names), unknown or missing option (lists the
        accepted ones), mismatched shapes, a bad or empty mask, non-finite values.
    """
    s = _validated(name, opts)
    r, t, m = prepare(reference, test, mask)
    return s.func(r, t, m, **opts)


def compute_many(requests, reference, test, *, mask=None) -> dict[str, MetricResult]:
    """Several metrics on the same pair, validating and converting the inputs once.

    ``requests`` is an iterable of names or a mapping name → options dict, e.g.
    ``{"mae": {}, "relmse": {"eps": 0.05}}``.  Returns name → :class:`MetricResult` in the
    order asked; raises like :func:`compute` (every request is checked before any is computed).
    """
    reqs = dict(requests) if isinstance(requests, Mapping) else {n: {} for n in requests}
    specs = {n: _validated(n, dict(o or {})) for n, o in reqs.items()}
    r, t, m = prepare(reference, test, mask)
    return {n: specs[n].func(r, t, m, **dict(reqs[n] or {})) for n in reqs}


def _validated(name: str, opts: Mapping) -> MetricSpec:
    s = spec(name)
    unknown = sorted(set(opts) - set(s.options))
    if unknown:
        accepted = ", ".join(s.options) or "none"
        raise ValueError(f"metric {name!r} has no option(s) {', '.join(unknown)} (accepted: {accepted})")
    missing = [k for k in s.required() if k not in opts]
    if missing:
        raise ValueError(f"metric {name!r} needs option(s) {', '.join(missing)}")
    return s


# ---- input checks ------------------------------------------------------------------------------

def prepare(reference, test, mask=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate inputs; return float64 H×W×C reference and test and a boolean H×W mask.

    Raises :class:`ValueError` for mismatched shapes (naming both), a mask of the wrong shape or
    type, a mask selecting no pixel, and NaN/inf values among the selected pixels.
    """
    r = np.asarray(reference, dtype=np.float64)
    t = np.asarray(test, dtype=np.float64)
    if r.shape != t.shape:
        raise ValueError(f"reference and test differ in shape: reference {r.shape}, test {t.shape}")
    if r.ndim == 2:
        r, t = r[..., None], t[..., None]
    if r.ndim != 3 or r.shape[0] == 0 or r.shape[1] == 0 or r.shape[2] == 0:
        raise ValueError(f"images must be H×W or H×W×C and not empty, got shape {np.shape(reference)}")
    if mask is None:
        m = np.ones(r.shape[:2], dtype=bool)
    else:
        m = np.asarray(mask)
        if m.dtype != bool:
            raise ValueError(f"mask must be a boolean array (True = measure), got dtype {m.dtype}; "
                             "convert explicitly, e.g. mask > 0.5")
        if m.shape != r.shape[:2]:
            raise ValueError(f"mask shape {m.shape} does not match the image size {r.shape[:2]} (H×W)")
    if not m.any():
        raise ValueError("mask selects no pixels: nothing to measure")
    for label, x in (("reference", r), ("test", t)):
        bad = int(np.count_nonzero(~np.isfinite(_sel(x, m))))
        if bad:
            raise ValueError(f"{label} has {bad} non-finite value(s) (NaN or inf) among the measured pixels")
    return r, t, m


def _sel(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    """The selected pixels of an H×W×C array as N×C (a view when every pixel is selected)."""
    return x.reshape(-1, x.shape[-1]) if m.all() else x[m]


def _result(name, value, m, **parameters) -> MetricResult:
    return MetricResult(name, float(value), parameters, int(np.count_nonzero(m)))


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) and math.isfinite(v)


def _check_eps(eps, name):
    if not (_is_number(eps) and eps > 0):
        raise ValueError(f"{name}: eps must be a finite number > 0, got {eps!r}")
    return float(eps)


# ---- the metrics (registry entries) -----------------------------------------------------------

@_register("mae", formula="mean |t−r|")
def _mae(r, t, m):
    return _result("mae", np.mean(np.abs(_sel(t, m) - _sel(r, m))), m)


@_register("rmse", formula="sqrt(mean (t−r)²)")
def _rmse(r, t, m):
    return _result("rmse", np.sqrt(np.mean((_sel(t, m) - _sel(r, m)) ** 2)), m)


@_register("relmse", formula="mean (t−r)²/(r²+ε)")
def _relmse(r, t, m, *, eps=RELMSE_EPS):
    eps = _check_eps(eps, "relmse")
    rm = _sel(r, m)
    return _result("relmse", np.mean((_sel(t, m) - rm) ** 2 / (rm ** 2 + eps)), m, eps=eps)


@_register("smape", formula="mean |t−r|/(|t|+|r|+ε)", unit="fraction in [0, 1)")
def _smape(r, t, m, *, eps=SMAPE_EPS):
    eps = _check_eps(eps, "smape")
    rm, tm = _sel(r, m), _sel(t, m)
    return _result("smape", np.mean(np.abs(tm - rm) / (np.abs(tm) + np.abs(rm) + eps)), m, eps=eps)


@_register("psnr", formula="10·log10(peak²/MSE)", better="higher", unit="dB")
def _psnr(r, t, m, *, peak=None):
    if peak is None:
        peak = float(np.max(_sel(r, m)))
        rule = "max of reference over mask"
        if not peak > 0:
            raise ValueError(f"psnr: the reference's maximum over the mask is {peak:g}, which cannot be "
                             "a peak; pass peak= explicitly")
    else:
        if not (_is_number(peak) and peak > 0):
            raise ValueError(f"psnr: peak must be a finite number > 0, got {peak!r}")
        peak, rule = float(peak), "given"
    mse = float(np.mean((_sel(t, m) - _sel(r, m)) ** 2))
    value = math.inf if mse == 0 else 10.0 * math.log10(peak * peak / mse)
    return _result("psnr", value, m, peak=peak, peak_rule=rule)


@_register("max_abs", formula="max |t−r|")
def _max_abs(r, t, m):
    return _result("max_abs", np.max(np.abs(_sel(t, m) - _sel(r, m))), m)


@_register("percentile_abs", formula="q-th percentile of |t−r|")
def _percentile_abs(r, t, m, *, q):
    if not (_is_number(q) and 0 <= q <= 100):
        raise ValueError(f"percentile_abs: q must be a number in [0, 100], got {q!r}")
    value = np.percentile(np.abs(_sel(t, m) - _sel(r, m)), float(q), method="linear")
    return _result("percentile_abs", value, m, q=float(q), interpolation="linear")


@_register("p99_abs", formula="99th percentile of |t−r|")
def _p99_abs(r, t, m):
    res = _percentile_abs(r, t, m, q=99.0)
    return MetricResult("p99_abs", res.value, res.parameters, res.pixels)


@_register("fail_fraction", formula="fraction of pixels with |Δ|>abs_tol and |Δ|/|r|>rel_tol", unit="fraction")
def _fail_fraction(r, t, m, *, abs_tol, rel_tol):
    for k, v in (("abs_tol", abs_tol), ("rel_tol", rel_tol)):
        if not (_is_number(v) and v >= 0):
            raise ValueError(f"fail_fraction: {k} must be a finite number >= 0, got {v!r}")
    rm, tm = _sel(r, m), _sel(t, m)
    d = np.abs(tm - rm)
    # |Δ|/|r| > rel_tol written without a division: where r = 0 any Δ > 0 is relatively infinite.
    fails = (d > abs_tol) & (d > rel_tol * np.abs(rm))
    return _result("fail_fraction", np.mean(np.any(fails, axis=-1)), m,
                   abs_tol=float(abs_tol), rel_tol=float(rel_tol))


# ---- FLIP ---------------------------------------------------------------------------------------

@_register("flip", formula="mean HDR-FLIP error")
def _flip(r, t, m, *, exposures=None, num_exposures=None, ppd=FLIP_PPD, tonemapper="aces"):
    import flip_evaluator

    if r.shape[-1] != 3:
        raise ValueError(f"flip: images must be H×W×3 (linear RGB), got {r.shape[-1]} channel(s)")
    tm = _check_tonemapper(tonemapper)
    if not (_is_number(ppd) and ppd > 0):
        raise ValueError(f"flip: ppd must be a finite number > 0, got {ppd!r}")
    if exposures is None:
        start, stop = flip_exposures(r, mask=m, tonemapper=tm)
        rule = "FLIP's rule on the reference over the mask (max and median luminance)"
    else:
        try:
            start, stop = (float(v) for v in exposures)
        except (TypeError, ValueError):
            raise ValueError(f"flip: exposures must be a pair (start, stop), got {exposures!r}") from None
        if not (math.isfinite(start) and math.isfinite(stop) and start <= stop):
            raise ValueError(f"flip: exposures must be finite with start <= stop, got ({start}, {stop})")
        rule = "given"
    n = flip_num_exposures(start, stop) if num_exposures is None else int(num_exposures)
    if n < 2:  # flip_evaluator returns 0 for a single exposure
        raise ValueError(f"flip: num_exposures must be >= 2, got {num_exposures!r}")
    # Excluded pixels get the reference in both images (no error there to spread through FLIP's
    # spatial filters); non-finite values there become 0; FLIP needs non-negative HDR input.
    mm = m[..., None]
    ref = np.where(mm, r, np.where(np.isfinite(r), r, 0.0))
    tst = np.where(mm, t, ref)
    ref = np.ascontiguousarray(np.clip(ref, 0.0, None), dtype=np.float32)
    tst = np.ascontiguousarray(np.clip(tst, 0.0, None), dtype=np.float32)
    params = {"startExposure": start, "stopExposure": stop, "numExposures": n,
              "ppd": float(ppd), "tonemapper": tm}
    fmap, _, used = flip_evaluator.evaluate(ref, tst, "HDR", applyMagma=False,
                                            computeMeanError=False, parameters=params)
    fmap = np.ascontiguousarray(np.asarray(fmap, dtype=np.float32).reshape(r.shape[:2]))
    value = float(np.mean(fmap[m], dtype=np.float64))
    return MetricResult("flip", value, {
        "start_exposure": float(used.get("startExposure", start)),
        "stop_exposure": float(used.get("stopExposure", stop)),
        "num_exposures": int(used.get("numExposures", n)),
        "ppd": float(used.get("ppd", ppd)),
        "tonemapper": str(used.get("tonemapper", tm)),
        "exposure_rule": rule,
    }, int(np.count_nonzero(m)), fmap)


#: Names the dispatcher accepts, in table order.
METRICS = tuple(_REGISTRY)


# ---- public functions ----------------------------------------------------------------------------

def mae(reference, test, *, mask=None) -> float:
    r"""Mean absolute error.

    Parameters
    ----------
    reference, test : array_like
        H×W or H×W×C images of the same shape.
    mask : array_like of bool, optional
        H×W, ``True`` = measure.

    Returns
    -------
    float
        In the units of the images; 0 for identical images.

    Notes
    -----
    Over the N selected pixels and C channels:

    .. math:: \mathrm{MAE} = \frac{1}{NC} \sum_{p,c} |t_{pc} - r_{pc}|

    Symmetric in r and t; scales linearly with the images (MAE(kr, kt) = |k|·MAE(r, t)).
    """
    return compute("mae", reference, test, mask=mask).value


def rmse(reference, test, *, mask=None) -> float:
    r"""Root-mean-square error.

    Notes
    -----
    In the units of the images, symmetric, linear in scale:

    .. math:: \mathrm{RMSE} = \sqrt{\frac{1}{NC} \sum_{p,c} (t_{pc} - r_{pc})^2}
    """
    return compute("rmse", reference, test, mask=mask).value


def relmse(reference, test, *, mask=None, eps: float = RELMSE_EPS) -> float:
    r"""Relative mean squared error (Rousselle et al. 2011).

    Parameters
    ----------
    eps : float, default 1e-2
        Regulariser in the *squared* units of the image (radiance²); must be > 0.  It keeps
        near-black reference values from dominating.

    Notes
    -----
    Per channel, averaged over the selected pixels and all channels:

    .. math:: \mathrm{relMSE} = \frac{1}{NC} \sum_{p,c} \frac{(t_{pc} - r_{pc})^2}{r_{pc}^2 + \varepsilon}

    Unitless; not symmetric (the reference normalises).  Scale-invariant as ε → 0:
    relMSE(kr, kt; k²ε) = relMSE(r, t; ε).  Rousselle, Knaus and Zwicker, "Adaptive sampling and
    reconstruction using greedy error minimization", SIGGRAPH Asia 2011.
    """
    return compute("relmse", reference, test, mask=mask, eps=eps).value


def smape(reference, test, *, mask=None, eps: float = SMAPE_EPS) -> float:
    r"""Symmetric mean absolute percentage error (as in Vogels et al. 2018), range [0, 1).

    Parameters
    ----------
    eps : float, default 1e-2
        Regulariser in image units; must be > 0.

    Notes
    -----
    Per channel, averaged over the selected pixels and all channels:

    .. math:: \mathrm{SMAPE} = \frac{1}{NC} \sum_{p,c} \frac{|t_{pc} - r_{pc}|}{|t_{pc}| + |r_{pc}| + \varepsilon}

    Without the factor 2 of some definitions, so values lie in [0, 1) (1 is approached when one
    image is 0 where the other is large).  Symmetric in r and t.  Vogels et al., "Denoising with
    kernel prediction and asymmetric loss functions", SIGGRAPH 2018.
    """
    return compute("smape", reference, test, mask=mask, eps=eps).value


def psnr(reference, test, *, mask=None, peak: float | None = None) -> float:
    r"""Peak signal-to-noise ratio in decibels, with an explicit peak.

    Parameters
    ----------
    peak : float, optional
        The signal peak, in image units, > 0.  Default: the maximum of the reference over the
        mask (HDR images have no natural peak; :func:`compute` records the one used).

    Returns
    -------
    float
        dB; ``inf`` for identical images.  Higher is better.

    Notes
    -----
    .. math:: \mathrm{PSNR} = 10 \log_{10} \frac{\mathrm{peak}^2}{\mathrm{MSE}}, \qquad
              \mathrm{MSE} = \frac{1}{NC} \sum_{p,c} (t_{pc} - r_{pc})^2

    Raises :class:`ValueError` when no peak is given and the reference is ≤ 0 everywhere.
    """
    return compute("psnr", reference, test, mask=mask, peak=peak).value


def max_abs(reference, test, *, mask=None) -> float:
    r"""Largest absolute error over the selected pixels and channels.

    Notes
    -----
    .. math:: \max_{p,c} |t_{pc} - r_{pc}|

    In image units; symmetric.
    """
    return compute("max_abs", reference, test, mask=mask).value


def percentile_abs(reference, test, *, q: float, mask=None) -> float:
    r"""The q-th percentile (0–100) of the absolute errors over selected pixels × channels.

    Notes
    -----
    The N·C values :math:`|t_{pc} - r_{pc}|` are sorted and the percentile interpolated linearly
    between neighbouring ranks (``numpy.percentile(..., method="linear")``).  In image units.
    """
    return compute("percentile_abs", reference, test, mask=mask, q=q).value


def p99_abs(reference, test, *, mask=None) -> float:
    r"""The 99th percentile of the absolute errors over selected pixels × channels.

    Notes
    -----
    :func:`percentile_abs` with q = 99: less sensitive than :func:`max_abs` to a few fireflies.

    .. math:: P_{99}\{ |t_{pc} - r_{pc}| \}
    """
    return compute("p99_abs", reference, test, mask=mask).value


def fail_fraction(reference, test, *, abs_tol: float, rel_tol: float, mask=None) -> float:
    r"""Fraction of pixels that fail an idiff-style test (OpenImageIO ``idiff -fail/-failrelative``).

    Parameters
    ----------
    abs_tol : float
        Absolute tolerance in image units, ≥ 0.
    rel_tol : float
        Relative tolerance (unitless, 0.01 = 1 %), ≥ 0.

    Returns
    -------
    float
        In [0, 1]: failing pixels / selected pixels.

    Notes
    -----
    A pixel fails when *any* channel c has both

    .. math:: |t_{pc} - r_{pc}| > \mathrm{abs\_tol} \quad\text{and}\quad
              \frac{|t_{pc} - r_{pc}|}{|r_{pc}|} > \mathrm{rel\_tol}

    (where :math:`r_{pc} = 0`, any non-zero difference counts as relatively infinite).
    """
    return compute("fail_fraction", reference, test, mask=mask, abs_tol=abs_tol, rel_tol=rel_tol).value


def flip(reference, test, *, mask=None, exposures: tuple[float, float] | None = None,
         num_exposures: int | None = None, ppd: float = FLIP_PPD, tonemapper: str = "aces") -> float:
    r"""Mean HDR-FLIP error (NVIDIA ``flip_evaluator``), with pinned exposures.

    Parameters
    ----------
    reference, test : array_like
        H×W×3 linear RGB (Rec. 709 primaries) radiance.  Negative values are clipped to 0.
    mask : array_like of bool, optional
        H×W.  FLIP is computed on the whole image (it filters spatially) and averaged over the
        selected pixels; excluded pixels are first given the reference value in the test image,
        so that their differences do not spread into selected neighbours.
    exposures : (float, float), optional
        Start and stop exposure in stops.  Default: :func:`flip_exposures` on the reference over
        the mask.  Either way they are passed to FLIP explicitly and recorded by :func:`compute`.
    num_exposures : int, optional
        Default ``max(2, ceil(stop − start))`` (FLIP's rule).
    ppd : float, default 67.02
        Observer's pixels per degree (FLIP's default: 0.7 m wide 4K display at 0.7 m).
    tonemapper : {"aces", "hable", "reinhard"}

    Returns
    -------
    float
        In [0, 1]; 0 for identical images.  ``compute("flip", ...)`` also returns the per-pixel
        error map (``error_map``, H×W float32).

    Notes
    -----
    HDR-FLIP (Andersson et al., Eurographics 2021) tone maps both images at exposures
    :math:`c_i = c_\mathrm{start} + i\,(c_\mathrm{stop} - c_\mathrm{start})/(n-1)`, computes
    LDR-FLIP :math:`F_i` for each, and keeps the per-pixel maximum:

    .. math:: \mathrm{FLIP}_p = \max_i F_i(p), \qquad \overline{\mathrm{FLIP}} = \frac{1}{N} \sum_p \mathrm{FLIP}_p

    Computed by ``flip_evaluator.evaluate(ref, test, "HDR", applyMagma=False,
    computeMeanError=False, parameters={startExposure, stopExposure, numExposures, ppd,
    tonemapper})``; inputs are validated here first because the package prints and exits the
    process on bad input.
    """
    return compute("flip", reference, test, mask=mask, exposures=exposures,
                   num_exposures=num_exposures, ppd=ppd, tonemapper=tonemapper).value
