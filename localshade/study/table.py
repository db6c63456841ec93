"""The study's tidy table: one row per cell × layer × metric (:func:`tidy_rows`), written as
``results.csv`` (:func:`csv_text`) and ``results.json``; columns in :func:`columns`."""
from __future__ import annotations

import csv
import io
import math
from typing import Mapping

from localshade.io.jsonio import number
from localshade.io.toml_schema import show_value
from localshade.study.grid import Cell, Study

__all__ = ["tidy_rows", "columns", "csv_text"]


def tidy_rows(study: Study, cells: list[Cell], records: Mapping[str, dict]) -> list[dict]:
    """The tidy table: one row per cell × layer × metric (see the module docstring)."""
    from localshade.measure import metrics as M
    rows = []
    for cell in cells:
        rec = records.get(cell.hash)
        if rec is None:
            continue
        versions = [("mapped", rec["comparison"])]
        if study.fit:
            versions.append(("fitted", rec.get("fitted_comparison") or {}))
        for parameters, cmp in versions:
            nf = cmp.get("noise_floor") or rec["comparison"].get("noise_floor") or {}
            layer_tables = [("beauty", cmp.get("metrics", {}), nf.get("metrics", {}))]
            for lay, vals in cmp.get("layers", {}).items():
                layer_tables.append((lay, vals, (nf.get("layers") or {}).get(lay, {})))
            for lay, vals, nvals in layer_tables:
                for m in study.metrics:
                    if m not in vals:
                        continue
                    row = {"study": study.name, "cell": cell.hash[:12], "scene": cell.scene_label}
                    for a in study.axes:
                        row[a.key] = show_value(cell.value(a.key)) if isinstance(cell.value(a.key), list) \
                            else cell.value(a.key)
                    if study.fit:
                        row["parameters"] = parameters
                    row.update({"layer": lay, "metric": m, "value": number(vals[m]),
                                "noise_floor": number(nvals[m]) if m in nvals else None,
                                "better": M.spec(m).better})
                    rows.append(row)
    return rows


def columns(study: Study) -> list[str]:
    fitted = ["parameters"] if study.fit else []    # "mapped" or "fitted" (fit = true)
    return (["study", "cell", "scene"] + [a.key for a in study.axes] + fitted
            + ["layer", "metric", "value", "noise_floor", "better"])


def csv_text(study: Study, rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns(study), lineterminator="\n")
    w.writeheader()
    for r in rows:
        out = {}
        for k, v in r.items():
            if isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, float):
                v = repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
            elif v is None:
                v = ""
            out[k] = v
        w.writerow(out)
    return buf.getvalue()
