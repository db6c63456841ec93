"""Plots of a study's results (matplotlib Agg, no global pyplot state).

:func:`write_plots` writes, into ``DIR/plots/`` (staged in a temporary sibling folder and renamed
into place, so a reader never sees half a set):

* for every **numeric grid axis** X (all values numbers, at least two distinct) and every study
  metric M: ``<M>_vs_<X>.png`` — M of the beauty against X, one line per combination of the other
  axes' values (and scenes), at most :data:`MAX_PLOT_LINES` lines (the title says
  how many were left out); a grey dashed line is the noise floor (the worst over the lines shown:
  values below it are indistinguishable from reference noise).  The x axis is logarithmic when all
  values are > 0 and span a factor ≥ 8 (tessellation 8 … 128, exponents 1 … 1000), the y axis
  when all values are > 0 and span a factor ≥ 100 (PSNR stays linear);
* when the grid has **no numeric axis**: ``<M>_by_cell.png`` — horizontal bars, one per cell (at
  most :data:`MAX_BARS`), noise floor as grey ticks;
* with ``ladder = true``: ``ladder_NN.png`` — relMSE of each rung as bars (log scale), the drop
  from one bar to the next is what that term of the local model costs.
"""
from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import numpy as np

from localshade.io.toml_schema import show_value
from localshade.report.folders import publish_folder
from localshade.study.grid import as_number

__all__ = ["write_plots", "ladder_figure", "slug", "MAX_PLOT_LINES", "MAX_BARS"]

#: At most this many lines in one axis plot (the title says how many were left out).
MAX_PLOT_LINES = 8
#: At most this many bars in a by-cell bar plot.
MAX_BARS = 40

#: A noise floor more than this factor below every plotted value is stated, not drawn.
FLOOR_FAR = 1e3


def slug(text: str, limit: int = 40) -> str:
    """A file-name-safe version of ``text`` ([A-Za-z0-9_-])."""
    s = re.sub(r"[^A-Za-z0-9_-]+", "-", str(text)).strip("-")
    return (s or "x")[:limit]


def _floor_note(worst: float) -> str:
    if worst == 0:
        return "noise floor 0 (a deterministic reference; not drawn)"
    return f"noise floor ≤ {worst:.2g} (far below the values; not drawn)"


def _figure(w=6.4, h=4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _label(cell, keys) -> str:
    parts = []
    for k in keys:
        v = cell.scene_label if k == "scene" else cell.value(k)
        parts.append(f"{Path(v).stem if k == 'scene' else k}={show_value(v)}" if k != "scene"
                     else Path(str(v)).stem)
    return ", ".join(parts)


def _metric_value(rec, metric, key="metrics"):
    from localshade.io.jsonio import number as _num
    table = rec.get(key) or {}
    return _num(table.get(metric)) if metric in table else math.nan


def _constants(study) -> str:
    parts = [f"{a.key}={show_value(a.values[0])}" for a in study.axes if len(a.values) == 1]
    if len(study.scenes) == 1:
        parts.insert(0, Path(study.scene_labels[0]).name)
    return ", ".join(parts)


def write_plots(res) -> list[dict]:
    """Write every plot of ``res`` (a :class:`~localshade.study.runner.StudyResult`); return
    ``[{"path": "plots/…png", "title": str, "kind": "axis" | "bars" | "ladder"}]``."""
    out = Path(res.out)
    staging = Path(tempfile.mkdtemp(prefix=".plots-", dir=out))
    try:
        made = _axis_plots(res, staging) or _bar_plots(res, staging)
        made += _ladder_plots(res, staging)
    except BaseException:
        import shutil
        shutil.rmtree(staging, ignore_errors=True)
        raise
    publish_folder(staging, out / "plots")
    return made


def _axis_plots(res, folder: Path) -> list[dict]:
    from localshade.measure import metrics as M
    study = res.study
    made = []
    numeric = [a for a in study.axes if a.numeric]
    for ax_ in numeric:
        others = (["scene"] if len(study.scenes) > 1 else []) + \
                 [a.key for a in study.axes if a is not ax_ and len(a.values) > 1]
        groups: dict = {}
        for c in res.cells:
            rec = res.records.get(c.hash)
            if rec is None:
                continue
            gk = tuple(str(c.scene_label) if k == "scene" else repr(c.value(k)) for k in others)
            groups.setdefault(gk, (c, []))[1].append((float(_as_x(c.value(ax_.key))), rec))
        if not groups:
            continue
        for m in study.metrics:
            spec = M.spec(m)
            fig = _figure()
            ax = fig.add_subplot()
            shown = list(groups.items())[:MAX_PLOT_LINES]
            floor: dict = {}
            all_x, all_y = [], []
            for _, (c0, pts) in shown:
                pts = sorted(pts, key=lambda p: p[0])
                xs = np.array([p[0] for p in pts])
                ys = np.array([_metric_value(r, m) for _, r in pts])
                ok = np.isfinite(ys)
                if not ok.any():
                    continue
                ax.plot(xs[ok], ys[ok], marker="o", ms=4, lw=1.5, label=_label(c0, others) or study.name)
                all_x += list(xs[ok])
                all_y += list(ys[ok])
                for x, r in pts:
                    nf = _metric_value(r, m, "noise_floor")
                    if math.isfinite(nf):
                        worst = max if spec.better == "lower" else min
                        floor[x] = worst(floor.get(x, nf), nf)
            note = ""
            if floor:
                fx = sorted(floor)
                fy = [floor[x] for x in fx]
                far = (all_y and spec.better == "lower" and min(all_y) > 0
                       and max(fy) < min(all_y) / FLOOR_FAR)
                if far:  # drawing it would squash the data into one decade: say it instead
                    note = _floor_note(max(fy))
                else:
                    ax.plot(fx, fy, ls="--", color="0.5", lw=1, label="noise floor (worst over lines)")
                    all_y += fy
            if all_x and min(all_x) > 0 and max(all_x) / min(all_x) >= 8:  # e.g. 8 … 128 segments
                ax.set_xscale("log")
            if m != "psnr" and all_y and min(all_y) > 0 and max(all_y) / min(all_y) >= 100:
                ax.set_yscale("log")
            ax.set_xlabel(ax_.key)
            ax.set_ylabel(f"{m}  ({spec.better} is better)")
            title = f"{study.name}: {m} of the beauty vs {ax_.key}"
            const = _constants(study)
            if const:
                title += f"\n{const}"
            if len(groups) > len(shown):
                title += f"\n{len(shown)} of {len(groups)} lines shown"
            if note:
                title += f"\n{note}"
            ax.set_title(title, fontsize=9)
            ax.grid(True, alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
            name = f"{slug(m)}_vs_{slug(ax_.key)}.png"
            fig.savefig(folder / name, format="png")
            made.append({"path": f"plots/{name}", "title": f"{m} vs {ax_.key}", "kind": "axis"})
    return made


def _as_x(v) -> float:
    x = as_number(v)
    return math.nan if x is None else x


def _bar_plots(res, folder: Path) -> list[dict]:
    from localshade.measure import metrics as M
    study = res.study
    keys = (["scene"] if len(study.scenes) > 1 else []) + [a.key for a in study.axes if len(a.values) > 1]
    done = [(c, res.records[c.hash]) for c in res.cells if c.hash in res.records][:MAX_BARS]
    total = sum(1 for c in res.cells if c.hash in res.records)
    if not done:
        return []
    made = []
    for m in study.metrics:
        spec = M.spec(m)
        labels = [_label(c, keys) or Path(c.scene_label).stem for c, _ in done]
        vals = np.array([_metric_value(r, m) for _, r in done])
        floors = np.array([_metric_value(r, m, "noise_floor") for _, r in done])
        fig = _figure(6.4, max(2.0, 0.35 * len(done) + 1.2))
        ax = fig.add_subplot()
        y = np.arange(len(done))
        ax.barh(y, np.where(np.isfinite(vals), vals, 0.0), color="C0")
        ok = np.isfinite(floors)
        fin_v = vals[np.isfinite(vals) & (vals > 0)]
        note = ""
        if ok.any() and spec.better == "lower" and fin_v.size and floors[ok].max() < fin_v.min() / FLOOR_FAR:
            note = _floor_note(floors[ok].max())
        elif ok.any():
            ax.scatter(floors[ok], y[ok], marker="|", s=200, color="0.4", label="noise floor", zorder=3)
            ax.legend(fontsize=7)
        ax.set_yticks(y, labels, fontsize=7)
        ax.invert_yaxis()
        fin = vals[np.isfinite(vals)]
        if m != "psnr" and fin.size and fin.min() > 0 and fin.max() / fin.min() >= 100:
            ax.set_xscale("log")
        ax.set_xlabel(f"{m}  ({spec.better} is better)")
        title = f"{study.name}: {m} of the beauty per cell"
        const = _constants(study)
        if const:
            title += f"\n{const}"
        if total > len(done):
            title += f"\n{len(done)} of {total} cells shown"
        if note:
            title += f"\n{note}"
        ax.set_title(title, fontsize=9)
        ax.grid(True, axis="x", alpha=0.3)
        name = f"{slug(m)}_by_cell.png"
        fig.savefig(folder / name, format="png")
        made.append({"path": f"plots/{name}", "title": f"{m} per cell", "kind": "bars"})
    return made


def ladder_figure(rungs, title: str):
    """Bars of the beauty relMSE of each rung (log scale); ``rungs`` are dicts ``{name, metrics}``
    or :class:`~localshade.measure.ladder.Rung` objects.  Returns the matplotlib Figure."""
    from localshade.measure.ladder import EXACT_RELMSE
    from localshade.io.jsonio import number as _num
    names = [r["name"] if isinstance(r, dict) else r.name for r in rungs]
    vals = np.array([_num((r["metrics"] if isinstance(r, dict) else r.metrics).get("relmse")) for r in rungs])
    fig = _figure(6.4, max(2.2, 0.4 * len(rungs) + 1.2))
    ax = fig.add_subplot()
    y = np.arange(len(rungs))
    shown = np.where(np.isfinite(vals) & (vals > 0), vals, np.nan)
    low = float(np.nanmin(shown)) * 0.5 if np.isfinite(shown).any() else 1e-12
    low = min(low, EXACT_RELMSE * 0.5)
    bars = np.where(np.isfinite(shown), shown, low)
    ax.barh(y, bars, color=["C3"] + ["C0"] * (len(rungs) - 1))
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.axvline(EXACT_RELMSE, ls="--", color="0.5", lw=1, label=f"exact (relMSE ≤ {EXACT_RELMSE:g})")
    for yy, v in zip(y, vals):
        ax.annotate(f"{v:.3g}", (bars[yy], yy), xytext=(3, 0), textcoords="offset points", va="center",
                    fontsize=7)
    ax.set_title(title + "\nrelMSE of the beauty; each rung adds one physical term", fontsize=9)
    ax.set_xlabel("relMSE (lower is better)")
    ax.legend(fontsize=7, loc="lower left")
    return fig


def _ladder_plots(res, folder: Path) -> list[dict]:
    made = []
    for i, lad in enumerate(res.ladders):
        params = ", ".join(f"${k}={v}" for k, v in lad.get("params", {}).items())
        title = f"ladder: {Path(lad['scene']).name} {params} shading={lad['shading']}"
        fig = ladder_figure(lad["rungs"], title)
        name = f"ladder_{i:02d}.png"
        fig.savefig(folder / name, format="png")
        made.append({"path": f"plots/{name}", "title": title, "kind": "ladder", "ladder": i})
    return made
