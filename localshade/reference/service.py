"""The reference service: settings → key → cache → render, the ONE way ``check``, ``study``, the
ladder and ``demo`` get a Mitsuba reference (``docs/design.md`` §7).

A :class:`ReferenceRequest` says what is rendered: scene, ``$parameters``, spp, seed, resolution,
reference integrator and tessellation (the sphere tessellation is part of the scene the
reference sees: a local render of a tessellated sphere is compared with a reference of the same
tessellated sphere).  Its :meth:`~ReferenceRequest.settings` and the scene fingerprint make the
cache key (:func:`request_key`); :func:`obtain` reads the entry from a
:class:`~localshade.reference.cache.ReferenceCache` or renders and stores it.

The **noise floor** is a second reference of the same request at seed :func:`noise_seed` =
``seed + NOISE_SEED_OFFSET`` (``seed − 1`` at the top of the seed range), so every metric can be
measured between two references that differ only by sampling noise.
"""
from __future__ import annotations

import dataclasses
import os
import platform
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from localshade._version import __version__
from localshade.errors import InputError
from localshade.limits import MAX_SEED
from localshade.reference.cache import ReferenceCache, current_versions, reference_key
from localshade.reference.fingerprint import param_text, scene_files, scene_fingerprint

__all__ = ["INTEGRATORS", "NOISE_SEED_OFFSET", "noise_seed", "ReferenceRequest", "ReferenceUse", "request_key", "provenance",
           "load", "render", "obtain", "store", "evict", "reference_frame"]

#: The reference integrators a request may name (Mitsuba's ``direct``, or ``path`` for global illumination).
INTEGRATORS = ("direct", "path")
#: The noise-floor reference is rendered at seed + 1 (seed − 1 when seed + 1 is out of range).
NOISE_SEED_OFFSET = 1


def noise_seed(seed: int) -> int:
    """The seed of the noise-floor reference of a reference at ``seed``."""
    return seed + NOISE_SEED_OFFSET if seed + NOISE_SEED_OFFSET <= MAX_SEED else seed - NOISE_SEED_OFFSET


@dataclass(frozen=True)
class ReferenceRequest:
    """Everything one reference render depends on besides the software versions.

    ``params`` are ``(name, text)`` pairs, sorted (what Mitsuba's loader gets); ``spp`` and
    ``resolution`` None mean the scene's own (the scene fingerprint fixes them); ``tessellate``
    0 means the scene's spheres as they are.
    """

    scene: Path
    params: tuple = ()
    spp: int | None = None
    seed: int = 0
    resolution: tuple | None = None
    integrator: str = "direct"
    tessellate: int = 0

    @classmethod
    def of(cls, scene, params: Mapping | None = None, **kw) -> "ReferenceRequest":
        """A request with ``params`` given as a mapping of any TOML scalars."""
        res = kw.pop("resolution", None)
        return cls(Path(os.path.abspath(scene)), tuple(sorted((k, param_text(v)) for k, v in (params or {}).items())),
                   resolution=None if res is None else (int(res[0]), int(res[1])), **kw)

    @property
    def param_dict(self) -> dict[str, str]:
        return dict(self.params)

    def noise(self) -> "ReferenceRequest":
        """The noise-floor twin: the same request at :func:`noise_seed`."""
        return dataclasses.replace(self, seed=noise_seed(self.seed))

    def settings(self) -> dict:
        """The settings part of the cache key (the ONE key recipe)."""
        from localshade import runtime
        return {
            "renderer": "localshade.reference.direct.render_reference",
            "integrator": self.integrator,
            "mode": "auto",                       # each delta emitter alone when all are delta
            "max_depth": 6 if self.integrator == "path" else None,
            "spp": self.spp,
            "seed": int(self.seed),
            "resolution": None if self.resolution is None else [int(x) for x in self.resolution],
            "tessellate": int(self.tessellate),
            "film": {"type": "hdrfilm", "rfilter": "box", "pixel_format": "rgba", "component_format": "float32"},
            "variant": runtime.variant() or runtime.resolve_variant(),
        }


@dataclass
class ReferenceUse:
    """Where one reference came from.

    ``role``: ``"reference"`` or ``"noise floor"``; ``status``: ``"hit"`` (read from the cache),
    ``"rendered"`` (rendered and stored) or ``"uncached"`` (rendered, not stored: the stored entry
    verified but could not be read back); ``discarded``: why a corrupt entry was thrown away
    first, if one was.
    """

    role: str
    seed: int
    key: str
    status: str
    path: str | None
    discarded: str | None = None


def request_key(request: ReferenceRequest, *, fingerprint: str | None = None) -> str:
    """The cache key of ``request`` (:func:`~localshade.reference.cache.reference_key` over the scene
    fingerprint, :meth:`ReferenceRequest.settings` and :func:`current_versions`)."""
    return reference_key(request.scene, request.settings(), current_versions(), params=request.param_dict,
                         fingerprint=fingerprint)


def provenance(request: ReferenceRequest, role: str, written_by: str, *, fingerprint: str | None = None) -> dict:
    """The ``meta.json`` provenance of an entry of ``request``."""
    params = request.param_dict
    return {"scene": str(request.scene),
            "scene_fingerprint": fingerprint or scene_fingerprint(request.scene, params),
            "scene_files": [r.written for r in scene_files(request.scene, params)],
            "params": params, "settings": request.settings(), "versions": current_versions(),
            "role": role, "renderer": f"mitsuba:{request.integrator}", "host": platform.node(),
            "python": platform.python_version(), "written_by": f"localshade {__version__} {written_by}"}


def load(request: ReferenceRequest):
    """The :class:`~localshade.scene.loading.LoadedScene` of ``request`` (tessellated when asked)."""
    from localshade.scene.loading import load_scene
    kw = {"tessellate": request.tessellate} if request.tessellate else {}
    return load_scene(request.scene, resolution=request.resolution, spp=request.spp,
                      params=request.param_dict, **kw)


def render(request: ReferenceRequest, loaded=None):
    """Render the reference Frame of ``request`` (``loaded``: the scene already loaded for it)."""
    from localshade.reference.direct import render_reference
    loaded = loaded if loaded is not None else load(request)
    return render_reference(None, loaded=loaded, seed=request.seed, integrator=request.integrator)


def evict(cache: ReferenceCache, key: str) -> None:
    """Move the entry of ``key`` out of the way (one rename into ``.trash``), then delete it
    (:meth:`ReferenceCache.put` keeps a verified entry, so replacing one needs this first)."""
    folder = cache.folder(key)
    if not folder.is_dir():
        return
    trash = cache.root / ".trash"
    trash.mkdir(parents=True, exist_ok=True)
    dest = Path(tempfile.mkdtemp(prefix=f"{key}.", dir=trash))
    try:
        os.rename(folder, dest / "entry")
    except FileNotFoundError:
        pass
    shutil.rmtree(dest, ignore_errors=True)


def _read_checked(path: Path, resolution):
    from localshade.io.exr import read_exr
    try:
        frame = read_exr(path)
    except InputError:
        return None
    if (resolution is not None and tuple(frame.size) != tuple(resolution)) or \
            not all(c in frame.channels for c in "RGB"):
        return None
    return frame


def store(cache: ReferenceCache, request: ReferenceRequest, frame, *, role: str, written_by: str,
          key: str | None = None) -> Path:
    """Store an already rendered reference ``frame`` of ``request``; returns the entry's EXR."""
    from localshade.io.exr import write_exr
    key = key or request_key(request)
    return cache.put(key, lambda p: write_exr(p, frame), provenance(request, role, written_by))


def obtain(cache: ReferenceCache, request: ReferenceRequest, *, role: str = "reference", loaded=None,
           written_by: str = "check", fingerprint: str | None = None):
    """The reference Frame of ``request`` and a :class:`ReferenceUse`: read from ``cache``, else
    rendered (with ``loaded`` when given) and stored.

    A corrupt entry (``get`` verifies size and checksum) is discarded by the cache; an entry that
    verifies but does not read back as this render (wrong size, no beauty) is evicted; both are
    rendered again.
    """
    key = request_key(request, fingerprint=fingerprint)
    resolution = tuple(loaded.resolution) if loaded is not None else request.resolution
    before = len(cache.discarded)
    reasons: list[str] = []
    path = cache.get(key)
    reasons += [why for _, why in cache.discarded[before:]]
    if path is not None:
        frame = _read_checked(path, resolution)
        if frame is not None:
            frame.attributes["source"] = str(path)
            return frame, ReferenceUse(role, request.seed, key, "hit", str(path))
        reasons.append("the entry verifies but does not read back as this render")
        evict(cache, key)
    holder: dict = {}

    def writer(p: Path) -> None:
        from localshade.io.exr import write_exr
        holder["frame"] = render(request, loaded)
        write_exr(p, holder["frame"])

    before = len(cache.discarded)
    prov = provenance(request, role, written_by, fingerprint=fingerprint)
    if loaded is not None:           # what "the scene's own" resolved to
        prov["resolved"] = {"spp": int(loaded.spp), "resolution": [int(x) for x in loaded.resolution]}
    path = cache.put(key, writer, prov)
    reasons += [why for _, why in cache.discarded[before:]]
    status = "rendered"
    frame = holder.get("frame")
    if frame is None:                # another process stored it while this one waited for the lock
        frame, status = _read_checked(path, resolution), "hit"
        if frame is None:
            frame, status = render(request, loaded), "uncached"
    frame.attributes["source"] = str(path)
    return frame, ReferenceUse(role, request.seed, key, status, str(path), "; ".join(reasons) or None)


def reference_frame(scene, *, params: Mapping | None = None, spp: int | None = None, seed: int = 0,
                    resolution=None, integrator: str = "direct", tessellate: int = 0,
                    cache: ReferenceCache | str | os.PathLike | None = None, loaded=None,
                    written_by: str = "ladder"):
    """The reference Frame of a scene through the cache (``cache``: a ReferenceCache, a folder,
    or None for the default cache folder) — what ``ladder`` and ``demo`` call; the same key as
    ``check`` and ``study`` for the same settings.  Returns ``(frame, ReferenceUse)``."""
    request = ReferenceRequest.of(scene, params, spp=spp, seed=seed, resolution=resolution,
                                  integrator=integrator, tessellate=int(tessellate or 0))
    cache = cache if isinstance(cache, ReferenceCache) else ReferenceCache(cache).check_usable()
    return obtain(cache, request, loaded=loaded, written_by=written_by)
