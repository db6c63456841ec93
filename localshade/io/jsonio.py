"""Strict JSON for results: non-finite numbers as strings, NumPy scalars as Python numbers.

JSON has no NaN or infinity; results write them as ``"nan"``, ``"inf"``, ``"-inf"``, which
``float()`` reads back (:func:`number`).
"""
from __future__ import annotations

import json
import math
import os

import numpy as np


def jsonable(obj):
    """``obj`` with dict keys as strings, tuples as lists, NumPy scalars, arrays and paths converted,
    and non-finite floats as strings."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def dumps(obj, *, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj`` (see :func:`jsonable`), newline-terminated."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False) + "\n"


def number(v) -> float:
    """A JSON value back to a float (``"inf"`` → inf); None or text → nan."""
    if v is None:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def format_number(v, digits: int = 4) -> str:
    """A value for a text table: ``—`` for None, ``nan``/``inf``, else ``digits`` significant."""
    if v is None:
        return "—"
    v = float(v)
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"
