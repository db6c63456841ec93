"""Error maps of a comparison: per-pixel error arrays (:func:`error_map`), an EXR of them
(:func:`write_error_exr`) and a false-colour PNG with its colour bar (:func:`write_error_png`).
Re-exported by :mod:`localshade.measure.compare`."""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from localshade.io import atomic
from localshade.io.frame import Frame
from localshade.measure import metrics

ERROR_KINDS = ("abs", "rel", "relmse", "flip")


# ---- error maps -----------------------------------------------------------------------------------

def _as_image(x) -> np.ndarray:
    if isinstance(x, Frame):
        return x.rgb
    return np.asarray(x)


def error_map(reference, test, kind: str = "abs", *, mask=None, eps: float | None = None,
              exposures: tuple[float, float] | None = None) -> np.ndarray:
    r"""Per-pixel error, H×W float32 (frames give their beauty RGB; arrays are H×W[×C]).

    Parameters
    ----------
    kind : {"abs", "rel", "relmse", "flip"}
        ``abs``: :math:`\frac1C \sum_c |t_c - r_c|` (its mean over the mask is the MAE);
        ``rel``: :math:`\frac1C \sum_c |t_c - r_c| / (|r_c| + \varepsilon)`, ε = 1e-2;
        ``relmse``: :math:`\frac1C \sum_c (t_c - r_c)^2 / (r_c^2 + \varepsilon)`, ε = 1e-2 (its
        mean is relMSE); ``flip``: the HDR-FLIP map in [0, 1] (RGB only).
    mask : array_like of bool, optional
        H×W, ``True`` = measured; excluded pixels are 0 in the map.
    eps : float, optional
        ε for ``rel`` / ``relmse`` (default 1e-2).
    exposures : (float, float), optional
        FLIP exposures (default as :func:`localshade.measure.metrics.flip`).
    """
    if kind not in ERROR_KINDS:
        raise ValueError(f"unknown error map kind {kind!r}; valid kinds are: {', '.join(ERROR_KINDS)}")
    r, t, m = metrics.prepare(_as_image(reference), _as_image(test), mask)
    if kind == "flip":
        out = metrics.compute("flip", r, t, mask=m, exposures=exposures).error_map
    else:
        e = metrics.RELMSE_EPS if eps is None else float(eps)
        d = t - r
        if kind == "abs":
            per = np.abs(d)
        elif kind == "rel":
            per = np.abs(d) / (np.abs(r) + e)
        else:
            per = d * d / (r * r + e)
        out = per.mean(axis=-1)
    out = np.where(m, out, 0.0)
    return np.ascontiguousarray(out, dtype=np.float32)


def write_error_exr(path, error, *, flip=None, excluded=None, extra: Mapping[str, np.ndarray] | None = None,
                    attributes: Mapping[str, object] | None = None) -> None:
    """Write error maps to an EXR atomically (lossless ZIP, float32).

    Channels: ``error.Y`` (``error``), ``flip.Y`` (``flip``, optional), ``excluded.Y`` (1 where the
    pixel was not measured, optional), and ``<name>.Y`` for each ``extra`` map.  ``attributes``
    go to the header (state the formula of ``error`` there).
    """
    from localshade.io.exr import write_exr

    chans = {"error.Y": np.asarray(error, np.float32)}
    if flip is not None:
        chans["flip.Y"] = np.asarray(flip, np.float32)
    if excluded is not None:
        chans["excluded.Y"] = np.asarray(excluded, np.float32)
    for name, arr in (extra or {}).items():
        chans[f"{name}.Y"] = np.asarray(arr, np.float32)
    try:
        frame = Frame(chans, dict(attributes or {}))
    except ValueError as exc:
        raise ValueError(f"error maps differ in size: {exc}") from None
    write_exr(path, frame)


def write_error_png(path, error, *, vmax: float | None = None, label: str = "|t − r|",
                    mask=None, cmap: str = "magma", title: str | None = None) -> float:
    """Write an error map as a false-colour PNG with a colour bar whose scale is stated (atomic).

    Parameters
    ----------
    error : array_like
        H×W error map (:func:`error_map`).
    vmax : float, optional
        Top of the linear colour scale (bottom is 0); larger values are clipped and the colour bar
        shows an arrow.  Default: the 99th percentile of the finite errors over the mask (the max
        would let a few fireflies flatten the rest); 1 when every error is 0.  Use ``vmax=1`` for
        FLIP maps.
    label : str
        Colour-bar label (what the map is, in which units).
    mask : array_like of bool, optional
        Pixels that set the default ``vmax``; excluded pixels are drawn grey.
    cmap : str, default "magma"
        A matplotlib colour map (FLIP's own maps use magma).
    title : str, optional
        Figure title.

    Returns
    -------
    float
        The ``vmax`` used.
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    e = np.asarray(error, dtype=np.float64)
    if e.ndim != 2:
        raise ValueError(f"error map must be H×W, got shape {e.shape}")
    m = np.ones(e.shape, bool) if mask is None else np.asarray(mask, bool)
    vals = e[m & np.isfinite(e)]
    if vmax is None:
        rule = "99th percentile"
        vmax = float(np.percentile(vals, 99)) if vals.size else 0.0
        if not vmax > 0:
            vmax = float(vals.max()) if vals.size and vals.max() > 0 else 1.0
            rule = "max" if vals.size and vals.max() > 0 else "all errors are 0"
    else:
        if not (math.isfinite(vmax) and vmax > 0):
            raise ValueError(f"vmax must be a finite number > 0, got {vmax!r}")
        vmax, rule = float(vmax), "given"
    clipped = int(np.count_nonzero(vals > vmax))
    shown = np.ma.masked_array(e, mask=~m)

    h, w = e.shape
    img_w = min(8.0, max(3.0, w / 100))
    fig = Figure(figsize=(img_w + 1.8, img_w * h / w + 1.0), dpi=max(100, int(math.ceil(w / img_w))),
                 layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    cm = matplotlib.colormaps[cmap].with_extremes(bad="0.5")
    im = ax.imshow(shown, cmap=cm, vmin=0.0, vmax=vmax, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    cbar = fig.colorbar(im, ax=ax, extend="max" if clipped else "neither")
    cbar.set_label(label, fontsize=8)
    cbar.ax.tick_params(labelsize=7)
    scale = f"scale: linear, 0 to {vmax:.4g} ({rule})"
    if clipped:
        scale += f"; {clipped} pixel(s) above it shown at the top colour"
    if not m.all():
        scale += "; grey: not measured"
    import textwrap
    # wrap the caption to the figure's width (a long scale line was cut off on small images)
    width_chars = max(28, int((img_w + 1.8) * 72 / 7 * 0.55 * 2))
    caption = "\n".join(textwrap.wrap(scale, width=width_chars))
    ax.set_title((title + "\n" if title else "") + caption, fontsize=7)
    cbar.ax.yaxis.get_offset_text().set_fontsize(6)
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return vmax
