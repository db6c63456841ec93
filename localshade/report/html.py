r"""Static HTML reports: a folder a person opens in a browser, with nothing fetched from anywhere.

Three entry points build the same kind of page:

* :func:`write_case_report` — one reference/test pair (``localshade report REF.exr TEST.exr``);
* :func:`write_check_report` — every case of a ``localshade check`` run (``check --report DIR``),
  from the in-memory results (frames, masks, FLIP maps of each case's Comparison): nothing is
  read back from a scratch folder;
* :func:`localshade.report.study.write_study_report` — a study's plots, table and first cells.

Modules: :mod:`~localshade.report.pages` (records, sections), :mod:`~localshade.report.images`
(previews, error maps), :mod:`~localshade.report.format` (escaping, numbers),
:mod:`~localshade.report.folders` (atomic folders), :mod:`~localshade.report.plots` (study plots).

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
:data:`~localshade.report.folders.MARKER`), never an arbitrary folder.  A study report's assets
are the folder ``DIR/report/`` (same rule); ``DIR/index.html`` is then written atomically.
Staging folders a killed writer left (``.report-*``) are removed by the next study report.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Mapping

from localshade.report.folders import MARKER, Assets, check_report_target, publish_folder
from localshade.report.format import _e, _kv_table
from localshade.report.images import auto_exposure, tonemap
from localshade.report.pages import CaseRecord, _get, as_comparison_dict, case_section, page, summary_table

__all__ = ["CaseRecord", "write_case_report", "write_check_report", "publish_folder", "tonemap",
           "auto_exposure", "MARKER"]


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
    check_report_target(out)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent if str(out.parent) else "."))
    try:
        assets = Assets(staging)
        sections, cmps = [], []
        for i, rec in enumerate(cases, 1):
            sections.append(case_section(rec, i, assets))
            c = _get(rec, "compared")
            c = c if c is not None else _get(rec, "comparison")
            cmps.append(as_comparison_dict(c) if c is not None else None)
        summary = summary_table(cases, cmps) if len(cases) > 1 else ""
        body = (f"<header><h1>{_e(title)}</h1>{intro_html}</header>"
                + (f"<h2>Cases</h2>{summary}" if summary else "") + "\n".join(sections))
        (staging / "index.html").write_text(page(title, body), encoding="utf-8")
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
        compared      Comparison | None                      in memory: its mask and FLIP map are used
        comparison    Comparison | dict | None               computed here when both are None
        departures    [str]                                  the local model's departures, listed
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
