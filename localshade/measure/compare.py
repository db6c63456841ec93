r"""Reference-vs-test comparison of two frames: every metric, on every shared layer, on a mask.

:func:`compare_frames` takes the reference :class:`~localshade.io.frame.Frame` first and the test
frame second and returns a :class:`Comparison`, the third currency of the project (after the local
scene description and the frame)::

    cmp = compare_frames(read_exr("reference.exr"), read_exr("local.exr"), noise_floor=ref_seed2)
    cmp.metrics["relmse"]           # beauty
    cmp.layers["diffuse"]["rmse"]   # a layer
    cmp.to_json()

What is compared
----------------
* **beauty** — channels R, G, B (never A): all of :data:`METRIC_KEYS`, FLIP included.
* **layers** — by default every *radiance-like* layer both frames have: ``ambient``, ``diffuse``,
  ``specular``, ``albedo`` and ``light_*``; all metrics but FLIP (FLIP is a perceptual metric of
  a displayed image, which only the beauty is).  ``N``, ``P``, ``depth``, ``variance`` and any
  other layer are skipped by default — they are geometry or statistics, where relMSE, SMAPE and a
  PSNR peak mean little — but may be named in ``layers=`` explicitly.  A default layer only one
  frame has is recorded in :attr:`Comparison.skipped` with the reason; a layer named explicitly
  must exist in both frames.  A layer both frames have must have the same channels in both.

Which pixels are compared (the mask)
------------------------------------
A pixel is measured unless one of these excludes it (the reasons are counted separately in
:class:`MaskInfo`, and may overlap):

``coverage``
    reference *or* test ``A`` < 0.5 (``coverage=``; ``None`` turns it off): pixels mostly
    showing background measure the environment or film, not shading, and would dilute every
    average.  Frames without ``A`` count as fully covered.  Partly covered edge pixels
    (0.5 ≤ A < 1) are kept: both renderers filter them alike.
``unsupported``
    reference *or* test ``mask.Y`` > 0: some sample in the pixel hit a material the local model
    cannot represent (``mask.Y`` is the fraction of such samples, 1 = fully unsupported).  Any
    contamination excludes the pixel, since the local value there is not a prediction of the
    reference.
``user``
    the caller's boolean H×W ``mask`` is ``False`` (``True`` = measure).

With a noise-floor frame, its ``A`` and ``mask.Y`` enter the mask too, so that the comparison and
its noise floor measure exactly the same pixels.  A mask that excludes every pixel is an
:class:`~localshade.errors.InputError`.

Parameters are pinned and recorded
----------------------------------
relMSE ε and SMAPE ε (default 1e-2), the PSNR peak (default: the maximum of the *reference* layer
over the mask, per layer), the FLIP exposures (default: FLIP's rule on the reference beauty over
the mask, :func:`localshade.measure.metrics.flip_exposures`).  The noise floor (the same metrics between
two reference renders of different seeds) is measured with exactly the parameters that the main
comparison resolved, so the two are comparable number for number; a threshold below the noise
floor is meaningless (:meth:`Comparison.below_noise_floor`).

Error maps
----------
:func:`error_map` (H×W float32: ``abs``, ``rel``, ``relmse``, ``flip``), :func:`write_error_exr`
(``error.Y``, ``flip.Y``, ``excluded.Y``, atomic) and :func:`write_error_png` (false colour with a
colour bar and its stated scale, matplotlib Agg, atomic).
"""
from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

from localshade.measure import metrics
from localshade.errors import InputError
from localshade.io.jsonio import dumps
from localshade.io.frame import RGB, Frame
from localshade.measure.errormaps import ERROR_KINDS, error_map, write_error_exr, write_error_png
from localshade.measure.provenance import departure_records, lit_pixels, provenance_mismatches, reference_warnings

__all__ = [
    "METRIC_KEYS", "DEFAULT_LAYER_NAMES", "COVERAGE_THRESHOLD", "ERROR_KINDS",
    "Comparison", "MaskInfo", "compare_frames", "noise_floor", "build_mask",
    "error_map", "write_error_exr", "write_error_png",
]

#: Metrics reported for every compared layer, in table order (``flip`` only for the beauty).
METRIC_KEYS = ("mae", "rmse", "relmse", "smape", "psnr", "max_abs", "p99_abs", "flip")
#: Layers compared by default when both frames have them (plus any ``light_*``).
DEFAULT_LAYER_NAMES = ("ambient", "diffuse", "specular", "albedo")
#: Pixels whose coverage ``A`` is below this in either frame are excluded.
COVERAGE_THRESHOLD = 0.5
#: Channel that marks unsupported-material pixels (> 0 = excluded).
UNSUPPORTED_CHANNEL = "mask.Y"
#: Kinds of :func:`error_map`.
BEAUTY_NAME = "beauty"


def _source(frame: Frame) -> str | None:
    s = frame.attributes.get("source")
    return None if s is None else os.fspath(s)


# ---- results ----------------------------------------------------------------------------------

@dataclass
class MaskInfo:
    """Which pixels a comparison measured, and why the others were left out.

    Attributes
    ----------
    pixels : int
        All pixels (W·H).
    compared : int
        Pixels measured.
    excluded_fraction : float
        ``1 − compared / pixels``.
    reasons : dict
        Pixels excluded for each reason (``coverage``, ``unsupported``, ``user``); a pixel may
        count under several.
    rule : str
        The rule in words.
    """

    pixels: int
    compared: int
    excluded_fraction: float
    reasons: dict[str, int]
    rule: str

    @property
    def excluded(self) -> int:
        return self.pixels - self.compared

    def to_dict(self) -> dict:
        return {"pixels": self.pixels, "compared": self.compared, "excluded": self.excluded,
                "excluded_fraction": self.excluded_fraction, "reasons": dict(self.reasons),
                "rule": self.rule}


@dataclass
class Comparison:
    """The result of comparing a test frame with a reference frame.

    Attributes
    ----------
    metrics : dict
        Beauty (R, G, B) metric name → value, keys :data:`METRIC_KEYS` (plus ``fail_fraction``
        when tolerances were given).  ``psnr`` is ``inf`` for identical images and ``nan`` when
        no peak exists (reference ≤ 0 everywhere and no ``psnr_peak`` given).
    layers : dict
        Layer name → {metric → value} for the other compared layers (no ``flip``).
    parameters : dict
        Every parameter the values depend on, resolved (ε, per-layer PSNR peaks, FLIP exposures).
    mask : MaskInfo
        Pixel counts and exclusion reasons.
    noise_floor : Comparison or None
        The same metrics between two reference renders, measured with the same parameters.
    skipped : dict
        Layer → why it was not compared.
    reference, test : str or None
        Source paths (``frame.attributes["source"]``) when known.
    size : (int, int)
        (width, height).
    flip_map : numpy.ndarray
        Per-pixel HDR-FLIP error of the beauty, H×W float32 (not serialised).
    included : numpy.ndarray
        The boolean H×W mask actually used (``True`` = measured; not serialised).
    departures : list of dict
        The test render's departure records (``object``, ``status``, ``detail``, ``why``;
        :mod:`localshade.local.departures`), read from its provenance.
    warnings : list of str
        What makes the comparison weaker than it looks (e.g. a path-traced reference, which
        holds indirect light no local model produces), one line each.
    """

    metrics: dict[str, float]
    layers: dict[str, dict[str, float]]
    parameters: dict
    mask: MaskInfo
    noise_floor: "Comparison | None" = None
    skipped: dict[str, str] = field(default_factory=dict)
    reference: str | None = None
    test: str | None = None
    size: tuple[int, int] = (0, 0)
    flip_map: np.ndarray | None = field(default=None, repr=False)
    included: np.ndarray | None = field(default=None, repr=False)
    departures: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: compared pixels where the reference or the test beauty is non-zero (None: not counted)
    lit_pixels: int | None = None

    @property
    def vacuous(self) -> bool:
        """True when nothing was measured: no pixel compared, or reference and test are zero on
        every compared pixel.  A vacuous comparison is never a pass and never "exact"."""
        return self.mask.compared == 0 or self.lit_pixels == 0

    def value(self, metric: str, layer: str = BEAUTY_NAME) -> float:
        """One value; ``layer`` ``"beauty"`` (or ``""``) for the beauty.  KeyError if absent."""
        table = self.metrics if layer in ("", BEAUTY_NAME) else self.layers[layer]
        return table[metric]

    def below_noise_floor(self, metric: str, limit: float, layer: str = BEAUTY_NAME) -> bool | None:
        """Whether ``limit`` is stricter than the noise floor of ``metric`` (a meaningless limit).

        ``None`` without a noise floor or when the noise floor lacks the value.  For PSNR
        (higher is better) a limit *above* the noise floor's PSNR is the meaningless one.
        """
        if self.noise_floor is None:
            return None
        try:
            floor = self.noise_floor.value(metric, layer)
        except KeyError:
            return None
        if not math.isfinite(floor) and metric != "psnr":
            return None
        if metrics.spec(metric).better == "higher":
            return limit > floor
        return limit < floor

    def to_dict(self) -> dict:
        """Plain data: ``metrics`` (beauty), ``layers``, ``noise_floor``, ``parameters``, ``mask``."""
        return {
            "reference": self.reference,
            "test": self.test,
            "size": list(self.size),
            "metrics": dict(self.metrics),
            "layers": {k: dict(v) for k, v in self.layers.items()},
            "noise_floor": None if self.noise_floor is None else self.noise_floor.to_dict(),
            "parameters": self.parameters,
            "mask": self.mask.to_dict(),
            "skipped_layers": dict(self.skipped),
            "formulas": {k: metrics.spec(k).formula for k in self.metrics},
            "departures": [dict(d) for d in self.departures],
            "warnings": list(self.warnings),
            "lit_pixels": self.lit_pixels,
            "vacuous": self.vacuous,
        }

    def departure_lines(self) -> list[str]:
        """``departure: …`` lines of the test render's non-exact records."""
        from localshade.local.departures import lines_of
        return lines_of(self.departures)

    def nothing_measured(self) -> str | None:
        """The one line saying why the comparison is vacuous (``nothing measured: …``), or None."""
        if not self.vacuous:
            return None
        if self.mask.compared == 0:
            return f"nothing measured: all {self.mask.pixels} pixels are excluded"
        return (f"nothing measured: reference and test are black on all {self.mask.compared} compared pixels "
                "(camera looking away, surfaces seen from behind, or no light reaching them)")

    def to_json(self, *, indent: int | None = 2) -> str:
        """JSON text of :meth:`to_dict`.

        Strict JSON has no infinities: non-finite numbers are written as the strings ``"inf"``,
        ``"-inf"`` and ``"nan"`` (``float("inf")`` reads them back).
        """
        return dumps(self.to_dict(), indent=indent)




# ---- checks on frames ----------------------------------------------------------------------------

def _label(role: str, frame: Frame) -> str:
    src = _source(frame)
    return f"{role} {src}" if src else role


def _check_sizes(frames: list[tuple[str, Frame]]) -> None:
    (r_role, ref) = frames[0]
    for role, fr in frames[1:]:
        if fr.size != ref.size:
            (w0, h0), (w1, h1) = ref.size, fr.size
            raise InputError(_source(fr),
                             f"{role} is {w1}×{h1} pixels but {_label(r_role, ref)} is {w0}×{h0}")


def _check_beauty(frames: list[tuple[str, Frame]]) -> None:
    for role, fr in frames:
        missing = [c for c in RGB if c not in fr.channels]
        if missing:
            raise InputError(_source(fr), f"{role} has no beauty channel(s) {', '.join(missing)}")


def _is_default_layer(name: str) -> bool:
    return name in DEFAULT_LAYER_NAMES or name.startswith("light_")


def _select_layers(frames: list[tuple[str, Frame]], layers: Iterable[str] | None):
    """Layers to compare between frames[0] and frames[1], and the skipped ones with reasons."""
    (r_role, ref), (t_role, tst) = frames[0], frames[1]
    skipped: dict[str, str] = {}
    if layers is None:
        names = []
        for name in dict.fromkeys(ref.layers() + tst.layers()):
            if name == "" or not _is_default_layer(name):
                continue
            in_r, in_t = ref.has_layer(name), tst.has_layer(name)
            if in_r and in_t:
                names.append(name)
            else:
                skipped[name] = f"only in the {r_role if in_r else t_role}"
    else:
        if isinstance(layers, str):
            layers = [layers]
        names = []
        for name in layers:
            if name in ("", BEAUTY_NAME):
                continue  # the beauty is always compared
            if name == UNSUPPORTED_CHANNEL.partition(".")[0]:
                raise InputError(None, f"layer '{name}' is the unsupported-material mask, not an image to compare")
            for role, fr in frames[:2]:
                if not fr.has_layer(name):
                    have = ", ".join(l for l in fr.layers() if l) or "none"
                    raise InputError(_source(fr), f"{role} has no layer '{name}' (its layers: {have})")
            if name not in names:
                names.append(name)
    for name in names:
        cr, ct = ref.layer_channels(name), tst.layer_channels(name)
        if sorted(cr) != sorted(ct):
            raise InputError(_source(tst), f"layer '{name}' has channels {','.join(ct)} in the {t_role} but "
                                           f"{','.join(cr)} in the {_label(r_role, ref)}")
    return names, skipped


def _layer_names(frame: Frame, layer: str) -> tuple[str, ...]:
    if layer == "":
        return RGB            # the beauty is R, G, B; A is coverage, not radiance
    chans = frame.layer_channels(layer)
    ordered = [c for c in ("R", "G", "B", "X", "Y", "Z") if c in chans]
    return tuple(ordered + [c for c in chans if c not in ordered])


def build_mask(reference: Frame, test: Frame, *others: Frame, mask=None,
               coverage: float | None = COVERAGE_THRESHOLD) -> tuple[np.ndarray, MaskInfo]:
    """The boolean H×W mask of measured pixels (``True`` = measured) and its :class:`MaskInfo`.

    See the module docstring for the rule: coverage ``A`` < ``coverage`` in any frame,
    ``mask.Y`` > 0 in any frame, or the user's ``mask`` False excludes a pixel.
    """
    frames = (reference, test) + others
    w, h = reference.size
    excl_cov = np.zeros((h, w), bool)
    excl_uns = np.zeros((h, w), bool)
    if coverage is not None:
        if not (isinstance(coverage, numbers.Real) and 0 <= coverage <= 1):
            raise InputError(None, f"coverage threshold must be in [0, 1], got {coverage!r}")
        for fr in frames:
            a = fr.channels.get("A")
            if a is not None:
                excl_cov |= ~(a >= coverage)          # NaN coverage counts as uncovered
    for fr in frames:
        u = fr.channels.get(UNSUPPORTED_CHANNEL)
        if u is not None:
            excl_uns |= ~(u <= 0)                     # NaN counts as unsupported
    excl_user = np.zeros((h, w), bool)
    if mask is not None:
        m = np.asarray(mask)
        if m.dtype != bool or m.shape != (h, w):
            raise InputError(None, f"mask must be a boolean array of shape {(h, w)} (H×W, True = measure), "
                                   f"got dtype {m.dtype} and shape {m.shape}")
        excl_user = ~m
    included = ~(excl_cov | excl_uns | excl_user)
    n = int(included.sum())
    cov_rule = "off" if coverage is None else f"A < {coverage:g} in reference or test"
    rule = (f"excluded: coverage ({cov_rule}); unsupported ({UNSUPPORTED_CHANNEL} > 0 in reference "
            f"or test); user mask False")
    if others:
        rule += "; the noise-floor reference's A and mask.Y count too"
    info = MaskInfo(pixels=w * h, compared=n, excluded_fraction=1.0 - n / (w * h),
                    reasons={"coverage": int(excl_cov.sum()), "unsupported": int(excl_uns.sum()),
                             "user": int(excl_user.sum())}, rule=rule)
    return included, info


# ---- the comparison ---------------------------------------------------------------------------

def compare_frames(reference: Frame, test: Frame, *, layers: Iterable[str] | None = None, mask=None,
                   relmse_eps: float = metrics.RELMSE_EPS, smape_eps: float = metrics.SMAPE_EPS,
                   psnr_peak: float | None = None, flip_exposures: tuple[float, float] | None = None,
                   noise_floor: Frame | None = None, coverage: float | None = COVERAGE_THRESHOLD,
                   fail_tol: tuple[float, float] | None = None) -> Comparison:
    """Compare ``test`` with ``reference``: all metrics on the beauty and the shared layers.

    Parameters
    ----------
    reference, test : Frame
        Same size; beauty R, G, B required.  ``attributes["source"]`` (a path), when set, names
        the file in error messages and in the result.
    layers : iterable of str, optional
        Layers to compare besides the beauty.  Default: the radiance layers both frames have
        (``ambient, diffuse, specular, albedo, light_*``).  ``[]`` compares the beauty only.
    mask : array_like of bool, optional
        H×W, ``True`` = measure; combined with the coverage and unsupported-material masks.
    relmse_eps, smape_eps : float, default 1e-2
        ε of relMSE (radiance²) and SMAPE (radiance).
    psnr_peak : float, optional
        PSNR peak for every layer.  Default: per layer, the maximum of the reference over the mask.
    flip_exposures : (float, float), optional
        FLIP start/stop exposures.  Default: FLIP's rule on the reference beauty over the mask.
    noise_floor : Frame, optional
        A second reference render (another seed); its comparison with ``reference`` under the same
        mask and parameters becomes :attr:`Comparison.noise_floor`.
    coverage : float or None, default 0.5
        Coverage threshold on ``A``; ``None`` keeps uncovered pixels.
    fail_tol : (float, float), optional
        ``(abs_tol, rel_tol)``: adds the idiff-style ``fail_fraction`` to every layer's metrics.

    Returns
    -------
    Comparison

    Raises
    ------
    InputError
        Size or channel mismatch (naming both files), a missing requested layer, a mask that
        excludes everything, NaN/inf among measured pixels, or a bad parameter.
    """
    frames = [("reference", reference), ("test", test)]
    if noise_floor is not None:
        frames.append(("noise-floor reference", noise_floor))
    _check_sizes(frames)
    _check_beauty(frames)
    names, skipped = _select_layers(frames, layers)
    included, info = build_mask(reference, test, *([noise_floor] if noise_floor is not None else []),
                                mask=mask, coverage=coverage)
    if info.compared == 0:
        raise InputError(_source(test) or _source(reference),
                         f"no pixel left to compare: all {info.pixels} are excluded "
                         f"(coverage {info.reasons['coverage']}, unsupported {info.reasons['unsupported']}, "
                         f"user mask {info.reasons['user']})")
    result = _measure(frames[0], frames[1], names, included, relmse_eps=relmse_eps, smape_eps=smape_eps,
                      psnr_peak=psnr_peak, flip_exposures=flip_exposures, num_exposures=None,
                      fail_tol=fail_tol)
    result.skipped = skipped
    result.mask = info
    result.departures = departure_records(test)
    result.warnings = reference_warnings(reference) + provenance_mismatches(reference, test)
    result.lit_pixels = lit_pixels(reference, test, included)
    if noise_floor is not None:
        p = result.parameters
        nf_names = [n for n in names if noise_floor.has_layer(n)
                    and sorted(noise_floor.layer_channels(n)) == sorted(reference.layer_channels(n))]
        nf = _measure(frames[0], frames[2], nf_names, included, relmse_eps=relmse_eps, smape_eps=smape_eps,
                      psnr_peak=p["psnr_peak"],
                      flip_exposures=(p["flip"]["start_exposure"], p["flip"]["stop_exposure"]),
                      num_exposures=p["flip"]["num_exposures"], fail_tol=fail_tol)
        nf.mask = info
        nf.skipped = {n: ("not in the noise-floor reference" if not noise_floor.has_layer(n)
                          else "its channels differ in the noise-floor reference")
                      for n in names if n not in nf_names}
        nf.parameters["flip"]["exposure_rule"] = "pinned to the main comparison's"
        nf.parameters["psnr_peak_rule"] = "pinned to the main comparison's"
        result.noise_floor = nf
    return result


def noise_floor(reference_a: Frame, reference_b: Frame, **options) -> Comparison:
    """The noise floor: the same metrics between two reference renders of different seeds.

    Takes the options of :func:`compare_frames` (except ``noise_floor``) and returns the same
    :class:`Comparison` structure.  A threshold on a metric below this value cannot be met by a
    perfect local model either, so it is meaningless.  To measure it with exactly the parameters of
    a given comparison, pass ``noise_floor=`` to :func:`compare_frames` instead.
    """
    if "noise_floor" in options:
        raise TypeError("noise_floor() takes no noise_floor option")
    return compare_frames(reference_a, reference_b, **options)


def _measure(ref_entry, test_entry, names, included, *, relmse_eps, smape_eps, psnr_peak,
             flip_exposures, num_exposures, fail_tol) -> Comparison:
    (r_role, ref), (t_role, tst) = ref_entry, test_entry
    for label, value in (("relmse_eps", relmse_eps), ("smape_eps", smape_eps)):
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
            raise InputError(None, f"{label} must be a finite number > 0, got {value!r}")
    if fail_tol is not None:
        try:
            abs_tol, rel_tol = (float(v) for v in fail_tol)
        except (TypeError, ValueError):
            raise InputError(None, f"fail_tol must be a pair (abs_tol, rel_tol), got {fail_tol!r}") from None
    peaks: dict[str, float | None] = {}
    params: dict = {"relmse_eps": float(relmse_eps), "smape_eps": float(smape_eps), "percentile": 99.0}

    def one_layer(layer: str, key: str) -> dict[str, float]:
        chans = _layer_names(ref, layer)
        r = ref.layer(layer, chans)
        t = tst.layer(layer, chans)
        for role, fr, x in ((r_role, ref, r), (t_role, tst, t)):
            bad = int(np.count_nonzero(~np.isfinite(x[included])))
            if bad:
                raise InputError(_source(fr), f"{role} layer '{key}' has {bad} NaN/inf value(s) among "
                                              "the compared pixels")
        peak = psnr_peak.get(key) if isinstance(psnr_peak, Mapping) else psnr_peak
        requests = {"mae": {}, "rmse": {}, "relmse": {"eps": relmse_eps}, "smape": {"eps": smape_eps},
                    "max_abs": {}, "p99_abs": {}}
        if fail_tol is not None:
            requests["fail_fraction"] = {"abs_tol": abs_tol, "rel_tol": rel_tol}
        try:
            res = metrics.compute_many(requests, r, t, mask=included)
            try:
                p = metrics.compute("psnr", r, t, mask=included, peak=peak)
                psnr, peaks[key] = p.value, p.parameters["peak"]
            except ValueError:
                if peak is not None:
                    raise
                # No peak: the reference is <= 0 over the mask.  Identical is still +inf.
                psnr, peaks[key] = (math.inf if res["max_abs"].value == 0 else math.nan), None
        except ValueError as exc:
            raise InputError(None, f"layer '{key}': {exc}") from None
        out = {k: res[k].value for k in ("mae", "rmse", "relmse", "smape")}
        out["psnr"] = psnr
        out["max_abs"], out["p99_abs"] = res["max_abs"].value, res["p99_abs"].value
        if fail_tol is not None:
            out["fail_fraction"] = res["fail_fraction"].value
        return out

    beauty = one_layer("", BEAUTY_NAME)
    try:
        fres = metrics.compute("flip", ref.rgb, tst.rgb, mask=included, exposures=flip_exposures,
                               num_exposures=num_exposures)
    except ValueError as exc:
        raise InputError(None, f"flip: {exc}") from None
    beauty_ordered = {k: (fres.value if k == "flip" else beauty[k]) for k in METRIC_KEYS}
    if "fail_fraction" in beauty:
        beauty_ordered["fail_fraction"] = beauty["fail_fraction"]
    layer_values = {name: one_layer(name, name) for name in names}

    params["psnr_peak"] = peaks
    params["psnr_peak_rule"] = ("given" if psnr_peak is not None and not isinstance(psnr_peak, Mapping)
                                else "max of the reference layer over the mask")
    params["flip"] = dict(fres.parameters)
    if fail_tol is not None:
        params["fail_fraction"] = {"abs_tol": abs_tol, "rel_tol": rel_tol}
    params["coverage_channel"], params["unsupported_channel"] = "A", UNSUPPORTED_CHANNEL
    return Comparison(metrics=beauty_ordered, layers=layer_values, parameters=params,
                      mask=None, reference=_source(ref), test=_source(tst), size=ref.size,  # type: ignore[arg-type]
                      flip_map=fres.error_map, included=included)
