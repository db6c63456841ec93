"""The study's outputs for people: plots (:mod:`localshade.report.plots`) and the HTML page
(``DIR/index.html`` with assets in ``DIR/report/``) of a :class:`~localshade.study.runner.StudyResult`.
``localshade study`` calls :func:`write_study_outputs` after :func:`~localshade.study.runner.run_study`."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from localshade.io import atomic
from localshade.io.toml_schema import show_value
from localshade.report.folders import MARKER, Assets, clean_leftovers, publish_folder
from localshade.report.format import _e, _fmt, _kv_table, _u
from localshade.report.pages import CaseRecord, case_section, ladder_table, page
from localshade.report.plots import write_plots

__all__ = ["write_study_outputs", "write_study_report"]


def write_study_outputs(res, *, html: bool = True) -> Path | None:
    """Write the plots of ``res`` (``res.plots``) and, with ``html``, its report; return
    ``out/index.html`` (None without ``html``)."""
    res.plots = write_plots(res)
    return write_study_report(res, res.out) if html else None


def write_study_report(res, out) -> Path:
    """``out/index.html`` for a :class:`~localshade.study.runner.StudyResult` (assets in ``out/report/``)."""
    out = Path(out)
    study = res.study
    clean_leftovers(out, ".report-")
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        assets = Assets(staging, prefix="report/", link_root=out)
        settings = [("study file", study.path.name), ("scenes", ", ".join(study.scene_labels)),
                    ("spp", study.spp if study.spp is not None else "scene's"),
                    ("seed", study.seed),
                    ("resolution", "x".join(map(str, study.resolution)) if study.resolution else "scene's"),
                    ("reference", f"Mitsuba {study.reference}"),
                    ("preset", "grid axis" if any(a.key == "model" for a in study.axes) else study.model),
                    ("fixed [set]", ", ".join(f"{k} = {show_value(v)}" for k, v in study.fixed_set) or "—"),
                    ("fixed [params]", ", ".join(f"${k} = {show_value(v)}" for k, v in study.fixed_params) or "—"),
                    ("metrics", ", ".join(study.metrics)),
                    ("grid", "; ".join(f"{a.key} = {', '.join(show_value(v) for v in a.values)}"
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
                parts.append(ladder_table(lad["rungs"]))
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
            refp = out / rec["reference_exr"] if rec.get("reference_exr") else out / "missing"
            info = [("scene", c.scene_label)] + [(k, show_value(v)) for k, v in c.values] + \
                   [(f"${k}", v) for k, v in c.params] + [("cell", c.hash[:12])]
            if local is None or not local.is_file() or not refp.is_file():
                case = CaseRecord(name=c.label, comparison=rec["comparison"], info=dict(info),
                                  error=None if local is not None else "save_images = false: no images kept")
            else:
                case = CaseRecord(name=c.label, reference=refp, local=local, comparison=rec["comparison"],
                                  info=dict(info))
            parts.append(case_section(case, i, assets, rel_dir=f"cell-{c.hash[:12]}"))
        html_text = page(f"localshade study: {study.name}", "\n".join(p for p in parts if p))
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


def _study_table(res) -> str:
    """One row per cell (wide, for reading): axes, then each metric with its noise floor."""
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
        tds += [f"<td>{_e(show_value(c.value(a.key)))}</td>" for a in study.axes]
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
