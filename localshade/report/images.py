"""Report images: sRGB previews at three exposures (:func:`tonemap`, :func:`auto_exposure`) and the
error maps with their colour bars (absolute error, HDR-FLIP), drawn from the in-memory frames and
the comparison's own mask and FLIP map.

``PNG = sRGB_OETF(clip(L · k · 2^stops, 0, 1))`` over linear Rec. 709 radiance ``L``, 8 bit; ``k``
maps the reference's 99.5th percentile of max(R, G, B) over the measured pixels to 1.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from localshade.errors import InputError
from localshade.io import atomic
from localshade.report.folders import Assets
from localshade.report.format import _e

__all__ = ["EXPOSURES", "PERCENTILE", "srgb_oetf", "auto_exposure", "tonemap", "images_html", "display_width"]

#: Exposure offsets (stops) of the preview buttons, and their names in file names and CSS.
EXPOSURES = ((-2, "m2"), (0, "0"), (2, "p2"))
PREVIEW_MIN = 256
PREVIEW_MAX = 512
PERCENTILE = 99.5


def srgb_oetf(x: np.ndarray) -> np.ndarray:
    """The sRGB opto-electronic transfer function (IEC 61966-2-1) on [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def auto_exposure(reference_rgb: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Scale ``k`` mapping the reference's 99.5th percentile of max(R, G, B) to 1 (1 when none)."""
    v = np.max(np.nan_to_num(np.asarray(reference_rgb, np.float64), nan=0.0, posinf=0.0), axis=-1)
    if mask is not None and np.any(mask):
        v = v[mask]
    p = float(np.percentile(v, PERCENTILE)) if v.size else 0.0
    return 1.0 / p if p > 0 and math.isfinite(p) else 1.0


def tonemap(rgb: np.ndarray, *, scale: float = 1.0, stops: float = 0.0) -> np.ndarray:
    """H×W×3 linear radiance → H×W×3 uint8 sRGB: ``OETF(clip(L·scale·2^stops))``."""
    x = np.nan_to_num(np.asarray(rgb, np.float64), nan=0.0, posinf=0.0, neginf=0.0) * scale * 2.0 ** stops
    return np.round(srgb_oetf(x) * 255.0).astype(np.uint8)


def _write_png(path: Path, rgb8: np.ndarray) -> None:
    import matplotlib.image
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic.atomic_path(path) as tmp:
        matplotlib.image.imsave(tmp, np.ascontiguousarray(rgb8), format="png")


def display_width(w: int) -> int:
    if w < PREVIEW_MIN:
        return w * max(1, math.ceil(PREVIEW_MIN / w))
    return min(w, PREVIEW_MAX)


def images_html(ref, loc, cmp: dict, cmp_obj, assets: Assets, rel_dir: str) -> str:
    from localshade.measure import compare, metrics
    if ref.size != loc.size:
        raise InputError(None, f"local is {loc.size[0]}×{loc.size[1]} but reference is {ref.size[0]}×{ref.size[1]}")
    included = getattr(cmp_obj, "included", None)
    if included is None:
        included, _ = compare.build_mask(ref, loc)
    w, h = ref.size
    k = auto_exposure(ref.rgb, included if included.any() else None)
    dw = display_width(w)
    dh = max(1, round(h * dw / w))
    imgs = {}
    for role, fr in (("local", loc), ("reference", ref)):
        tags = []
        for stops, tag in EXPOSURES:
            rel = f"{rel_dir}/{role}-{tag}.png"
            _write_png(assets.path(rel), tonemap(fr.rgb, scale=k, stops=stops))
            tags.append(f'<img class="px exp e-{tag}" src="{assets.url(rel)}" width="{dw}" height="{dh}" '
                        f'alt="{_e(role)} at {stops:+d} stops">')
        imgs[role] = "".join(tags)
    # error maps with their colour bars
    mask_any = included if included.any() else None
    err = compare.error_map(ref, loc, "abs", mask=mask_any)
    rel_err = f"{rel_dir}/error-abs.png"
    compare.write_error_png(assets.path(rel_err), err, mask=mask_any, label="|t − r| (W·m⁻²·sr⁻¹), mean of R,G,B",
                            title="absolute error")
    fmap = getattr(cmp_obj, "flip_map", None)
    if fmap is None:
        fl = (cmp.get("parameters") or {}).get("flip") or {}
        ex = (fl.get("start_exposure"), fl.get("stop_exposure"))
        ex = tuple(float(x) for x in ex) if all(x is not None for x in ex) else None
        fmap = metrics.compute("flip", ref.rgb, loc.rgb, mask=mask_any, exposures=ex).error_map
    fmap = np.where(included, fmap, 0).astype(np.float32) if included is not None else fmap
    rel_flip = f"{rel_dir}/error-flip.png"
    compare.write_error_png(assets.path(rel_flip), fmap, mask=mask_any, vmax=1.0, label="HDR-FLIP error (unitless)",
                            title="HDR-FLIP")
    on = ' class="on"'
    buttons = "".join(f'<button type="button" data-exp="{tag}"{on if stops == 0 else ""}>'
                      f'{f"{stops:+d}" if stops else "0"} stops</button>' for stops, tag in EXPOSURES)
    ev = math.log2(k)
    return (f'<div class="controls"><span class="small mut">exposure</span>{buttons}'
            f'<span class="small mut">0 stops = ×{_e(f"{k:.4g}")} ({_e(f"{ev:+.2f}")} EV): the reference\'s '
            f'{PERCENTILE:g}th percentile maps to white; sRGB OETF, same scale for both</span></div>'
            f'<div class="row">'
            f'<figure><figcaption>local</figcaption>{imgs["local"]}</figure>'
            f'<figure><figcaption>reference</figcaption>{imgs["reference"]}</figure>'
            f'<figure class="compare"><figcaption>compare: click to swap</figcaption>'
            f'<div class="stack">{imgs["local"]}<div class="top">{imgs["reference"]}</div></div>'
            f'<label>local <input type="range" class="mix" min="0" max="100" value="0" '
            f'aria-label="reference opacity"> reference</label><span class="mixlabel small mut"></span></figure>'
            f'</div><div class="row">'
            f'<figure><figcaption>absolute error</figcaption><img class="map" src="{assets.url(rel_err)}" '
            f'alt="absolute error map"></figure>'
            f'<figure><figcaption>HDR-FLIP</figcaption><img class="map" src="{assets.url(rel_flip)}" '
            f'alt="FLIP error map"></figure></div>')
