"""What a study keeps in its folder, and how it is read back for ``--resume``.

* ``cells/<hash>.json`` (and ``cells/<hash>.exr``, the local render): one finished cell, written
  atomically after its EXR; read back only when its ``format`` and ``hash`` match;
* ``ladders/<hash>.json``: one exactness ladder;
* the references: entries of a :class:`~localshade.reference.cache.ReferenceCache` (by default
  ``DIR/references/``, or the cache ``check`` uses: ``study --cache``), keyed by the reference
  service (:mod:`localshade.reference.service`) — the same key ``check`` computes for the same
  settings — so a reference is rendered once and verified on every read.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

from localshade.errors import InputError
from localshade.io import atomic
from localshade.io.jsonio import dumps
from localshade.reference import service
from localshade.reference.cache import ReferenceCache
from localshade.study.grid import FORMAT, Cell, Study

__all__ = ["StudyStore", "read_frame", "read_record"]

_FRAME_CACHE: dict = {}


def read_frame(x):
    """A Frame passes through; an EXR path is read (and kept, the last few, per process)."""
    from localshade.io.frame import Frame
    if x is None or isinstance(x, Frame):
        return x
    path = os.fspath(x)
    try:
        st = os.stat(path)
        key = (path, st.st_mtime_ns, st.st_size)   # a rewritten file is read again
    except OSError:
        key = (path, None, None)
    if key not in _FRAME_CACHE:
        from localshade.io.exr import read_exr
        if len(_FRAME_CACHE) >= 4:
            _FRAME_CACHE.pop(next(iter(_FRAME_CACHE)))
        f = read_exr(path)
        f.attributes["source"] = path
        _FRAME_CACHE[key] = f
    return _FRAME_CACHE[key]


def read_record(path: Path, expect_hash: str) -> dict | None:
    """A cell or ladder record, or None when missing, unreadable, of another format or hash."""
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("format") != FORMAT or rec.get("hash") != expect_hash:
        return None
    return rec


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


class StudyStore:
    """The files of one study folder ``out`` and its reference cache (``cache``: a folder, or
    None for ``out/references``)."""

    def __init__(self, out: Path, cache: str | os.PathLike | None = None):
        self.out = Path(out)
        self.cache = ReferenceCache(cache if cache is not None else self.out / "references")

    def cell_path(self, h: str) -> Path:
        return self.out / "cells" / f"{h}.json"

    def ladder_path(self, h: str) -> Path:
        return self.out / "ladders" / f"{h}.json"

    def _rel(self, path) -> str:
        p = Path(path)
        try:
            return p.relative_to(self.out).as_posix()
        except ValueError:
            return str(p)

    # ---- references ----------------------------------------------------------------------
    def stored_references(self, request, noise_floor: bool) -> dict | None:
        """``{"reference": path, "noise": path | None}`` when every needed entry is stored and
        reads back, else None (a damaged entry is discarded by the cache and rendered again)."""
        out = {}
        for role, req in (("reference", request), ("noise", request.noise() if noise_floor else None)):
            if req is None:
                out[role] = None
                continue
            path = self.cache.get(service.request_key(req))
            if path is None:
                return None
            try:
                read_frame(str(path))
            except InputError:
                service.evict(self.cache, service.request_key(req))
                return None
            out[role] = str(path)
        return out

    def forget_references(self, request) -> None:
        """Evict the entries of ``request`` and its noise twin (``--no-resume``)."""
        for req in (request, request.noise()):
            service.evict(self.cache, service.request_key(req))

    def store_references(self, request, result: dict) -> dict:
        """Store a reference task's frames; return their entry paths."""
        paths = {"reference": str(service.store(self.cache, request, result["reference"], role="reference",
                                                written_by="study")), "noise": None}
        if result.get("noise") is not None:
            paths["noise"] = str(service.store(self.cache, request.noise(), result["noise"], role="noise floor",
                                               written_by="study"))
        return paths

    # ---- cells and ladders -----------------------------------------------------------------
    def write_cell(self, study: Study, c: Cell, result: dict, refs: dict) -> dict:
        """Write ``cells/<hash>.exr`` (``save_images``) then ``cells/<hash>.json``; return the record."""
        if study.save_images and result.get("local") is not None:
            from localshade.io.exr import write_exr
            write_exr(self.out / "cells" / f"{c.hash}.exr", result["local"])
        cmp = result["comparison"]
        rec = {"format": FORMAT, "hash": c.hash, "reference_key": c.reference_key, "study": study.name,
               "scene": c.scene_label, "scene_path": str(c.scene), "values": {k: v for k, v in c.values},
               "params": dict(c.params), "model": c.model.to_dict(), "spp": study.spp, "seed": study.seed,
               "resolution": list(study.resolution) if study.resolution else None, "reference": study.reference,
               "tessellate": c.request.tessellate if c.request else 0,
               "layers": list(study.layers), "unsupported": study.unsupported,
               "metrics": cmp.get("metrics", {}),
               "noise_floor": (cmp.get("noise_floor") or {}).get("metrics"),
               "comparison": cmp, "seconds": result["seconds"], "host": result["host"],
               "variant": result.get("variant"),
               "local_exr": f"cells/{c.hash}.exr" if study.save_images else None,
               "reference_exr": self._rel(refs["reference"]) if refs.get("reference") else None,
               "noise_exr": self._rel(refs["noise"]) if refs.get("noise") else None,
               "created": _now()}
        if result.get("fit") is not None:   # a study with fit = true: mapped and fitted side by side
            rec["fitted_comparison"] = result["fitted_comparison"]
            rec["fit"] = result["fit"]
        atomic.write_text(self.cell_path(c.hash), dumps(rec))
        return json.loads(dumps(rec))

    def write_ladder(self, spec: dict, result: dict) -> dict:
        rec = {"format": FORMAT, "hash": spec["hash"], "scene": spec["cell"].scene_label,
               "params": dict(spec["cell"].params), "shading": spec["shading"],
               "reference_key": spec["reference_key"], "rungs": result["rungs"], "seconds": result["seconds"],
               "host": result["host"], "created": _now()}
        atomic.write_text(self.ladder_path(spec["hash"]), dumps(rec))
        return json.loads(dumps(rec))
