r"""Error by object: the beauty metrics of a comparison on each object's own pixels.

The objects come from Cryptomatte mattes (:mod:`localshade.io.cryptomatte`), usually the
``CryptoObject`` layers of the local render (``localshade render --cryptomatte``).  A pixel
belongs to the object with the largest coverage in it, if that coverage is at least
``min_coverage`` (0.5 by default, the threshold :func:`localshade.measure.compare.build_mask`
uses for ``A``): the objects' pixel sets are disjoint, and mixed edge pixels that no object
dominates are counted apart (``unassigned``).  On those pixels the metrics are exactly
:mod:`localshade.measure.metrics`' (same formulas and ε):

.. math::

    \mathrm{MAE}_o = \frac{1}{3|S_o|}\sum_{p\in S_o}\sum_c |t_{pc}-r_{pc}|, \qquad
    \mathrm{relMSE}_o = \frac{1}{3|S_o|}\sum_{p\in S_o}\sum_c \frac{(t_{pc}-r_{pc})^2}{r_{pc}^2+\varepsilon}

An object with no pixel of its own has ``pixels = 0`` and no metric values (``None``), never 0.
"""
from __future__ import annotations

import numpy as np

from localshade.errors import InputError
from localshade.io import cryptomatte
from localshade.io.frame import Frame
from localshade.measure import metrics

DEFAULT_METRICS = ("relmse", "mae")


def object_pixels(mattes: dict[str, np.ndarray], *, min_coverage: float = 0.5) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Disjoint pixel masks per object (largest coverage ≥ ``min_coverage``) and the mask of
    pixels some object covers but none dominates."""
    if not mattes:
        return {}, np.zeros((0, 0), bool)
    names = list(mattes)
    stack = np.stack([np.asarray(mattes[n], np.float32) for n in names])
    best = np.argmax(stack, axis=0)
    top = np.take_along_axis(stack, best[None], axis=0)[0]
    owned = top >= min_coverage
    masks = {n: owned & (best == i) for i, n in enumerate(names)}
    return masks, (~owned) & (top > 0)


def error_by_object(reference: Frame, test: Frame, matte, *, typename: str = cryptomatte.OBJECT,
                    min_coverage: float = 0.5, mask: np.ndarray | None = None,
                    metric_names=DEFAULT_METRICS) -> dict:
    """Per-object relMSE, MAE and pixel count of ``test`` against ``reference`` (beauty R,G,B).

    Parameters
    ----------
    reference, test : Frame
        Reference first, test second, of one size.
    matte : Frame or dict
        A Frame holding Cryptomatte layers of ``typename`` (decoded with its manifest), or a
        mapping object name → H×W coverage.
    min_coverage : float
        A pixel is an object's when that object's coverage is the pixel's largest and at least
        this (0.5).
    mask : H×W bool, optional
        ``True`` = measure; e.g. :func:`localshade.measure.compare.build_mask`'s mask.
    metric_names : names in :mod:`localshade.measure.metrics` (``relmse``, ``mae`` by default).

    Returns
    -------
    dict
        ``{"objects": {name: {"pixels": n, "coverage": Σ coverage, "relmse": …, "mae": …}},
        "unassigned_pixels": n, "min_coverage": …, "parameters": {metric: parameters}}``,
        objects in descending pixel count.
    """
    if not (0.0 < min_coverage <= 1.0):
        raise InputError("min_coverage", f"must be in (0, 1], got {min_coverage!r}")
    mattes = cryptomatte.decode(matte, typename) if isinstance(matte, Frame) else dict(matte)
    ref, tst = reference.rgb, test.rgb
    if ref.shape != tst.shape:
        raise InputError("test", f"size {tst.shape[1]}x{tst.shape[0]} differs from the reference's "
                                 f"{ref.shape[1]}x{ref.shape[0]}")
    for name, m in mattes.items():
        if np.shape(m) != ref.shape[:2]:
            raise InputError("matte", f"object '{name}': matte size {np.shape(m)} differs from the images' {ref.shape[:2]}")
    masks, unassigned = object_pixels(mattes, min_coverage=min_coverage)
    keep = np.ones(ref.shape[:2], bool) if mask is None else np.asarray(mask, bool)
    objects, params = {}, {}
    for name, m in masks.items():
        sel = m & keep
        row = {"pixels": int(sel.sum()), "coverage": float(np.asarray(mattes[name], np.float64)[keep].sum())}
        for metric in metric_names:
            if row["pixels"] == 0:
                row[metric] = None
                continue
            res = metrics.compute(metric, ref, tst, mask=sel)
            row[metric] = float(res.value)
            params[metric] = dict(res.parameters)
        objects[name] = row
    ordered = dict(sorted(objects.items(), key=lambda kv: (-kv[1]["pixels"], kv[0])))
    return {"objects": ordered, "unassigned_pixels": int((unassigned & keep).sum()),
            "min_coverage": float(min_coverage), "parameters": params}
