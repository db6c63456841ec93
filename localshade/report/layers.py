"""Report: the local render's additive layers with a switch, and the error by object.

Layers
------
``ambient``, ``diffuse``, ``specular`` and each ``light_<id>`` of the local render (the additive
split of ``docs/design.md`` §4: Σ light_<id> + ambient + emission = beauty), each drawn with the
*same* exposure as the beauty previews (:func:`localshade.report.images.auto_exposure` of the
reference) so the layers compare with each other and with the beauty.  A row of buttons picks the
layer shown (``data-layer``); where the reference has the same layer (a per-light reference) it is
shown beside it.

Error by object
---------------
A table of :func:`localshade.measure.objects.error_by_object` (the local render's Cryptomatte
object mattes): per object its own pixels, relMSE and MAE, and the mixed edge pixels no object
dominates.
"""
from __future__ import annotations

from typing import Mapping

from localshade.report.folders import Assets
from localshade.report.format import _e, _fmt

__all__ = ["LAYERS", "layer_names", "layers_html", "objects_html"]

#: the additive layers shown, in order (then every ``light_<id>``)
LAYERS = ("ambient", "diffuse", "specular")


def layer_names(frame) -> list[str]:
    """The additive RGB layers of ``frame`` the report shows: beauty, ambient, diffuse, specular,
    then each ``light_<id>`` in the frame's order."""
    have = [n for n in frame.layers() if n]
    names = [n for n in LAYERS if n in have] + [n for n in have if n.startswith("light_")]
    return ["beauty"] + [n for n in names if all(f"{n}.{c}" in frame.channels for c in "RGB")]


def _rgb(frame, name: str):
    import numpy as np
    if name == "beauty":
        return frame.rgb
    return np.stack([frame.channels[f"{name}.{c}"] for c in "RGB"], -1)


def layers_html(ref, loc, assets: Assets, rel_dir: str, *, mask=None) -> str:
    """The layer switch of one case (empty when the local render has no layer but the beauty)."""
    from localshade.report.images import _write_png, auto_exposure, display_width, tonemap
    names = layer_names(loc)
    if len(names) < 2:
        return ""
    k = auto_exposure(ref.rgb, mask if mask is not None and mask.any() else None)
    w, h = loc.size
    dw = display_width(w)
    dh = max(1, round(h * dw / w))
    buttons, figures = [], []
    for i, name in enumerate(names):
        on = ' class="on"' if i == 0 else ""
        buttons.append(f'<button type="button" data-layer="{_e(name)}"{on}>{_e(name)}</button>')
        imgs = []
        for role, fr in (("local", loc), ("reference", ref)):
            if name != "beauty" and not all(f"{name}.{c}" in fr.channels for c in "RGB"):
                continue
            rel = f"{rel_dir}/layer-{role}-{i:02d}.png"
            _write_png(assets.path(rel), tonemap(_rgb(fr, name), scale=k))
            imgs.append(f'<figure><figcaption>{_e(role)}: {_e(name)}</figcaption>'
                        f'<img class="px" src="{assets.url(rel)}" width="{dw}" height="{dh}" '
                        f'alt="{_e(role)} layer {_e(name)}"></figure>')
        hidden = "" if i == 0 else " hidden"
        figures.append(f'<div class="row layer" data-layer="{_e(name)}"{hidden}>{"".join(imgs)}</div>')
    return (f'<h3>Layers of the local render</h3><div class="layers">'
            f'<div class="controls"><span class="small mut">layer</span>{"".join(buttons)}'
            f'<span class="small mut">same exposure as the beauty (×{_e(f"{k:.4g}")}); '
            f'Σ light_* + ambient + emission = beauty</span></div>{"".join(figures)}</div>')


def objects_html(objects: Mapping | None) -> str:
    """The error-by-object table (empty when not measured)."""
    if not objects or not objects.get("objects"):
        return ""
    rows = []
    for name, o in objects["objects"].items():
        rows.append(f"<tr><td>{_e(name)}</td><td class=\"n\">{_e(_fmt(o.get('pixels')))}</td>"
                    f"<td class=\"n\">{_e(_fmt(o.get('relmse')))}</td><td class=\"n\">{_e(_fmt(o.get('mae')))}</td></tr>")
    note = (f"a pixel is an object's when its Cryptomatte coverage there is the largest and ≥ "
            f"{_fmt(objects.get('min_coverage'))}; {_fmt(objects.get('unassigned_pixels'))} mixed edge "
            f"pixel(s) belong to no object; relMSE and MAE as in the metrics table, on each object's pixels")
    return ('<h3>Error by object</h3><table class="objects"><tr><th>object</th><th>pixels</th>'
            f'<th>relmse</th><th>mae</th></tr>{"".join(rows)}</table><p class="mut small">{_e(note)}</p>')
