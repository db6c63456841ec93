"""Report folders: atomic publication (:func:`publish_folder`: a complete staging folder swapped onto
the target), the rule for replacing one (:func:`check_report_target`: only a previous report, marked
by :data:`MARKER`), and :class:`Assets`, the files of a report under construction."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from localshade.errors import InputError
from localshade.report.format import _u

__all__ = ["MARKER", "publish_folder", "check_report_target", "Assets", "clean_leftovers"]

#: File that marks a folder as a localshade report (so it may be replaced).
MARKER = ".localshade-report"


def clean_leftovers(folder: Path, prefix: str) -> None:
    """Remove staging folders ``folder/<prefix>*`` a killed writer left (``.report-*``, ``.plots-*``)."""
    for d in Path(folder).glob(prefix + "*"):
        if d.is_dir():
            shutil.rmtree(d, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two existing paths (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0


def publish_folder(staging: Path, target: Path) -> None:
    """Move the complete folder ``staging`` onto ``target`` (same file system), replacing it."""
    staging, target = Path(staging), Path(target)
    if target.exists():
        if _exchange(staging, target):
            shutil.rmtree(staging, ignore_errors=True)
            return
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.replace(target, old / "x")
        os.replace(staging, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staging, target)


def check_report_target(out: Path) -> None:
    if out.exists():
        if not out.is_dir():
            raise InputError(out, "report folder path is a file")
        if any(out.iterdir()) and not (out / MARKER).exists():
            raise InputError(out, "exists and is not a localshade report (no .localshade-report file); "
                                  "choose a new folder or empty it, it would be replaced")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(out, f"cannot write: folder '{parent}' does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(out, f"cannot write: folder '{parent}' is not writable")


class Assets:
    """Files of a report under construction: written under ``staging``, linked as ``prefix + rel``.

    ``link_root``: a folder the final page sits in; existing files inside it are linked in
    place instead of copied (a study's EXRs).
    """

    def __init__(self, staging: Path, prefix: str = "", link_root: Path | None = None):
        self.staging, self.prefix, self.link_root = Path(staging), prefix, link_root

    def path(self, rel: str) -> Path:
        p = self.staging / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def url(self, rel: str) -> str:
        return _u(self.prefix + rel)

    def existing(self, path) -> str | None:
        """URL of an existing file inside ``link_root``, else None."""
        if self.link_root is None or path is None:
            return None
        p = Path(path).resolve()
        root = self.link_root.resolve()
        if p.is_file() and root in p.parents:
            return _u(p.relative_to(root).as_posix())
        return None
