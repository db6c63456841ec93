"""Where a study's renders run: in this process, in a spawn-context process pool
(:mod:`localshade.ci.pool`), or on a Dask distributed cluster — the same three task functions
everywhere (plain, picklable arguments; results come back to the calling process, which alone
writes files).

Order: each reference task first; the cells and ladders that need a reference are submitted as
it finishes (in a pool) or depend on its future (Dask ships the frames to the workers that need
them).  A task that raises is recorded through ``on_failure`` and the others go on; when a
reference fails, every cell and ladder that needed it is recorded as failed with its error.
"""
from __future__ import annotations

import concurrent.futures as cf
import os
import socket
import time

from localshade.errors import InputError
from localshade.io.jsonio import jsonable
from localshade.reference import service
from localshade.ci.pool import process_pool
from localshade.study.store import read_frame

__all__ = ["reference_task", "cell_task", "ladder_task", "run_local", "run_dask", "dask_client", "Handlers"]


def _init_runtime(variant=None):
    from localshade import plugins
    plugins.ready(variant)


def _host() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


# ---- tasks ---------------------------------------------------------------------------------------

def reference_task(spec: dict) -> dict:
    """Render the reference of ``spec["request"]`` (a ReferenceRequest) and, with
    ``spec["noise"]``, its noise-floor twin, through the reference service.  Returns ``{"key",
    "reference": Frame, "noise": Frame | None, "seconds", "host", "variant"}``."""
    _init_runtime(spec.get("variant"))
    from localshade import runtime
    t0 = time.perf_counter()
    request = spec["request"]
    loaded = service.load(request)
    ref = service.render(request, loaded)
    noise = service.render(request.noise(), loaded) if spec.get("noise") else None
    return {"key": spec["key"], "reference": ref, "noise": noise, "seconds": time.perf_counter() - t0,
            "host": _host(), "variant": runtime.variant()}


def cell_task(spec: dict, ref: dict) -> dict:
    """Render one cell with the local model and compare it with its reference.

    ``spec``: ``hash, request, model (LocalModel), unsupported, layers, variant``; ``ref``:
    ``{"reference": Frame | EXR path, "noise": Frame | path | None}``.  Returns ``{"hash",
    "comparison": dict, "local": Frame, "seconds": {...}, "host", "variant"}``.
    """
    _init_runtime(spec.get("variant"))
    from localshade import runtime
    from localshade.local.render import render_local
    from localshade.measure.compare import compare_frames
    reference = read_frame(ref["reference"])
    noise = read_frame(ref.get("noise"))
    layers = list(spec["layers"])
    req = spec["request"]
    t0 = time.perf_counter()
    local = render_local(str(req.scene), spec["model"], spp=req.spp, seed=req.seed, resolution=req.resolution,
                         params=req.param_dict, per_light=any(lay.startswith("light_") for lay in layers),
                         unsupported=spec["unsupported"])
    t1 = time.perf_counter()
    cmp = compare_frames(reference, local, layers=layers, noise_floor=noise)
    t2 = time.perf_counter()
    return {"hash": spec["hash"], "comparison": jsonable(cmp.to_dict()), "local": local,
            "seconds": {"local": t1 - t0, "compare": t2 - t1}, "host": _host(), "variant": runtime.variant()}


def cell_function(spec: dict):
    """The task of one cell: :func:`cell_task`, or :func:`localshade.fit.fit_cell` in a study with
    ``fit = true`` (the same arguments and keys, plus the fitted comparison)."""
    if spec.get("fit") is None:
        return cell_task
    from localshade.fit.cell import fit_cell
    return fit_cell


def ladder_task(spec: dict, ref: dict) -> dict:
    """Run the exactness ladder of one (scene, params, shading) against its shared reference."""
    _init_runtime(spec.get("variant"))
    from localshade.measure.ladder import run_ladder
    req = spec["request"]
    t0 = time.perf_counter()
    rungs, _ = run_ladder(str(req.scene), spp=req.spp, seed=req.seed, resolution=req.resolution,
                          unsupported=spec["unsupported"], shading=spec["shading"], params=req.param_dict,
                          reference=read_frame(ref["reference"]), tessellate=req.tessellate)
    return {"hash": spec["hash"], "rungs": [{"name": r.name, "change": r.change, "metrics": jsonable(r.metrics)}
                                            for r in rungs],
            "seconds": time.perf_counter() - t0, "host": _host()}


# ---- dispatch --------------------------------------------------------------------------------------

class Handlers:
    """What the caller does with results: ``reference(key, result) -> refs`` (the stored entry
    paths), ``cell(cell, result, refs)``, ``ladder(spec, result)``, ``failure(label, hash, exc)``,
    and ``tick(n)`` for progress."""

    def __init__(self, reference, cell, ladder, failure, tick):
        self.reference, self.cell, self.ladder, self.failure, self.tick = reference, cell, ladder, failure, tick

    def done(self, kind: str, what, result, refs=None):
        """Hand one finished task's result on (the one dispatch of both schedulers)."""
        if kind == "reference":
            return self.reference(what, result)
        if kind == "cell":
            self.cell(what, result, refs)
        else:
            self.ladder(what, result)
        return None

    def failed(self, kind: str, what, exc: BaseException, cells_by_ref, ladders_by_ref) -> None:
        """Record a failed task; a failed reference fails everything that needed it."""
        if kind == "reference":
            for c in cells_by_ref.get(what, []):
                self.failure(f"cell {c.label}", c.hash, exc)
            for spec in ladders_by_ref.get(what, []):
                self.failure(f"ladder {spec['cell'].scene_label} {spec['shading']}", spec["hash"], exc)
            self.tick(1 + len(cells_by_ref.get(what, [])) + len(ladders_by_ref.get(what, [])))
            return
        if kind == "cell":
            self.failure(f"cell {what.label}", what.hash, exc)
        else:
            self.failure(f"ladder {what['cell'].scene_label} {what['shading']}", what["hash"], exc)
        self.tick(1)


def _strip(spec: dict) -> dict:
    return {k: v for k, v in spec.items() if k != "cell"}


class _Deferred:
    """An in-process 'future': runs when its result is asked for (``jobs == 1``)."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, args

    def result(self):
        return self.fn(*self.args)


def run_local(jobs, variant, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec, h: Handlers):
    """In-process (``jobs == 1``) or a spawn-context process pool; references first, cells as they unblock."""
    threads = max(1, (os.cpu_count() or 1) // jobs) if jobs > 1 else None
    with process_pool(jobs, variant, threads=threads) as ex:
        submit = ex.submit if ex is not None else (lambda fn, *a: _Deferred(fn, a))
        futures: dict = {}

        def dependants(key, inputs, paths):
            for c in cells_by_ref.get(key, []):
                spec = cell_spec(c)
                futures[submit(cell_function(spec), spec, inputs)] = ("cell", c, paths)
            for spec in ladders_by_ref.get(key, []):
                futures[submit(ladder_task, _strip(spec), inputs)] = ("ladder", spec, paths)

        for key, spec in ref_specs.items():
            futures[submit(reference_task, spec)] = ("reference", key, None)
        for key, paths in ref_on_disk.items():
            dependants(key, paths, paths)
        while futures:
            done = [next(iter(futures))] if ex is None else \
                cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)[0]
            for fut in done:
                kind, what, paths = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:  # noqa: BLE001 - every failure is recorded, the rest go on
                    h.failed(kind, what, exc, cells_by_ref, ladders_by_ref)
                    continue
                stored = h.done(kind, what, result, paths)
                if kind == "reference":
                    # in process: hand the frames on; a pool: the cache entries (no re-pickling)
                    frames = {"reference": result["reference"], "noise": result.get("noise")}
                    dependants(what, frames if ex is None else stored, stored)
                h.tick(1)


def dask_client(address):
    """A ``distributed.Client`` for ``address``; :class:`InputError` naming ``--scheduler`` when
    dask is missing or the scheduler cannot be reached."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler", "needs dask.distributed: pip install 'localshade[dask]'") from None
    try:
        return Client(address, timeout="20s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError("--scheduler", f"cannot connect to the Dask scheduler at {address} ({exc})") from None


def run_dask(client, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec, h: Handlers):
    """Submit everything to a Dask cluster: cells depend on their reference's future."""
    from distributed import as_completed
    futures, ref_futs, stored = {}, {}, {}
    for key, spec in ref_specs.items():
        f = client.submit(reference_task, spec, key=f"localshade-reference-{key}", pure=False)
        ref_futs[key] = f
        futures[f] = ("reference", key)
    for key, refs in ref_on_disk.items():
        # the workers may not see this machine's disk: ship the frames
        data = {"reference": read_frame(refs["reference"]), "noise": read_frame(refs.get("noise"))}
        ref_futs[key] = client.scatter([data], hash=False)[0]
        stored[key] = refs
    for key, rf in ref_futs.items():
        for c in cells_by_ref.get(key, []):
            spec = cell_spec(c)
            futures[client.submit(cell_function(spec), spec, rf, key=f"localshade-cell-{c.hash}", pure=False)] = ("cell", c)
        for spec in ladders_by_ref.get(key, []):
            f = client.submit(ladder_task, _strip(spec), rf, key=f"localshade-ladder-{spec['hash']}", pure=False)
            futures[f] = ("ladder", spec)
    for fut in as_completed(list(futures), loop=client.loop):
        kind, what = futures[fut]
        try:
            result = fut.result()
        except Exception as exc:  # noqa: BLE001
            if kind != "reference":     # its dependants fail on their own, each recorded
                h.failed(kind, what, exc, cells_by_ref, ladders_by_ref)
            else:
                h.tick(1)
            continue
        key = what if kind == "reference" else what.reference_key if kind == "cell" else what["reference_key"]
        out = h.done(kind, what, result, stored.get(key))
        if kind == "reference":
            stored[what] = out
        h.tick(1)
