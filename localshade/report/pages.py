"""Report page building: the record a case is given as (:class:`CaseRecord`), the page frame (CSS,
JS), and one case's section — images, compare view, metric table with noise floors, limits,
departures, ladder, EXR links."""
from __future__ import annotations

import dataclasses
import math
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from localshade.errors import InputError
from localshade.io import atomic
from localshade.io.jsonio import number
from localshade.report.folders import Assets
from localshade.report.format import _e, _fmt, _kv_table, _status_badge
from localshade.report.images import images_html
from localshade.report.layers import layers_html, objects_html

__all__ = ["CaseRecord", "case_section", "summary_table", "violated_limits", "page", "as_comparison_dict",
           "ladder_table"]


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
    departures : list of str
        The local model's named departures from the scene (``docs/design.md`` §6), listed.
    compared : Comparison, optional
        The in-memory :class:`~localshade.measure.compare.Comparison` (its mask and FLIP map are
        drawn as they are, not recomputed); preferred over ``comparison``.
    objects : dict, optional
        Error by object (:func:`localshade.measure.objects.error_by_object`), shown as a table.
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
    departures: list = field(default_factory=list)
    compared: Any = None
    objects: dict | None = None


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


def as_comparison_dict(cmp) -> dict | None:
    if cmp is None:
        return None
    if hasattr(cmp, "to_dict"):
        return cmp.to_dict()
    return dict(cmp)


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
[hidden]{display:none!important}
"""

JS = """
(function(){
  function setExp(c,e){c.dataset.exp=e;c.querySelectorAll('button[data-exp]').forEach(function(b){b.classList.toggle('on',b.dataset.exp===e);});}
  document.querySelectorAll('.layers').forEach(function(l){
    l.querySelectorAll('button[data-layer]').forEach(function(b){b.addEventListener('click',function(){
      l.querySelectorAll('button[data-layer]').forEach(function(x){x.classList.toggle('on',x===b);});
      l.querySelectorAll('div.layer').forEach(function(d){d.hidden=d.dataset.layer!==b.dataset.layer;});
    });});
  });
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


def page(title: str, body: str) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">"
            f"<title>{_e(title)}</title><style>{CSS}</style></head>\n<body>\n"
            "<div id=\"broken\"></div>\n"
            f"{body}\n<footer class=\"mut small\"><p>localshade report, written "
            f"{_e(time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime()))}</p></footer>\n"
            f"<script>{JS}</script>\n</body></html>\n")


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


def ladder_table(ladder) -> str:
    """The exactness ladder as a table: rung, change, each metric, and the relMSE step ΔrelMSE."""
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
    return f'<table class="ladder">{head}{"".join(body)}</table>'


def _ladder_html(ladder, assets: Assets, rel_dir: str, title: str) -> str:
    if not ladder:
        return ""
    from localshade.report.plots import ladder_figure
    rungs = [r if isinstance(r, Mapping) else {"name": r.name, "change": r.change, "metrics": r.metrics}
             for r in ladder]
    rel = f"{rel_dir}/ladder.png"
    fig = ladder_figure(rungs, title)
    with atomic.atomic_path(assets.path(rel)) as tmp:
        fig.savefig(tmp, format="png")
    return (f'<h3>Exactness ladder</h3>{ladder_table(rungs)}'
            f'<figure><img src="{assets.url(rel)}" alt="ladder bars" class="map"></figure>')


def _exr_link(assets: Assets, frame, path, rel: str, label: str) -> str:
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


def case_section(rec, index: int, assets: Assets, *, rel_dir: str | None = None) -> str:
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
    cmp_in = _get(rec, "compared")            # the in-memory Comparison (mask, FLIP map) when given
    if cmp_in is None:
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
            cmp = as_comparison_dict(cmp_in)
            if not cmp.get("noise_floor") and nf_in is not None and (hasattr(nf_in, "to_dict")
                                                                     or isinstance(nf_in, Mapping)):
                cmp["noise_floor"] = as_comparison_dict(nf_in)
            parts.append(images_html(ref, loc, cmp, cmp_obj, assets, rel_dir))
            parts.append(layers_html(ref, loc, assets, rel_dir, mask=getattr(cmp_obj, "included", None)))
            links = [_exr_link(assets, loc, loc_path, f"{rel_dir}/local.exr", "local.exr"),
                     _exr_link(assets, ref, ref_path, f"{rel_dir}/reference.exr", "reference.exr")]
            if nf_frame is not None:
                links.append(_exr_link(assets, nf_frame, nf_path, f"{rel_dir}/noise-floor.exr",
                                       "noise-floor reference.exr"))
            parts.append(f'<p class="small">EXR: {" · ".join(links)}</p>')
            parts.append("<h3>Metrics</h3>" + _metric_table(cmp))
            parts.append(objects_html(_get(rec, "objects")))
        except (InputError, ValueError) as exc:
            parts.append(f'<div class="error">cannot compare: {_e(exc)}</div>')
    elif cmp_in is not None:
        parts.append("<h3>Metrics</h3>" + _metric_table(as_comparison_dict(cmp_in)))
    parts.append(_verdict_table(_get(rec, "verdicts")))
    departures = _get(rec, "departures") or []
    if departures:
        parts.append("<h3>Departures</h3><ul class=\"departures\">"
                     + "".join(f"<li>{_e(d)}</li>" for d in departures) + "</ul>")
    parts.append(_ladder_html(_get(rec, "ladder"), assets, rel_dir, f"ladder: {name}"))
    parts.append("</section>")
    return "\n".join(p for p in parts if p)


def violated_limits(verdicts) -> list[str]:
    """``relmse 0.657 > 0.01 (65.7×)``, ``psnr 31.2 < 40 (8.8 dB short) (warn)``: each violated
    limit with its value and by how much (× the limit for maxima, dB short for PSNR)."""
    out = []
    for v in verdicts or []:
        v = _plain(v)
        st = str(v.get("status", "")).lower()
        if st not in ("fail", "warn"):
            continue
        name = str(v.get("metric", "?"))
        layer = v.get("layer")
        name = name if layer in (None, "", "beauty") else f"{layer}.{name}"
        val, lim = number(v.get("value")), number(v.get("limit"))
        higher = v.get("op") == ">="
        by = ""
        if math.isfinite(val) and math.isfinite(lim):
            if higher:
                by = f" ({_fmt(lim - val)} dB short)" if name.endswith("psnr") else f" ({_fmt(lim - val)} short)"
            elif lim > 0:
                by = f" ({val / lim:.3g}×)"
        kind = " (warn)" if v.get("kind") == "warn" or st == "warn" else ""
        out.append(f"{name} {_fmt(v.get('value'))} {'<' if higher else '>'} {_fmt(v.get('limit'))}{by}{kind}")
    return out


def summary_table(cases: Sequence, cmps: Sequence[dict | None]) -> str:
    keys = ("relmse", "rmse", "psnr", "flip")
    head = "<tr><th>case</th><th>status</th>" + "".join(f"<th>{_e(k)}</th>" for k in keys) + \
           "<th>relMSE noise floor</th><th>violated limits (by how much)</th></tr>"
    rows = []
    for i, (rec, cmp) in enumerate(zip(cases, cmps), 1):
        st = _get(rec, "status") or ""
        m = (cmp or {}).get("metrics") or {}
        nf = ((cmp or {}).get("noise_floor") or {}).get("metrics") or {}
        rows.append(f'<tr><td><a href="#case-{i:03d}">{_e(_get(rec, "name", f"case {i}"))}</a></td>'
                    f'<td class="{_e(str(st).lower())}">{_e(st)}</td>'
                    + "".join(f'<td class="n">{_e(_fmt(m.get(k)))}</td>' for k in keys)
                    + f'<td class="n">{_e(_fmt(nf.get("relmse")))}</td>'
                    + f'<td>{"<br>".join(_e(x) for x in violated_limits(_get(rec, "verdicts"))) or "—"}</td></tr>')
    return f'<table class="summary">{head}{"".join(rows)}</table>'
