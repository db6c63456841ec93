"""JSON of a ``localshade check`` run (:meth:`~localshade.ci.results.CheckResult.to_dict`), strict:
non-finite numbers are the strings ``"inf"``, ``"-inf"``, ``"nan"``."""
from __future__ import annotations

import os

from localshade.io import atomic
from localshade.io.jsonio import dumps
from localshade.ci.results import CheckResult

__all__ = ["to_json", "write_json"]


def to_json(result: CheckResult, *, indent: int | None = 2) -> str:
    """The run as JSON (strict: non-finite numbers are the strings ``"inf"``, ``"-inf"``, ``"nan"``)."""
    return dumps(result.to_dict(), indent=indent)


def write_json(result: CheckResult, path: str | os.PathLike) -> None:
    """Write :func:`to_json` to ``path`` atomically."""
    atomic.write_text(path, to_json(result))
