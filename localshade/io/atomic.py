"""Atomic output files: write to a temporary name beside the target, then rename.

A reader never sees a partial file, and an interrupted run (an exception, Ctrl-C, a killed
process) leaves the target as it was.  ``os.replace`` is atomic on POSIX within one file system,
which is why the temporary file lives in the target's own folder.

What a target may be (:func:`check_target`, called before any work and again at the rename):

* missing, or a regular file: written by rename;
* a symbolic link: resolved, and its *final target* is written (atomically, in the target's
  folder), so the link keeps pointing at fresh data instead of being replaced by a file;
* anything else (a folder, a FIFO, a device node such as ``/dev/null``, a socket): refused,
  since renaming over it would destroy it.

The folder must exist, be a real writable folder (probed by creating and removing a file, which
also catches ``/proc``, ``/sys`` and read-only mounts, and works for root), have a name
Mitsuba/OpenEXR can open (UTF-8), and the file name must fit the file system's limit.  The
temporary name has a fixed length, ``.localshade-<pid>-<8 random characters from
mkstemp>.tmp<suffix>``, so a name close to the limit still works; a writer killed mid-write
(kill -9) leaves one, and the next write into that folder removes it once its process is gone
(:func:`clean_leftovers`).
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import tempfile
from pathlib import Path
from typing import Iterator

from localshade.errors import InputError

#: folders no output may go under (kernel pseudo file systems)
PSEUDO_FS = ("/proc", "/sys")
_TMP_PREFIX = ".localshade-"


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device node"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def resolve_target(path: str | os.PathLike) -> Path:
    """The file a write to ``path`` must replace: ``path`` itself, or the final target of a
    symbolic link (followed through every link; a dangling link names the file to create)."""
    path = Path(path)
    try:
        if not path.is_symlink():
            return path
    except OSError:
        return path
    try:
        return Path(os.path.realpath(path, strict=False))
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise InputError(path, f"cannot write: cannot resolve the symbolic link ({exc})") from None


def _name_max(folder: Path) -> int:
    for f in (folder, *folder.absolute().parents):
        try:
            return os.pathconf(f, "PC_NAME_MAX")
        except (OSError, ValueError):
            continue
    return 255


def _short(path: Path) -> str:
    """A path for a message: a very long name is cut to its first 40 characters."""
    text = str(path)
    return text if len(path.name) <= 80 else f"{str(path.parent / path.name[:40])}…"


def _utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
        return True
    except UnicodeEncodeError:
        return False


def check_target(path: str | os.PathLike, *, what: str | None = None, suffix: str | None = None,
                 probe: bool = True) -> Path:
    """Check before any work that ``path`` can be written; return the file to replace.

    ``what`` names the option (``-o``, ``--json`` …) in messages; ``suffix`` (e.g. ``".exr"``)
    is the required file name ending.  ``probe`` creates and removes a temporary file in the
    folder (the only reliable test of writability: ``os.access`` says yes to root on a
    read-only mount, and ``/proc`` folders look writable).  Raises :class:`InputError`.
    """
    path = Path(path)
    label = f"{what} " if what else ""
    if not path.name or path.name in (".", ".."):
        raise InputError(path, f"{label}names a folder, not a file")
    if suffix is not None and path.suffix.lower() != suffix:
        stem = path.stem if path.suffix else path.name
        raise InputError(path, f"{label}must end in {suffix} (localshade writes only that format here); "
                               f"use {stem}{suffix}")
    parent = path.parent if str(path.parent) else Path(".")
    name_max = _name_max(parent)
    if len(os.fsencode(path.name)) > name_max:
        raise InputError(_short(path), f"cannot write: the file name is {len(os.fsencode(path.name))} bytes, "
                                       f"more than this file system's limit of {name_max}")
    target = resolve_target(path)
    if not _utf8(str(target.parent.absolute())):
        raise InputError(path, "cannot write: the folder's name is not valid UTF-8, which Mitsuba and "
                               "OpenEXR cannot open; rename the folder")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise InputError(path, f"cannot write: a part of the folder '{target.parent}' is a file, "
                               "not a folder") from None
    except OSError as exc:
        raise InputError(_short(path), f"cannot write: {exc.strerror or exc}") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        extra = f" (the symbolic link points at {target})" if target != path else ""
        if stat.S_ISDIR(st.st_mode):
            raise InputError(path, f"{label}names a folder{extra}, not a file")
        raise InputError(path, f"{label}is {_kind(st.st_mode)}{extra}; refusing to replace it, "
                               "choose a regular file name")
    parent = target.parent if str(target.parent) else Path(".")
    real_parent = os.path.realpath(parent)
    if any(real_parent == p or real_parent.startswith(p + "/") for p in PSEUDO_FS):
        raise InputError(path, f"cannot write: '{parent}' is a kernel pseudo file system, not a place for files")
    if not parent.exists():
        for up in parent.parents:
            if up.exists() and not up.is_dir():
                raise InputError(path, f"cannot write: '{up}' is a file, not a folder")
        raise InputError(path, f"cannot write: folder '{parent}' does not exist")
    if not parent.is_dir():
        raise InputError(path, f"cannot write: '{parent}' is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(path, f"cannot write: folder '{parent}' is not writable")
    if probe:
        try:
            fd, tmp = tempfile.mkstemp(prefix=f"{_TMP_PREFIX}{os.getpid()}-", suffix=".probe", dir=parent)
            os.close(fd)
            os.unlink(tmp)
        except OSError as exc:
            why = "is not writable" if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS) else \
                f"cannot hold a new file ({exc.strerror or exc})"
            raise InputError(path, f"cannot write: folder '{parent}' {why}") from None
    return target


def refuse_unusable(path: str | os.PathLike, *, folder: bool = False, what: str | None = None,
                    suffix: str | None = None) -> None:
    """The checks that hold for any output, before any work, whatever the command does later
    (it may create missing folders): not under ``/proc`` or ``/sys``, no part of the path a file,
    a name the file system takes, an existing target of the right kind (a regular file, or a
    folder when ``folder``), ``suffix`` if given.  Raises :class:`InputError`."""
    path = Path(path)
    label = f"{what} " if what else ""
    if suffix is not None and not folder and path.suffix.lower() != suffix:
        stem = path.stem if path.suffix else path.name
        raise InputError(path, f"{label}must end in {suffix}; use {stem}{suffix}")
    limit = _name_max(_existing_ancestor(path.parent))
    if path.name and len(os.fsencode(path.name)) > limit:
        raise InputError(_short(path), f"cannot write: the {'folder' if folder else 'file'} name is "
                                       f"{len(os.fsencode(path.name))} bytes, more than this file system's "
                                       f"limit of {limit}")
    real = os.path.realpath(path)
    if any(real == p or real.startswith(p + "/") for p in PSEUDO_FS):
        raise InputError(path, "cannot write: it is under a kernel pseudo file system (/proc, /sys), "
                               "not a place for files")
    for up in path.parents:
        try:
            if up.exists() and not up.is_dir():
                raise InputError(path, f"cannot write: '{up}' is a file, not a folder")
        except OSError:
            break
    try:
        st = os.stat(path)
    except OSError:
        return
    if folder and not stat.S_ISDIR(st.st_mode):
        kind = "a file" if stat.S_ISREG(st.st_mode) else _kind(st.st_mode)
        raise InputError(path, f"{label}names {kind}, not a folder")
    if not folder and not stat.S_ISREG(st.st_mode):
        extra = f" (the symbolic link points at {real})" if path.is_symlink() else ""
        if stat.S_ISDIR(st.st_mode):
            raise InputError(path, f"{label}names a folder{extra}, not a file")
        raise InputError(path, f"{label}is {_kind(st.st_mode)}{extra}; refusing to replace it, "
                               "choose a regular file name")


def _existing_ancestor(folder: Path) -> Path:
    for f in (folder, *folder.absolute().parents):
        try:
            if f.is_dir():
                return f
        except OSError:
            continue
    return Path("/")


def check_folder_target(path: str | os.PathLike, *, what: str | None = None) -> Path:
    """Check before any work that ``path`` can become an output *folder* (``--report``,
    ``--images``, ``study --out``): absent or a folder, its parent a writable folder (probed),
    not under ``/proc`` or ``/sys``, a name the file system takes.  Raises :class:`InputError`."""
    path = Path(path)
    label = f"{what} " if what else ""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise InputError(path, f"cannot write: a part of '{path.parent}' is a file, not a folder") from None
    except OSError as exc:
        raise InputError(_short(path), f"cannot write: {exc.strerror or exc}") from None
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise InputError(path, f"{label}names {_kind(st.st_mode) if not stat.S_ISREG(st.st_mode) else 'a file'}, "
                               "not a folder")
    # the folder is staged beside itself and renamed: its parent must take a new entry
    if len(os.fsencode(path.name)) > _name_max(path.parent if str(path.parent) else Path(".")):
        raise InputError(_short(path), "cannot write: the folder name is longer than this file system allows")
    try:
        check_target(path.parent / f"{_TMP_PREFIX}probe", what=what)
    except InputError as exc:
        raise InputError(_short(path), exc.problem) from None
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path to write to; on success it is renamed onto ``path``.

    ``path`` is checked with :func:`check_target` first (a symbolic link is written through to
    its target; a folder, FIFO or device is refused).  ``suffix`` defaults to the target's own
    suffix, so libraries that pick a format by file extension (OpenEXR, matplotlib) still see
    ``.exr`` or ``.png``.  An existing target keeps its permission bits; a new one gets 0644.
    """
    target = check_target(path, probe=False)
    if suffix is None:
        suffix = ".tmp" + target.suffix[:16]
    clean_leftovers(target.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"{_TMP_PREFIX}{os.getpid()}-", suffix=suffix, dir=target.parent)
    except OSError as exc:
        raise InputError(path, f"cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        try:
            mode = stat.S_IMODE(os.stat(target).st_mode)
        except OSError:
            mode = 0o644
        os.chmod(tmp, mode)
        check_target(path, probe=False)   # still a regular file (or absent) at the rename
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def leftovers(folder: str | os.PathLike) -> list[Path]:
    """Temporary files of writers in ``folder`` (``.localshade-<pid>-*``), live or dead."""
    folder = Path(folder)
    try:
        return sorted(p for p in folder.iterdir() if p.name.startswith(_TMP_PREFIX))
    except OSError:
        return []


_PID = re.compile(re.escape(_TMP_PREFIX) + r"(\d+)-")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:       # exists, owned by someone else
        return True
    return True


def clean_leftovers(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of writers that no longer run (killed mid-write); return them.

    A temporary name carries its writer's process id; a file whose process is gone can never be
    renamed into place.  Files of live processes (a concurrent writer) are left alone.
    """
    removed = []
    for p in leftovers(folder):
        m = _PID.match(p.name)
        if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed
