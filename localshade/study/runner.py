"""Run (or resume) a study into a folder: :func:`run_study` expands the grid, keeps what is already
done, renders the rest (:mod:`localshade.study.schedulers`), stores it
(:mod:`localshade.study.store`) and writes the tidy table (:mod:`localshade.study.table`).  The
plots and the HTML report are the report's (:func:`localshade.report.study.write_study_outputs`,
which the CLI calls): this package never imports :mod:`localshade.report`.
"""
from __future__ import annotations

import os
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from localshade.errors import InputError
from localshade.io import atomic
from localshade.io.jsonio import dumps
from localshade.study.grid import FORMAT, Cell, Study, _digest, expand
from localshade.study.schedulers import Handlers, dask_client, run_dask, run_local
from localshade.study.store import StudyStore, read_record
from localshade.study.table import columns, csv_text, tidy_rows

__all__ = ["StudyResult", "run_study", "LADDER_SHADINGS"]

LADDER_SHADINGS = ("flat", "gouraud", "phong")


@dataclass
class StudyResult:
    """What :func:`run_study` did and found."""

    study: Study
    out: Path
    cells: list                      # Cell, in grid order
    records: dict                    # hash -> cell record (dict, as in cells/<hash>.json)
    ladders: list = field(default_factory=list)   # ladder records
    failures: list = field(default_factory=list)  # {"task", "hash", "error", "traceback"}
    rendered: dict = field(default_factory=lambda: {"references": 0, "cells": 0, "ladders": 0})
    resumed: int = 0
    rows: list = field(default_factory=list)
    plots: list = field(default_factory=list)     # paths relative to out (written by the report)
    report: Path | None = None
    total: int = 0                   # render tasks this run had to do


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(out, "--out must be a folder, and this is a file")
    if out.is_dir() and any(out.iterdir()) and not (out / "study.json").is_file():
        raise InputError(out, "exists and is not a localshade study folder (no study.json); choose a new or "
                              "empty folder")
    if not out.parent.is_dir():
        raise InputError(out, f"cannot create: folder '{out.parent}' does not exist")
    if not os.access(out.parent, os.W_OK) or (out.is_dir() and not os.access(out, os.W_OK)):
        raise InputError(out, "cannot write: the folder is not writable")


def _ladder_specs(study: Study, cells: list[Cell], variant) -> list[dict]:
    shadings = [v for a in study.axes if a.key in ("shading", "set.shading") for v in a.values]
    shadings = [s for s in shadings if s in LADDER_SHADINGS] or ["phong"]
    specs, seen = [], set()
    for c in cells:
        for s in shadings:
            h = _digest({"format": FORMAT, "kind": "ladder", "reference": c.reference_key, "shading": s,
                         "unsupported": study.unsupported})
            if h not in seen:
                seen.add(h)
                specs.append({"hash": h, "reference_key": c.reference_key, "cell": c, "request": c.request,
                              "unsupported": study.unsupported, "shading": s, "variant": variant})
    return specs


def run_study(study: Study, out: str | os.PathLike, *, jobs: int = 1, scheduler=None, resume: bool = True,
              progress=False, cache: str | os.PathLike | None = None, report=None) -> StudyResult:
    """Run (or resume) ``study`` into the folder ``out``; return a :class:`StudyResult`.

    ``progress``: True for a bar (tqdm), or a callable ``progress(name, verdict, seconds, done,
    total)`` called once per finished task (reference, cell or ladder; verdict ``done`` or
    ``failed``), e.g. the CLI's progress lines in a CI log.
    ``scheduler`` is a Dask scheduler address (``"tcp://host:8786"``) or a ``distributed.Client``;
    it is reached before anything is written.  ``cache``: the reference cache folder (None:
    ``out/references``).  ``resume=False`` recomputes every cell and reference.  ``report``: a
    callable ``report(result)`` run after the tables (the CLI passes the report writer); False or
    None: none.  Raises :class:`InputError` after writing everything when some task failed
    (listed in ``failures.json``), naming the first failure.
    """
    out = Path(out)
    _check_out(out)
    if jobs < 1:
        raise InputError("--jobs", f"must be >= 1, got {jobs}")
    cells = expand(study)
    client = None
    if scheduler is not None:
        client = dask_client(scheduler) if not hasattr(scheduler, "submit") else scheduler
    try:
        res = _run(study, out, cells, jobs, client, resume, progress, cache)
    finally:
        if client is not None and client is not scheduler:
            client.close()
    if report:
        res.report = report(res)
    if res.failures:
        first = res.failures[0]
        raise InputError(study.path, f"{len(res.failures)} of {res.total} render task(s) failed "
                                     f"(listed in {out / 'failures.json'}); first: {first['task']}: {first['error']}")
    return res


def _run(study: Study, out: Path, cells: list[Cell], jobs, client, resume, progress, cache) -> StudyResult:
    for sub in ("cells", "ladders"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    store = StudyStore(out, cache)
    atomic.write_text(out / "study.json", dumps({"format": FORMAT, "study": study.settings(), "cells": [
        {"hash": c.hash, "reference_key": c.reference_key, "scene": c.scene_label,
         "values": {k: v for k, v in c.values}, "params": dict(c.params)} for c in cells]}))
    res = StudyResult(study=study, out=out, cells=cells, records={})
    variant = os.environ.get("LOCALSHADE_VARIANT") or None

    # ---- what is already done ------------------------------------------------------------------
    unique: dict[str, Cell] = {}
    for c in cells:
        unique.setdefault(c.hash, c)
    pending: list[Cell] = []
    for h, c in unique.items():
        rec = read_record(store.cell_path(h), h) if resume else None
        if rec is not None:
            res.records[h] = rec
            res.resumed += 1
        else:
            pending.append(c)
    ladder_specs = _ladder_specs(study, cells, variant) if study.ladder else []
    pending_ladders = []
    for spec in ladder_specs:
        rec = read_record(store.ladder_path(spec["hash"]), spec["hash"]) if resume else None
        if rec is not None:
            res.ladders.append(rec)
        else:
            pending_ladders.append(spec)
    need_refs: dict[str, Cell] = {}
    for c in pending:
        need_refs.setdefault(c.reference_key, c)
    for spec in pending_ladders:
        need_refs.setdefault(spec["reference_key"], spec["cell"])
    ref_specs, ref_on_disk = {}, {}
    for key, c in need_refs.items():
        if not resume:
            store.forget_references(c.request)
        stored = store.stored_references(c.request, study.noise_floor)
        if stored is not None:
            ref_on_disk[key] = stored
        else:
            ref_specs[key] = {"key": key, "request": c.request, "noise": study.noise_floor, "variant": variant}

    def cell_spec(c: Cell) -> dict:
        return {"hash": c.hash, "request": c.request, "model": c.model, "unsupported": study.unsupported,
                "layers": list(study.layers), "variant": variant, "fit": {} if study.fit else None}

    # ---- run ------------------------------------------------------------------------------------
    res.total = len(ref_specs) + len(pending) + len(pending_ladders)
    from tqdm import tqdm
    bar = tqdm(total=res.total, desc=study.name, unit="render", leave=False,
               disable=progress is not True or res.total == 0)
    report_task = progress if callable(progress) else None
    finished = [0]

    def told(name: str, verdict: str, result) -> None:
        finished[0] += 1
        if report_task is not None:
            sec = result.get("seconds") if isinstance(result, dict) else None
            sec = sum(sec.values()) if isinstance(sec, dict) else sec
            report_task(name, verdict, float(sec or 0.0), finished[0], res.total)
    cells_by_ref: dict[str, list[Cell]] = {}
    for c in pending:
        cells_by_ref.setdefault(c.reference_key, []).append(c)
    ladders_by_ref: dict[str, list[dict]] = {}
    for spec in pending_ladders:
        ladders_by_ref.setdefault(spec["reference_key"], []).append(spec)

    def on_reference(key, result):
        res.rendered["references"] += 1
        told(f"reference {need_refs[key].scene_label}", "done", result)
        return store.store_references(need_refs[key].request, result)

    def on_cell(c: Cell, result, refs):
        res.records[c.hash] = store.write_cell(study, c, result, refs or {})
        res.rendered["cells"] += 1
        told(f"cell {c.label}", "done", result)

    def on_ladder(spec, result):
        res.ladders.append(store.write_ladder(spec, result))
        res.rendered["ladders"] += 1
        told(f"ladder {spec['cell'].scene_label} {spec['shading']}", "done", result)

    def on_failure(what: str, h: str | None, exc: BaseException):
        told(what, "failed", None)
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else "no message"
        if not isinstance(exc, InputError):
            msg = f"{type(exc).__name__}: {msg}"
        res.failures.append({"task": what, "hash": h, "error": msg,
                             "traceback": None if isinstance(exc, InputError)
                             else "".join(traceback.format_exception(exc))})

    handlers = Handlers(on_reference, on_cell, on_ladder, on_failure, bar.update)
    try:
        if client is not None:
            run_dask(client, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec, handlers)
        else:
            run_local(jobs, variant, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec, handlers)
    finally:
        bar.close()

    # ---- tables -----------------------------------------------------------------------------------
    order = {s["hash"]: i for i, s in enumerate(ladder_specs)}
    res.ladders.sort(key=lambda r: order.get(r["hash"], 0))
    res.rows = tidy_rows(study, cells, res.records)
    atomic.write_text(out / "results.csv", csv_text(study, res.rows))
    atomic.write_text(out / "results.json", dumps({"format": FORMAT, "study": study.settings(),
                                                  "columns": columns(study), "rows": res.rows}))
    if res.failures:
        atomic.write_text(out / "failures.json", dumps(res.failures))
    elif (out / "failures.json").exists():
        (out / "failures.json").unlink()
    return res
