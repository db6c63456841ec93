r"""Static HTML reports: a folder a person opens in a browser, with nothing fetched from anywhere.

Three entry points build the same kind of page:

* :func:`write_case_report` — one reference/test pair (``localshade report REF.exr TEST.exr``);
* :func:`write_check_report` — every case of a ``localshade check`` run (``check --report DIR``);
* :func:`write_study_report` — a study's plots, table and first cells (``localshade study --out``).

Per case
--------
local | reference | absolute-error map | HDR-FLIP map (false colour, each with its colour bar and
stated scale, :func:`localshade.measure.compare.write_error_png`); exposure buttons −2, 0, +2 stops
(pre-rendered PNGs, CSS switches which one shows; every exposure is an ``<img>`` so all are
loaded and checked); a compare view — the reference stacked over the local image with an opacity
slider, click to swap; the metric table of the beauty and every compared layer with the noise
floor of each metric and the value ÷ noise-floor ratio; the limit (verdict) rows when given; the
exactness ladder when given; links to the EXRs (copied into the folder).

Previews
--------
``PNG = sRGB_OETF(clip(L · k · 2^stops, 0, 1))`` over linear Rec. 709 radiance ``L``, 8 bit.  ``k``
is one auto-exposure **per case, taken from the reference** (its 99.5th percentile of the largest
RGB channel over the measured pixels maps to 1) and applied to both images, so equal radiance
looks equal; the page states ``k``.  Small images are shown enlarged with nearest-neighbour
sampling (``image-rendering: pixelated``): a pixel stays a pixel.

Safety and self-containment
---------------------------
Every interpolated name or value goes through :func:`html.escape` (names come from suite files,
scene ids, EXR headers).  Asset file names never contain user text (``case-001/local-0.png``).
CSS and JS are inline; there are no external resources, and every ``src``/``href`` is a relative
path inside the report folder (or a ``#fragment``).  An inline script sets
``document.body.dataset.imagesOk`` (``"true"``/``"false"``) and ``imagesBroken`` once the page has
loaded, and shows a banner if any image failed (what the browser test reads).

Atomicity
---------
A case or check report is written to a temporary sibling folder and renamed onto ``DIR`` (an
atomic exchange with ``renameat2(RENAME_EXCHANGE)`` on Linux, else two renames); an existing
``DIR`` is replaced only when it is a previous localshade report (it holds
:data:`MARKER`), never an arbitrary folder.  A study report's assets are the folder
``DIR/report/`` (same rule); ``DIR/index.html`` is then written atomically.
"""
from __future__ import annotations

import dataclasses
import html
import math
import os
import shutil
import tempfile
import time
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from localshade.io import atomic
from localshade.io.jsonio import number
from localshade.errors import InputError

__all__ = ["CaseRecord", "write_case_report", "write_check_report", "write_study_report", "publish_folder",
           "tonemap", "auto_exposure", "EXPOSURES", "MARKER"]

#: Exposure offsets (stops) of the preview buttons, and their names in file names and CSS.
EXPOSURES = ((-2, "m2"), (0, "0"), (2, "p2"))
#: File that marks a folder as a localshade report (so it may be replaced).
MARKER = ".localshade-report"
PREVIEW_MIN = 256
PREVIEW_MAX = 512
PERCENTILE = 99.5


# ---- records ---------------------------------------------------------------------------------

@dataclass
class CaseRecord:
    """One case of a report.

    Every field may also be given as a key of a mapping or an attribute of any object:
    :func:`write_check_report` reads records with ``rec[key]`` or ``getattr(rec, key)``.

    Attributes
    ----------
    name : str
        Shown as the section title (escaped).
    reference, local : Frame or path
        The reference and the local render: :class:`~localshade.io.frame.Frame` objects or EXR paths
        (``local`` may also be called ``test``).  Both are copied into the report as EXR.
    comparison : Comparison or dict, optional
        :class:`~localshade.measure.compare.Comparison` (or its ``to_dict()``); computed here when absent.
    verdicts : list of dict, optional
        Limit rows shown under the metrics.  Each a mapping (or a dataclass/object) with keys
        ``metric`` (str), ``limit`` (number), ``value`` (number) and ``status`` (str: ``"ok"``,
        ``"pass"``, ``"fail"``, ``"warn"`` … — ``fail``/``FAIL`` is drawn red, ``warn`` amber);
        optional ``layer`` (``"beauty"``), ``kind`` (``"fail"`` | ``"warn"``: which table the
        limit came from), ``op`` (``"<="``/``">="``), ``noise_floor`` (number) and ``note`` (str).
        Other keys become extra columns.
    noise_floor : Frame, path, Comparison or dict, optional
        A second reference render (another seed) — then the comparison is measured with it — or
        an already measured noise-floor comparison.  Ignored when ``comparison`` already carries
        one.
    ladder : list, optional
        :class:`~localshade.measure.ladder.Rung` objects or dicts ``{name, change, metrics}``.
    status : str, optional
        Overall verdict shown beside the name (``"pass"``, ``"fail"``, ``"warn"``, ``"error"``).
    description : str
        Free text under the title.
    info : dict
        Extra ``key: value`` rows (scene, model, spp, seed ...).
    error : str, optional
        The case could not be rendered or compared: the message is shown instead of images.
    """

    name: str
    reference: Any = None
    local: Any = None
    comparison: Any = None
    verdicts: list = field(default_factory=list)
    noise_floor: Any = None
    ladder: list | None = None
    status: str | None = None
    description: str = ""
    info: dict = field(default_factory=dict)
    error: str | None = None


def _get(rec, key, default=None):
    if isinstance(rec, Mapping):
        return rec.get(key, default)
    return getattr(rec, key, default)


def _plain(obj) -> dict:
    if isinstance(obj, Mapping):
        return dict(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if hasattr(obj, "_asdict"):
        return obj._asdict()
    return dict(vars(obj))


# ---- escaping and formatting -------------------------------------------------------------------

def _e(x) -> str:
    """Escape any value for HTML text or a quoted attribute."""
    return html.escape("" if x is None else str(x), quote=True)


def _u(rel: str) -> str:
    """A relative URL of a file inside the report, quoted and escaped."""
    rel = str(rel).replace(os.sep, "/")
    if rel.startswith(("/", "\\")) or "://" in rel or ".." in rel.split("/"):
        raise ValueError(f"report link {rel!r} leaves the report folder")
    return _e(urllib.parse.quote(rel))




def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)) or (isinstance(v, str) and v in ("inf", "-inf", "nan")):
        x = number(v)
        if math.isnan(x):
            return "—"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        return f"{x:.4g}"
    return "" if v is None else str(v)


# ---- previews --------------------------------------------------------------------------------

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


# ---- folders ----------------------------------------------------------------------------------

def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two existing paths (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0


def publish_folder(staging: Path, target: Path) -> None:
    """Move the complete folder ``staging`` onto ``target`` (same file system), replacing it."""
    staging, target = Path(staging), Path(target)
    if target.exists():
        if _exchange(staging, target):
            shutil.rmtree(staging, ignore_errors=True)
            return
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.replace(target, old / "x")
        os.replace(staging, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staging, target)


def _check_report_target(out: Path) -> None:
    if out.exists():
        if not out.is_dir():
            raise InputError(out, "report folder path is a file")
        if any(out.iterdir()) and not (out / MARKER).exists():
            raise InputError(out, "exists and is not a localshade report (no .localshade-report file); "
                                  "choose a new folder or empty it, it would be replaced")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(out, f"cannot write: folder '{parent}' does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(out, f"cannot write: folder '{parent}' is not writable")


class _Assets:
    """Files of a report under construction: written under ``staging``, linked as ``prefix + rel``.

    ``link_root``: a folder the final page sits in; existing files inside it are linked in
    place instead of copied (a study's EXRs).
    """

    def __init__(self, staging: Path, prefix: str = "", link_root: Path | None = None):
        self.staging, self.prefix, self.link_root = Path(staging), prefix, link_root

    def path(self, rel: str) -> Path:
        p = self.staging / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def url(self, rel: str) -> str:
        return _u(self.prefix + rel)

    def existing(self, path) -> str | None:
        """URL of an existing file inside ``link_root``, else None."""
        if self.link_root is None or path is None:
            return None
        p = Path(path).resolve()
        root = self.link_root.resolve()
        if p.is_file() and root in p.parents:
            return _u(p.relative_to(root).as_posix())
        return None


# ---- inputs to frames -------------------------------------------------------------------------

def _frame(x, role: str):
    from localshade.io.exr import read_exr
    from localshade.io.frame import Frame
    if x is None:
        return None, None
    if isinstance(x, Frame):
        return x, None
    p = Path(os.fspath(x))
    f = read_exr(p)
    f.attributes.setdefault("source", str(p))
    return f, p


def _as_comparison_dict(cmp) -> dict | None:
    if cmp is None:
        return None
    if hasattr(cmp, "to_dict"):
        return cmp.to_dict()
    return dict(cmp)


# ---- page building -------------------------------------------------------------------------------

CSS = """
:root{--fg:#1d1f23;--mut:#5c6370;--bd:#d6d9de;--bg:#fff;--alt:#f5f6f8;--bad:#c0392b;--warn:#b9770e;--ok:#1e8449}
*{box-sizing:border-box}
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:var(--fg);background:var(--bg);margin:0;padding:0 24px 48px}
header{border-bottom:1px solid var(--bd);margin-bottom:16px;padding:12px 0}
h1{font-size:22px;margin:8px 0}h2{font-size:18px;margin:28px 0 8px}h3{font-size:15px;margin:18px 0 6px}
.mut{color:var(--mut)}.small{font-size:12px}
table{border-collapse:collapse;margin:6px 0 12px;font-variant-numeric:tabular-nums}
th,td{border:1px solid var(--bd);padding:3px 8px;text-align:left;vertical-align:top}
th{background:var(--alt);font-weight:600}td.n{text-align:right;font-family:ui-monospace,Menlo,Consolas,monospace}
tr.below td{color:var(--mut)}
.status{display:inline-block;border-radius:3px;padding:0 6px;font-size:12px;font-weight:700;color:#fff;background:var(--mut);vertical-align:middle}
.status.fail,.status.error{background:var(--bad)}.status.warn{background:var(--warn)}.status.pass,.status.ok{background:var(--ok)}
td.fail,td.error{color:var(--bad);font-weight:700}td.warn{color:var(--warn);font-weight:700}td.pass,td.ok{color:var(--ok)}
section.case{border-top:2px solid var(--bd);margin-top:28px}
.row{display:flex;flex-wrap:wrap;gap:14px;align-items:flex-start}
figure{margin:0}figcaption{font-size:12px;color:var(--mut);margin-bottom:3px}
img{max-width:100%;height:auto}img.px{image-rendering:pixelated;image-rendering:crisp-edges}
img.map{max-width:480px}
.case img.exp{display:none}
.case[data-exp="m2"] img.e-m2,.case[data-exp="0"] img.e-0,.case[data-exp="p2"] img.e-p2{display:block}
.controls{margin:8px 0;display:flex;gap:6px;align-items:center;flex-wrap:wrap}
button{font:inherit;font-size:12px;border:1px solid var(--bd);background:var(--alt);border-radius:3px;padding:2px 9px;cursor:pointer}
button.on{background:#2c3e50;color:#fff;border-color:#2c3e50}
.stack{position:relative;display:inline-block;cursor:pointer;line-height:0}
.stack .top{position:absolute;left:0;top:0;opacity:var(--mix,0)}
.compare label{font-size:12px;color:var(--mut);display:flex;gap:8px;align-items:center;margin-top:4px}
.plots{display:flex;flex-wrap:wrap;gap:16px}.plots figure{max-width:560px}
#broken{display:none;background:var(--bad);color:#fff;padding:6px 10px;margin:8px 0}
.error{background:#fdecea;border:1px solid var(--bad);padding:8px;white-space:pre-wrap}
a{color:#1f5fa8}
"""

JS = """
(function(){
  function setExp(c,e){c.dataset.exp=e;c.querySelectorAll('button[data-exp]').forEach(function(b){b.classList.toggle('on',b.dataset.exp===e);});}
  document.querySelectorAll('section.case').forEach(function(c){
    c.querySelectorAll('button[data-exp]').forEach(function(b){b.addEventListener('click',function(){setExp(c,b.dataset.exp);});});
    var s=c.querySelector('input.mix'),st=c.querySelector('.stack'),lab=c.querySelector('.mixlabel');
    if(!s||!st)return;
    function mix(){st.style.setProperty('--mix',s.value/100);if(lab)lab.textContent=(s.value>=50?'showing: reference':'showing: local')+' ('+s.value+'% reference)';}
    s.addEventListener('input',mix);
    st.addEventListener('click',function(){s.value=s.value>=50?0:100;mix();});
    mix();
  });
  function check(){
    var imgs=Array.prototype.slice.call(document.images);
    var bad=imgs.filter(function(i){return !(i.complete&&i.naturalWidth>0);});
    document.body.dataset.imagesTotal=String(imgs.length);
    document.body.dataset.imagesBroken=String(bad.length);
    document.body.dataset.imagesOk=bad.length===0?'true':'false';
    if(bad.length){var b=document.getElementById('broken');b.textContent=bad.length+' image(s) of this report failed to load';b.style.display='block';}
  }
  if(document.readyState==='complete')check();else window.addEventListener('load',check);
})();
"""


def _page(title: str, body: str) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">"
            f"<title>{_e(title)}</title><style>{CSS}</style></head>\n<body>\n"
            "<div id=\"broken\"></div>\n"
            f"{body}\n<footer class=\"mut small\"><p>localshade report, written "
            f"{_e(time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime()))}</p></footer>\n"
            f"<script>{JS}</script>\n</body></html>\n")


def _status_badge(status) -> str:
    if not status:
        return ""
    s = str(status)
    return f' <span class="status {_e(s.lower())}">{_e(s.upper())}</span>'


def _kv_table(rows: Iterable[tuple[str, Any]]) -> str:
    rows = list(rows)
    if not rows:
        return ""
    body = "".join(f"<tr><th>{_e(k)}</th><td>{_e(_fmt(v) if not isinstance(v, str) else v)}</td></tr>"
                   for k, v in rows)
    return f'<table class="info">{body}</table>'


def _metric_table(cmp: dict) -> str:
    """Rows (layer, metric): value, noise floor, ratio, which way is better, formula."""
    from localshade.measure import metrics as M
    nf = cmp.get("noise_floor") or {}
    formulas = cmp.get("formulas") or {}
    tables = [("beauty", cmp.get("metrics") or {}, nf.get("metrics") or {})]
    for lay, vals in (cmp.get("layers") or {}).items():
        tables.append((lay, vals, (nf.get("layers") or {}).get(lay, {})))
    has_nf = bool(nf)
    head = ("<tr><th>layer</th><th>metric</th><th>value</th>"
            + ("<th>noise floor</th><th title=\"for lower-is-better metrics\">value ÷ floor</th>" if has_nf else "")
            + "<th>better</th><th>formula</th></tr>")
    rows = []
    for lay, vals, nvals in tables:
        for m, v in vals.items():
            try:
                spec = M.spec(m)
                better, formula = spec.better, formulas.get(m, spec.formula)
            except ValueError:
                better, formula = "", formulas.get(m, "")
            x = number(v)
            cls = ""
            cells = f"<td>{_e(lay)}</td><td>{_e(m)}</td><td class=\"n\">{_e(_fmt(v))}</td>"
            if has_nf:
                f = number(nvals.get(m)) if m in nvals else math.nan
                ratio = (x / f if better == "lower" and math.isfinite(x) and math.isfinite(f) and f != 0
                         else math.nan)
                if math.isfinite(x) and math.isfinite(f):
                    if (better == "lower" and x <= f) or (better == "higher" and x >= f):
                        cls = ' class="below" title="within the noise floor: indistinguishable from reference noise"'
                cells += f"<td class=\"n\">{_e(_fmt(nvals.get(m)) if m in nvals else '—')}</td>" \
                         f"<td class=\"n\">{_e(_fmt(ratio))}</td>"
            cells += f"<td>{_e(better)}</td><td class=\"mut small\">{_e(formula)}</td>"
            rows.append(f"<tr{cls}>{cells}</tr>")
    notes = []
    mask = cmp.get("mask") or {}
    if mask:
        notes.append(f"{_fmt(mask.get('compared'))} of {_fmt(mask.get('pixels'))} pixels measured; "
                     f"{mask.get('rule', '')}")
    params = cmp.get("parameters") or {}
    if params:
        fl = params.get("flip") or {}
        bits = [f"relMSE ε = {_fmt(params.get('relmse_eps'))}", f"SMAPE ε = {_fmt(params.get('smape_eps'))}"]
        if fl:
            bits.append(f"FLIP exposures {_fmt(fl.get('start_exposure'))} … {_fmt(fl.get('stop_exposure'))}")
        notes.append("; ".join(bits))
    if has_nf:
        notes.append("noise floor: the same metric between two reference renders of different seeds; grey rows "
                     "are within it (a threshold there is meaningless)")
    note_html = "".join(f'<p class="mut small">{_e(n)}</p>' for n in notes)
    return f'<table class="metrics">{head}{"".join(rows)}</table>{note_html}'


_VERDICT_ORDER = ("status", "kind", "layer", "metric", "value", "op", "limit", "noise_floor", "note")


def _verdict_table(verdicts) -> str:
    rows = [_plain(v) for v in verdicts or []]
    if not rows:
        return ""
    cols = [c for c in _VERDICT_ORDER if any(c in r for r in rows)]
    cols += [c for r in rows for c in r if c not in cols and c not in _VERDICT_ORDER]
    cols = list(dict.fromkeys(cols))
    head = "".join(f"<th>{_e(c.replace('_', ' '))}</th>" for c in cols)
    body = []
    for r in rows:
        tds = []
        for c in cols:
            v = r.get(c)
            if c == "status":
                tds.append(f'<td class="{_e(str(v).lower())}">{_e(v)}</td>')
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                tds.append(f'<td class="n">{_e(_fmt(v))}</td>')
            else:
                tds.append(f"<td>{_e(_fmt(v) if not isinstance(v, str) else v)}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    return f'<h3>Limits</h3><table class="verdicts"><tr>{head}</tr>{"".join(body)}</table>'


def _ladder_html(ladder, assets: _Assets, rel_dir: str, title: str) -> str:
    if not ladder:
        return ""
    from localshade.study.plots import ladder_figure
    rungs = [r if isinstance(r, Mapping) else {"name": r.name, "change": r.change, "metrics": r.metrics}
             for r in ladder]
    keys = list(dict.fromkeys(k for r in rungs for k in (r.get("metrics") or {})))
    head = "<tr><th>rung</th><th>change</th>" + "".join(f"<th>{_e(k)}</th>" for k in keys) + \
           "<th>ΔrelMSE</th></tr>"
    body, prev = [], None
    for r in rungs:
        m = r.get("metrics") or {}
        rel = number(m.get("relmse"))
        d = "" if prev is None or not (math.isfinite(rel) and math.isfinite(prev)) else f"{rel - prev:+.3e}"
        body.append(f"<tr><td>{_e(r.get('name'))}</td><td>{_e(r.get('change', ''))}</td>"
                    + "".join(f'<td class="n">{_e(_fmt(m.get(k)))}</td>' for k in keys)
                    + f'<td class="n">{_e(d)}</td></tr>')
        prev = rel
    rel = f"{rel_dir}/ladder.png"
    fig = ladder_figure(rungs, title)
    with atomic.atomic_path(assets.path(rel)) as tmp:
        fig.savefig(tmp, format="png")
    return (f'<h3>Exactness ladder</h3><table class="ladder">{head}{"".join(body)}</table>'
            f'<figure><img src="{assets.url(rel)}" alt="ladder bars" class="map"></figure>')


def _display_width(w: int) -> int:
    if w < PREVIEW_MIN:
        return w * max(1, math.ceil(PREVIEW_MIN / w))
    return min(w, PREVIEW_MAX)


def _exr_link(assets: _Assets, frame, path, rel: str, label: str) -> str:
    """Link an EXR: in place inside ``link_root``, else copied (or written) into the folder."""
    url = assets.existing(path)
    if url is None:
        dst = assets.path(rel)
        if path is not None and Path(path).is_file():
            shutil.copyfile(path, dst)
        else:
            from localshade.io.exr import write_exr
            write_exr(dst, frame)
        url = assets.url(rel)
    return f'<a href="{url}">{_e(label)}</a>'


def _case_section(rec, index: int, assets: _Assets, *, rel_dir: str | None = None) -> str:
    """One case: images, controls, tables.  Writes its files under ``rel_dir`` (``case-NNN``)."""
    from localshade.measure import compare
    name = str(_get(rec, "name", f"case {index}"))
    anchor = f"case-{index:03d}"
    rel_dir = rel_dir or anchor
    status = _get(rec, "status")
    parts = [f'<section class="case" id="{_e(anchor)}" data-exp="0">',
             f"<h2>{_e(name)}{_status_badge(status)}</h2>"]
    desc = _get(rec, "description")
    if desc:
        parts.append(f"<p>{_e(desc)}</p>")
    info = _get(rec, "info") or {}
    parts.append(_kv_table(info.items() if isinstance(info, Mapping) else info))
    err = _get(rec, "error")
    if err:
        parts.append(f'<div class="error">{_e(err)}</div>')
    ref_in, loc_in = _get(rec, "reference"), _get(rec, "local")
    if loc_in is None:
        loc_in = _get(rec, "test")
    cmp_in = _get(rec, "comparison")
    nf_in = _get(rec, "noise_floor")
    try:
        ref, ref_path = _frame(ref_in, "reference")
        loc, loc_path = _frame(loc_in, "local")
        nf_frame = nf_path = None
        if nf_in is not None and not hasattr(nf_in, "to_dict") and not isinstance(nf_in, Mapping):
            nf_frame, nf_path = _frame(nf_in, "noise floor")
    except InputError as exc:
        parts.append(f'<div class="error">{_e(exc)}</div>')
        ref = loc = None
    cmp_obj = None
    if ref is not None and loc is not None:
        try:
            if cmp_in is None:
                cmp_obj = compare.compare_frames(ref, loc, noise_floor=nf_frame)
                cmp_in = cmp_obj
            elif not isinstance(cmp_in, Mapping):
                cmp_obj = cmp_in
            cmp = _as_comparison_dict(cmp_in)
            if not cmp.get("noise_floor") and nf_in is not None and (hasattr(nf_in, "to_dict")
                                                                     or isinstance(nf_in, Mapping)):
                cmp["noise_floor"] = _as_comparison_dict(nf_in)
            parts.append(_images(ref, loc, cmp, cmp_obj, assets, rel_dir))
            links = [_exr_link(assets, loc, loc_path, f"{rel_dir}/local.exr", "local.exr"),
                     _exr_link(assets, ref, ref_path, f"{rel_dir}/reference.exr", "reference.exr")]
            if nf_frame is not None:
                links.append(_exr_link(assets, nf_frame, nf_path, f"{rel_dir}/noise-floor.exr",
                                       "noise-floor reference.exr"))
            parts.append(f'<p class="small">EXR: {" · ".join(links)}</p>')
            parts.append("<h3>Metrics</h3>" + _metric_table(cmp))
        except (InputError, ValueError) as exc:
            parts.append(f'<div class="error">cannot compare: {_e(exc)}</div>')
    elif cmp_in is not None:
        parts.append("<h3>Metrics</h3>" + _metric_table(_as_comparison_dict(cmp_in)))
    parts.append(_verdict_table(_get(rec, "verdicts")))
    parts.append(_ladder_html(_get(rec, "ladder"), assets, rel_dir, f"ladder: {name}"))
    parts.append("</section>")
    return "\n".join(p for p in parts if p)


def _images(ref, loc, cmp: dict, cmp_obj, assets: _Assets, rel_dir: str) -> str:
    from localshade.measure import compare, metrics
    if ref.size != loc.size:
        raise InputError(None, f"local is {loc.size[0]}×{loc.size[1]} but reference is {ref.size[0]}×{ref.size[1]}")
    included = getattr(cmp_obj, "included", None)
    if included is None:
        included, _ = compare.build_mask(ref, loc)
    w, h = ref.size
    k = auto_exposure(ref.rgb, included if included.any() else None)
    dw = _display_width(w)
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


def _summary_table(cases: Sequence, cmps: Sequence[dict | None]) -> str:
    keys = ("relmse", "rmse", "psnr", "flip")
    head = "<tr><th>case</th><th>status</th>" + "".join(f"<th>{_e(k)}</th>" for k in keys) + \
           "<th>relMSE noise floor</th></tr>"
    rows = []
    for i, (rec, cmp) in enumerate(zip(cases, cmps), 1):
        st = _get(rec, "status") or ""
        m = (cmp or {}).get("metrics") or {}
        nf = ((cmp or {}).get("noise_floor") or {}).get("metrics") or {}
        rows.append(f'<tr><td><a href="#case-{i:03d}">{_e(_get(rec, "name", f"case {i}"))}</a></td>'
                    f'<td class="{_e(str(st).lower())}">{_e(st)}</td>'
                    + "".join(f'<td class="n">{_e(_fmt(m.get(k)))}</td>' for k in keys)
                    + f'<td class="n">{_e(_fmt(nf.get("relmse")))}</td></tr>')
    return f'<table class="summary">{head}{"".join(rows)}</table>'


# ---- entry points -----------------------------------------------------------------------------------

def _records(result) -> tuple[list, dict]:
    """Accept a list of records or an object with ``cases``/``records`` (and optional ``title``...)."""
    meta = {}
    if isinstance(result, (list, tuple)):
        return list(result), meta
    for attr in ("cases", "records", "results"):
        v = _get(result, attr)
        if v is not None and not isinstance(v, (str, bytes)):
            for k in ("title", "suite", "name", "status", "summary"):
                if _get(result, k) is not None:
                    meta[k] = _get(result, k)
            return list(v), meta
    return list(result), meta


def _build(out: Path, title: str, intro_html: str, cases: list) -> Path:
    out = Path(out)
    _check_report_target(out)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent if str(out.parent) else "."))
    try:
        assets = _Assets(staging)
        sections, cmps = [], []
        for i, rec in enumerate(cases, 1):
            sections.append(_case_section(rec, i, assets))
            c = _get(rec, "comparison")
            cmps.append(_as_comparison_dict(c) if c is not None else None)
        summary = _summary_table(cases, cmps) if len(cases) > 1 else ""
        body = (f"<header><h1>{_e(title)}</h1>{intro_html}</header>"
                + (f"<h2>Cases</h2>{summary}" if summary else "") + "\n".join(sections))
        (staging / "index.html").write_text(_page(title, body), encoding="utf-8")
        (staging / MARKER).write_text("localshade report\n", encoding="utf-8")
        os.chmod(staging, 0o755)
        publish_folder(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return out / "index.html"


def write_case_report(reference, local, out, *, name: str | None = None, noise_floor=None,
                      comparison=None, info: Mapping | None = None) -> Path:
    """A one-case report from two frames or EXR paths (reference first); returns ``out/index.html``."""
    if name is None:
        name = Path(os.fspath(local)).name if not hasattr(local, "channels") else "local vs reference"
    rows = dict(info or {})
    for role, x in (("reference", reference), ("local", local)):
        if not hasattr(x, "channels"):
            rows.setdefault(role, os.fspath(x))
    rec = CaseRecord(name=name, reference=reference, local=local, noise_floor=noise_floor, comparison=comparison,
                     info=rows)
    return _build(Path(out), f"localshade report: {name}", "", [rec])


def write_check_report(result, out_dir, *, title: str | None = None) -> Path:
    """The report of a ``localshade check`` run; returns ``out_dir/index.html``.

    ``result`` is a list of per-case records, or an object with a ``cases`` (or ``records``)
    attribute holding them (a ``title``/``suite``/``status`` attribute, when present, heads the
    page).  Each record is a :class:`CaseRecord`, a mapping or any object with these
    keys/attributes::

        name          str                                    required
        reference     Frame | EXR path                       the reference render
        local         Frame | EXR path  (or ``test``)         the local render
        comparison    Comparison | dict | None               computed here when None
        verdicts      [ {metric, limit, value, status,       limit rows; status "ok"/"pass",
                         layer?, kind?, op?, noise_floor?,    "fail", "warn"; extra keys become
                         note?}, ... ]                        columns
        noise_floor   Frame | EXR path | Comparison | None   second-seed reference or its comparison
        ladder        [Rung | {name, change, metrics}] | None
        status        "pass" | "fail" | "warn" | "error" | None
        description   str;  info  {key: value} rows;  error  str (case failed: message shown)

    The folder is replaced atomically (see the module notes).
    """
    cases, meta = _records(result)
    title = title or str(meta.get("title") or (f"localshade check: {meta['suite']}" if meta.get("suite")
                                               else "localshade check"))
    statuses = [str(_get(c, "status") or "").lower() for c in cases]
    counts = {s: statuses.count(s) for s in dict.fromkeys(statuses) if s}
    intro = _kv_table([("cases", len(cases))] + [(k, v) for k, v in counts.items()]
                      + ([("status", meta["status"])] if meta.get("status") is not None else []))
    return _build(Path(out_dir), title, intro, cases)


def write_study_report(res, out) -> Path:
    """``out/index.html`` for a :class:`~localshade.study.runner.StudyResult` (assets in ``out/report/``)."""
    from localshade.study.runner import _show_value
    out = Path(out)
    study = res.study
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        assets = _Assets(staging, prefix="report/", link_root=out)
        settings = [("study file", study.path.name), ("scenes", ", ".join(study.scene_labels)),
                    ("spp", study.spp if study.spp is not None else "scene's"),
                    ("seed", study.seed),
                    ("resolution", "x".join(map(str, study.resolution)) if study.resolution else "scene's"),
                    ("reference", f"Mitsuba {study.reference}"), ("preset", study.model),
                    ("metrics", ", ".join(study.metrics)),
                    ("grid", "; ".join(f"{a.key} = {', '.join(_show_value(v) for v in a.values)}"
                                       for a in study.axes) or "—"),
                    ("cells", f"{len(res.cells)} ({len(res.records)} finished: {res.rendered['cells']} rendered now, "
                              f"{res.resumed} resumed)"),
                    ("references rendered now", res.rendered["references"])]
        if res.failures:
            settings.append(("failures", len(res.failures)))
        links = [f'<a href="{_u(n)}">{_e(n)}</a>' for n in ("results.csv", "results.json", "study.json",
                                                           "failures.json") if (out / n).is_file()]
        parts = [f"<header><h1>{_e('study: ' + study.name)}</h1>",
                 f"<p>{_e(study.description)}</p>" if study.description else "",
                 _kv_table(settings), f'<p class="small">data: {" · ".join(links)}</p></header>']
        # ---- plots ----
        axis_plots = [p for p in res.plots if p["kind"] != "ladder"]
        if axis_plots:
            parts.append("<h2>Plots</h2><div class=\"plots\">" + "".join(
                f'<figure><figcaption>{_e(p["title"])}</figcaption><img src="{_u(p["path"])}" '
                f'alt="{_e(p["title"])}"></figure>' for p in axis_plots) + "</div>")
        # ---- table ----
        parts.append("<h2>Results</h2>" + _study_table(res))
        if res.failures:
            rows = "".join(f"<tr><td>{_e(f['task'])}</td><td>{_e(f['error'])}</td></tr>" for f in res.failures)
            parts.append(f"<h2>Failures</h2><table><tr><th>task</th><th>error</th></tr>{rows}</table>")
        # ---- ladders ----
        lad_plots = {p.get("ladder"): p for p in res.plots if p["kind"] == "ladder"}
        if res.ladders:
            parts.append("<h2>Exactness ladders</h2>")
            for i, lad in enumerate(res.ladders):
                params = ", ".join(f"${k}={v}" for k, v in (lad.get("params") or {}).items())
                parts.append(f"<h3>{_e(lad['scene'])} {_e(params)} shading={_e(lad['shading'])}</h3>")
                parts.append(_ladder_table(lad["rungs"]))
                if i in lad_plots:
                    parts.append(f'<figure><img class="map" src="{_u(lad_plots[i]["path"])}" '
                                 f'alt="ladder bars"></figure>')
        # ---- cells ----
        shown = _shown_cells(res)
        if shown:
            parts.append(f"<h2>Cells</h2><p class=\"mut small\">the first {len(shown)} finished cells "
                         f"(report_cases = {study.report_cases})</p>")
        for i, c in enumerate(shown, 1):
            rec = res.records[c.hash]
            local = out / rec["local_exr"] if rec.get("local_exr") else None
            refp = out / rec["reference_exr"]
            info = [("scene", c.scene_label)] + [(k, _show_value(v)) for k, v in c.values] + \
                   [(f"${k}", v) for k, v in c.params] + [("cell", c.hash[:12])]
            if local is None or not local.is_file() or not refp.is_file():
                case = CaseRecord(name=c.label, comparison=rec["comparison"], info=dict(info),
                                  error=None if local is not None else "save_images = false: no images kept")
            else:
                case = CaseRecord(name=c.label, reference=refp, local=local, comparison=rec["comparison"],
                                  info=dict(info))
            parts.append(_case_section(case, i, assets, rel_dir=f"cell-{c.hash[:12]}"))
        html_text = _page(f"localshade study: {study.name}", "\n".join(p for p in parts if p))
        (staging / MARKER).write_text("localshade report assets\n", encoding="utf-8")
        os.chmod(staging, 0o755)
        publish_folder(staging, out / "report")
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    atomic.write_text(out / "index.html", html_text)
    return out / "index.html"


def _shown_cells(res) -> list:
    """The finished cells that get image panels: unique by hash, in grid order, at most report_cases."""
    out, seen = [], set()
    for c in res.cells:
        if c.hash in res.records and c.hash not in seen:
            seen.add(c.hash)
            out.append(c)
    return out[: res.study.report_cases]


def _ladder_table(rungs) -> str:
    keys = list(dict.fromkeys(k for r in rungs for k in (r.get("metrics") or {})))
    head = "<tr><th>rung</th><th>change</th>" + "".join(f"<th>{_e(k)}</th>" for k in keys) + "</tr>"
    body = "".join(f"<tr><td>{_e(r.get('name'))}</td><td>{_e(r.get('change', ''))}</td>"
                   + "".join(f'<td class="n">{_e(_fmt((r.get("metrics") or {}).get(k)))}</td>' for k in keys)
                   + "</tr>" for r in rungs)
    return f'<table class="ladder">{head}{body}</table>'


def _study_table(res) -> str:
    """One row per cell (wide, for reading): axes, then each metric with its noise floor."""
    from localshade.study.runner import _show_value
    study = res.study
    head = "<tr><th>cell</th><th>scene</th>" + \
           "".join(f"<th>{_e(a.key)}</th>" for a in study.axes) + \
           "".join(f"<th>{_e(m)}</th><th class=\"mut\">floor</th>" for m in study.metrics) + "</tr>"
    shown = {c.hash: i for i, c in enumerate(_shown_cells(res), 1)}
    rows = []
    for c in res.cells:
        rec = res.records.get(c.hash)
        link = (f'<a href="#case-{shown[c.hash]:03d}">{_e(c.hash[:12])}</a>' if c.hash in shown
                else _e(c.hash[:12]))
        tds = [f"<td>{link}</td>", f"<td>{_e(c.scene_label)}</td>"]
        tds += [f"<td>{_e(_show_value(c.value(a.key)))}</td>" for a in study.axes]
        for m in study.metrics:
            if rec is None:
                tds.append('<td class="n">—</td><td class="n">—</td>')
                continue
            v = (rec.get("metrics") or {}).get(m)
            f = (rec.get("noise_floor") or {}).get(m)
            tds.append(f'<td class="n">{_e(_fmt(v))}</td><td class="n mut">{_e(_fmt(f))}</td>')
        rows.append("<tr>" + "".join(tds) + "</tr>")
    return (f'<table class="results">{head}{"".join(rows)}</table>'
            '<p class="mut small">beauty metrics; “floor”: the same metric between the reference and a second '
            'reference of another seed. The full tidy table (every layer) is results.csv.</p>')
