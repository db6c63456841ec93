"""Atomic output files: write to a temporary name beside the target, then rename.

A reader never sees a partial file, and an interrupted run (an exception, Ctrl-C, a killed
process) leaves the target as it was.  ``os.replace`` is atomic on POSIX within one file system,
which is why the temporary file lives in the target's own folder.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from localshade.errors import InputError


def _check_parent(path: Path) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(path, f"cannot write: folder '{parent}' does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(path, f"cannot write: folder '{parent}' is not writable")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path to write to; on success it is renamed onto ``path``.

    ``suffix`` defaults to the target's own suffix, so libraries that pick a format by file
    extension (OpenEXR, matplotlib) still see ``.exr`` or ``.png``.
    """
    path = Path(path)
    _check_parent(path)
    if suffix is None:
        suffix = ".tmp" + path.suffix
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))
