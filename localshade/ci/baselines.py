"""Baselines: ``check --update-references`` re-renders the references of the selected cases.

Every reference and noise-floor reference is rendered into a staging cache inside the cache root
first (``missing_only``: only those the cache lacks or holds corrupt), and published only after
**all** of them rendered: an interrupted or failed update leaves the cache as it was.
Publishing is one atomic rename per entry.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from localshade.errors import InputError
from localshade.reference import service
from localshade.reference.cache import ReferenceCache
from localshade.ci.pool import map_in_order
from localshade.ci.suite import Case, case_model, reference_request

__all__ = ["update_references"]


def _stage_case(case: Case, staging_root: str, main_root: str, missing_only: bool) -> list[dict] | str:
    """Render the references of ``case`` into the staging cache (worker side of an update);
    a one-line message instead when the case has bad input."""
    try:
        from localshade import plugins
        plugins.ready()
        main, staging = ReferenceCache(main_root), ReferenceCache(staging_root)
        request = reference_request(case, case_model(case))
        loaded = service.load(request)
        out = []
        for role, req in (("reference", request), ("noise floor", request.noise())):
            key = service.request_key(req)
            item = {"case": case.name, "role": role, "seed": req.seed, "key": key,
                    "provenance": {**service.provenance(req, role, "check"), "case": case.name}}
            if missing_only and main.get(key) is not None:
                item["status"] = "kept"
            else:
                service.store(staging, req, service.render(req, loaded), role=role, written_by="check", key=key)
                item["status"] = "rendered"
            out.append(item)
        return out
    except InputError as exc:
        return f"case '{case.name}': {exc}"


def update_references(cases: list[Case], cache: ReferenceCache, *, missing_only: bool, pool=None) -> dict:
    """Stage every reference of ``cases``, then publish them all (see the module notes).

    Returns ``{"mode", "rendered": [...], "kept": [...]}`` (``case, role, seed, key`` each).
    Raises :class:`InputError` (the cache unchanged) when some case could not be rendered.
    """
    (cache.root / ".staging").mkdir(parents=True, exist_ok=True)
    staging_root = Path(tempfile.mkdtemp(prefix="update-", dir=cache.root / ".staging"))
    try:
        args = [(c, str(staging_root), str(cache.root), missing_only) for c in cases]
        items: list[dict] = []
        for r in map_in_order(_stage_case, args, pool):
            if isinstance(r, str):
                raise InputError(None, f"references not updated (the cache is unchanged): {r}")
            items += r
        staging = ReferenceCache(staging_root)
        rendered, kept = [], []
        for it in items:
            short = {k: it[k] for k in ("case", "role", "seed", "key")}
            if it["status"] == "kept":
                kept.append(short)
                continue
            src = staging.get(it["key"])
            if src is None:
                raise RuntimeError(f"staged reference {it['key']} does not verify")
            if not missing_only:
                service.evict(cache, it["key"])
            cache.put(it["key"], lambda p, src=src: shutil.copyfile(src, p), it["provenance"])
            rendered.append(short)
        return {"mode": "missing-only" if missing_only else "all", "rendered": rendered, "kept": kept}
    finally:
        shutil.rmtree(staging_root, ignore_errors=True)
