"""The reference cache: Mitsuba reference renders stored by content, so CI renders each one once.

A reference depends on the scene (its XML and every file it loads), the render settings and the
software versions.  :func:`reference_key` hashes exactly those, so an entry is found again from
any checkout of the same scene and goes stale by itself when anything it depends on changes.

Where the cache lives (:func:`cache_dir`): an explicit folder (``--cache``) > the environment
variable ``LOCALSHADE_CACHE`` > ``$XDG_CACHE_HOME/localshade/references`` >
``~/.cache/localshade/references``.

Layout
------
::

    <root>/
      ab/ab12…ef/             one entry per key (the first two hex digits group them)
        reference.exr         the reference render
        meta.json             provenance: key, scene, settings, versions, created, sha256, bytes
      .staging/<key>.<random>/ entries being written (renamed into place when complete)
      .locks/<key>.lock       per-key flock(2) files (kept; they are empty)
      .trash/                 corrupt or pruned entries on their way out

Guarantees
----------
* **Nothing partial under a final name.**  :meth:`ReferenceCache.put` writes the EXR and
  ``meta.json`` into a staging folder inside the root (same file system), fsyncs them and renames
  the folder onto ``<root>/ab/<key>`` in one ``rename(2)``.  An exception, Ctrl-C or a killed
  process leaves the cache as it was (a killed process may leave a staging folder, which
  :meth:`~ReferenceCache.prune` removes after a day).
* **Verified reads.**  :meth:`~ReferenceCache.get` returns the EXR only when ``meta.json`` names
  the key and the file's size and SHA-256 match; anything else (truncation, bit rot, a hand
  edit) is moved to ``.trash``, logged, recorded in :attr:`~ReferenceCache.discarded` and
  reported as a miss, so the caller renders again.
* **Concurrent writers.**  Writers of one key take an exclusive ``flock`` on its lock file (with a
  timeout), and the second finds the first one's entry instead of rendering again.  Correctness
  does not rest on the lock: if it times out or the file system has no flock, both render, the
  first rename wins and the loser discards its staged copy.
"""
from __future__ import annotations

import contextlib
import dataclasses
import errno
import hashlib
import json
import logging
import os
import re
import shutil
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterator, Mapping

from localshade.errors import InputError
from localshade.reference.fingerprint import canon, canonical_json, scene_files, scene_fingerprint, sha256_file

try:
    import fcntl
except ImportError:  # not POSIX: no locking, the atomic rename still keeps entries whole
    fcntl = None  # type: ignore[assignment]

__all__ = ["ENV_VAR", "cache_dir", "scene_files", "scene_fingerprint", "reference_key",
           "current_versions", "canonical_json", "ReferenceCache", "CacheEntry"]

log = logging.getLogger("localshade.reference.cache")

ENV_VAR = "LOCALSHADE_CACHE"
#: Bumped when the key recipe or the entry layout changes (old entries then simply miss).
#: 2: the reference service's recipe (requested spp/resolution, tessellation; ``docs/design.md`` §7).
#: 3: the repeatable pass schedule (``localshade.local.render.pass_schedule``) splits some sample
#:    counts differently, so older references are no longer registered with new local renders.
FORMAT = 3
EXR_NAME = "reference.exr"
META_NAME = "meta.json"
_KEY = re.compile(r"[0-9a-f]{16,128}")
_RESERVED = ("format", "key", "created", "created_unix", "exr", "sha256", "bytes")


# ---- where ----------------------------------------------------------------------------------

def cache_dir(explicit: str | os.PathLike | None = None) -> Path:
    """The cache root: ``explicit`` > ``$LOCALSHADE_CACHE`` > ``$XDG_CACHE_HOME/localshade/references``
    > ``~/.cache/localshade/references`` (absolute; not created here)."""
    if explicit is not None and os.fspath(explicit) != "":
        root = Path(explicit)
    elif os.environ.get(ENV_VAR):
        root = Path(os.environ[ENV_VAR])
    elif os.environ.get("XDG_CACHE_HOME"):
        root = Path(os.environ["XDG_CACHE_HOME"]) / "localshade" / "references"
    else:
        root = Path("~/.cache/localshade/references")
    return Path(os.path.abspath(root.expanduser()))


def reference_key(scene_path: str | os.PathLike, settings: Mapping[str, object],
                  versions: Mapping[str, object], *, params: Mapping[str, object] | None = None,
                  fingerprint: str | None = None) -> str:
    """The cache key (64 hex digits) of a reference render.

    ``settings`` is everything the reference render depends on besides the scene: spp, seed,
    resolution, integrator, per-light mode, sampler, reconstruction filter, variant, ...;
    ``versions`` the software (mitsuba, drjit, localshade; see :func:`current_versions`).
    ``params`` are the scene's ``$parameters``; ``fingerprint`` skips rehashing the scene when
    :func:`scene_fingerprint` was already computed with the same ``params``.
    """
    fp = fingerprint if fingerprint is not None else scene_fingerprint(scene_path, params)
    doc = {"format": FORMAT, "scene": fp, "settings": settings, "versions": versions}
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


def current_versions() -> dict[str, str | None]:
    """Installed versions of mitsuba, drjit and localshade (None when absent), read from package
    metadata without importing Mitsuba."""
    from importlib import metadata

    from localshade._version import __version__

    out: dict[str, str | None] = {}
    for dist in ("mitsuba", "drjit"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    out["localshade"] = __version__
    return out


# ---- the cache ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class CacheEntry:
    """One entry folder; ``meta`` is None when its ``meta.json`` cannot be read."""

    key: str
    folder: Path
    meta: dict | None

    @property
    def exr(self) -> Path:
        return self.folder / EXR_NAME


def _check_key(key: str) -> str:
    if not isinstance(key, str) or not _KEY.fullmatch(key):
        raise ValueError(f"not a cache key (lower-case hex, 16 to 128 digits): {key!r}")
    return key


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class ReferenceCache:
    """Content-addressed store of reference EXRs under ``root`` (see the module docstring).

    ``lock_timeout`` (seconds) bounds how long :meth:`put` waits for another writer of the same
    key before rendering anyway.  Nothing is created on disk until the first :meth:`put`.
    """

    def __init__(self, root: str | os.PathLike | None = None, *, lock_timeout: float = 1800.0):
        self.root = cache_dir(root)
        self.lock_timeout = float(lock_timeout)
        #: (key, reason) of every corrupt entry this object discarded.
        self.discarded: list[tuple[str, str]] = []

    def __repr__(self) -> str:
        return f"ReferenceCache({str(self.root)!r})"

    def check_usable(self, where: str = "--cache") -> "ReferenceCache":
        """Create the cache folder and its working folders (``.staging``, ``.trash``, ``.locks``)
        now, so that an unusable location (under ``/sys``, under a file, a working folder that is
        a file) is one :class:`InputError` naming ``where`` before anything renders."""
        if self.root.exists() and not self.root.is_dir():
            raise InputError(where, f"'{self.root}' is a file, not a cache folder")
        for folder in (self.root, self._staging, self._trash, self._locks):
            if folder.exists() and not folder.is_dir():
                raise InputError(where, f"'{folder}' is a file where the cache keeps a folder: remove it")
            try:
                folder.mkdir(parents=True, exist_ok=True)
                probe = folder / f".probe-{os.getpid()}"
                probe.touch()
                probe.unlink()
            except OSError as exc:
                raise InputError(where, f"cannot use '{self.root}' as the reference cache: "
                                        f"{exc.strerror or exc}") from None
        return self

    # ---- paths --------------------------------------------------------------------------
    def folder(self, key: str) -> Path:
        """The entry folder of ``key`` (whether or not it exists)."""
        _check_key(key)
        return self.root / key[:2] / key

    @property
    def _staging(self) -> Path:
        return self.root / ".staging"

    @property
    def _trash(self) -> Path:
        return self.root / ".trash"

    @property
    def _locks(self) -> Path:
        return self.root / ".locks"

    # ---- reading ------------------------------------------------------------------------
    def _problem(self, key: str, folder: Path) -> str | None:
        """None when the entry at ``folder`` is complete and verifies; "missing" when there is
        none; otherwise what is wrong with it."""
        if not folder.is_dir():
            return "missing"
        try:
            meta = json.loads((folder / META_NAME).read_text("utf-8"))
        except FileNotFoundError:
            return f"no {META_NAME}"
        except (OSError, ValueError) as exc:
            return f"unreadable {META_NAME} ({exc})"
        if not isinstance(meta, dict):
            return f"{META_NAME} is not an object"
        if meta.get("format") != FORMAT:
            return f"{META_NAME} has format {meta.get('format')!r}, expected {FORMAT}"
        if meta.get("key") != key:
            return f"{META_NAME} names key {meta.get('key')!r}"
        exr = folder / EXR_NAME
        try:
            size = exr.stat().st_size
        except OSError:
            return f"no {EXR_NAME}"
        if size != meta.get("bytes"):
            return f"{EXR_NAME} has {size} bytes, {META_NAME} says {meta.get('bytes')}"
        try:
            digest, _ = sha256_file(exr)
        except OSError as exc:
            return f"cannot read {EXR_NAME} ({exc})"
        if digest != meta.get("sha256"):
            return f"{EXR_NAME} checksum mismatch"
        return None

    def get(self, key: str) -> Path | None:
        """The EXR of ``key`` when a complete, verified entry exists; else None.

        A corrupt entry is discarded (when no writer of that key holds its lock; otherwise that
        writer replaces it) and reported as a miss.
        """
        folder = self.folder(key)
        problem = self._problem(key, folder)
        if problem is None:
            return folder / EXR_NAME
        if problem == "missing":
            return None
        with self._lock(key, timeout=0.0) as locked:
            if locked:
                problem = self._problem(key, folder)
                if problem is None:
                    return folder / EXR_NAME
                if problem != "missing":
                    self._discard(key, folder, problem)
        return None

    def __contains__(self, key: str) -> bool:
        return self.get(key) is not None

    def entries(self) -> Iterator[CacheEntry]:
        """Every entry folder (unverified; ``meta`` None when unreadable), in key order."""
        if not self.root.is_dir():
            return
        for group in sorted(self.root.iterdir()):
            if group.name.startswith(".") or not group.is_dir():
                continue
            for folder in sorted(group.iterdir()):
                if not (_KEY.fullmatch(folder.name) and folder.name[:2] == group.name):
                    continue
                try:
                    meta = json.loads((folder / META_NAME).read_text("utf-8"))
                    meta = meta if isinstance(meta, dict) else None
                except (OSError, ValueError):
                    meta = None
                yield CacheEntry(folder.name, folder, meta)

    # ---- writing ------------------------------------------------------------------------
    def put(self, key: str, exr_writer: Callable[[Path], None],
            provenance: Mapping[str, object]) -> Path:
        """Render-and-store: call ``exr_writer(path)`` to write the EXR, then publish the entry.

        ``provenance`` (scene, settings, versions, ...) goes into ``meta.json`` beside ``key``,
        ``created``, ``sha256`` and ``bytes``.  When a verified entry for ``key`` exists (also one
        that another process finished while this one waited for the lock), ``exr_writer`` is not
        called.  Returns the EXR path of the entry.  If ``exr_writer`` raises, nothing is stored
        and the exception propagates.
        """
        folder = self.folder(key)
        prov = canon(dict(provenance))
        clash = [k for k in _RESERVED if k in prov]  # type: ignore[operator]
        if clash:
            raise ValueError(f"provenance must not set {', '.join(clash)} (the cache writes them)")
        for sub in (self._staging, self._locks, self._trash):
            sub.mkdir(parents=True, exist_ok=True)

        with self._lock(key, timeout=self.lock_timeout) as locked:
            if not locked:
                log.warning("cache %s: another writer holds %s; rendering anyway", self.root, key)
            problem = self._problem(key, folder)
            if problem is None:
                return folder / EXR_NAME
            if problem != "missing" and locked:  # unlocked, _publish deals with it
                self._discard(key, folder, problem)

            staging = Path(tempfile.mkdtemp(prefix=f"{key}.", dir=self._staging))
            try:
                exr = staging / EXR_NAME
                exr_writer(exr)
                if not exr.is_file():
                    raise RuntimeError(f"cache: the EXR writer wrote nothing to {exr}")
                _fsync_file(exr)
                digest, size = sha256_file(exr)
                now = time.time()
                meta = {**prov, "format": FORMAT, "key": key, "exr": EXR_NAME, "sha256": digest,
                        "bytes": size, "created_unix": now,
                        "created": datetime.fromtimestamp(now, timezone.utc).isoformat(timespec="seconds")}
                with open(staging / META_NAME, "w", encoding="utf-8") as f:
                    json.dump(meta, f, indent=2, sort_keys=True)
                    f.write("\n")
                    f.flush()
                    os.fsync(f.fileno())
                for p in staging.iterdir():
                    with contextlib.suppress(OSError):
                        os.chmod(p, 0o644)
                os.chmod(staging, 0o755)
                return self._publish(key, staging, folder)
            finally:
                if staging.exists():
                    shutil.rmtree(staging, ignore_errors=True)

    def _publish(self, key: str, staging: Path, folder: Path) -> Path:
        folder.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(5):
            try:
                os.rename(staging, folder)
            except OSError as exc:
                if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise
                problem = self._problem(key, folder)
                if problem is None:       # another writer won: keep theirs, ours is discarded
                    return folder / EXR_NAME
                if problem != "missing":
                    self._discard(key, folder, problem)
                continue
            _fsync_dir(folder.parent)
            return folder / EXR_NAME
        raise RuntimeError(f"cache {self.root}: could not publish entry {key}")

    def _discard(self, key: str, folder: Path, why: str) -> None:
        """Move a bad entry out of the way (one rename: readers never see half of it), then delete."""
        log.warning("cache %s: discarding entry %s (%s)", self.root, key, why)
        self.discarded.append((key, why))
        self._trash.mkdir(parents=True, exist_ok=True)
        dest = Path(tempfile.mkdtemp(prefix=f"{key}.", dir=self._trash)) / "entry"
        try:
            os.rename(folder, dest)
        except FileNotFoundError:
            pass
        shutil.rmtree(dest.parent, ignore_errors=True)

    # ---- housekeeping -------------------------------------------------------------------
    def prune(self, *, older_than: float | None = None, verify: bool = False,
              staging_older_than: float = 86400.0) -> int:
        """Clean up what killed writers left, and optionally old entries.

        Removes the trash; every staging folder ``<key>.<random>`` whose key no writer holds
        locked (its writer is gone), and any other staging folder (an update's) older than
        ``staging_older_than`` seconds; with ``verify`` the corrupt entries and with
        ``older_than`` (seconds) also the entries created longer ago than that (both read every
        entry: slow on a large cache).  Entries whose writer holds the lock are left alone.  Returns how many entries
        and staging folders were removed.  ``check`` calls it at the start of every run.
        """
        removed = 0
        now = time.time()
        for entry in list(self.entries()) if verify or older_than is not None else ():
            with self._lock(entry.key, timeout=0.0) as locked:
                if not locked:
                    continue
                problem = self._problem(entry.key, entry.folder)
                if problem == "missing":
                    continue
                created = (entry.meta or {}).get("created_unix")
                stale = older_than is not None and isinstance(created, (int, float)) and now - created > older_than
                if problem is not None or stale:
                    self._discard(entry.key, entry.folder, problem or "pruned")
                    removed += 1
        if self._staging.is_dir():
            for d in self._staging.iterdir():
                key = d.name.split(".", 1)[0]
                with contextlib.suppress(OSError):
                    if _KEY.fullmatch(key) and "." in d.name:
                        with self._lock(key, timeout=0.0) as locked:
                            if locked:
                                shutil.rmtree(d, ignore_errors=True)
                                removed += 1
                    elif now - d.stat().st_mtime > staging_older_than:
                        shutil.rmtree(d, ignore_errors=True)
                        removed += 1
        if self._trash.is_dir():
            for d in self._trash.iterdir():
                shutil.rmtree(d, ignore_errors=True)
        return removed

    # ---- locking ------------------------------------------------------------------------
    @contextlib.contextmanager
    def _lock(self, key: str, *, timeout: float) -> Iterator[bool]:
        """Hold the exclusive flock of ``key``; yields False when it could not be had within
        ``timeout`` seconds (or the file system cannot lock)."""
        if fcntl is None:
            yield False
            return
        try:
            self._locks.mkdir(parents=True, exist_ok=True)
            fd = os.open(self._locks / f"{key}.lock", os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:
            yield False
            return
        acquired = False
        try:
            deadline = time.monotonic() + timeout
            pause = 0.01
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    acquired = True
                    break
                except BlockingIOError:
                    if time.monotonic() >= deadline:
                        break
                    time.sleep(min(pause, max(0.0, deadline - time.monotonic())))
                    pause = min(pause * 2, 0.5)
                except OSError as exc:  # ENOLCK, EOPNOTSUPP: e.g. some network file systems
                    log.warning("cache %s: cannot lock (%s); writing without a lock", self.root, exc)
                    break
            yield acquired
        finally:
            if acquired:
                with contextlib.suppress(OSError):
                    fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
