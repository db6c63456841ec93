"""Reading traversed Mitsuba values (``mi.traverse``) as plain Python: RGB triples, 4×4 matrices,
transformed points and directions.  Shared by the light, mesh and sensor import."""
from __future__ import annotations

import numpy as np


def as_rgb(v, default=(0.0, 0.0, 0.0)):
    """A traversed value (Dr.Jit array of 1 or 3 floats, or a float) → RGB tuple (``default`` if None
    or unreadable)."""
    if v is None:
        return default
    try:
        a = np.array(v, dtype=np.float64).reshape(-1)
    except Exception:
        return default
    if a.size == 1:
        return (float(a[0]),) * 3
    if a.size >= 3:
        return tuple(float(x) for x in a[:3])
    return default


def as_scalar(v, default=0.0) -> float:
    """A traversed value → one float (the mean of its RGB channels)."""
    r = as_rgb(v, (default,) * 3)
    return float(sum(r) / 3.0)


def vec3(v):
    a = np.array(v, dtype=np.float64).reshape(-1)
    return tuple(float(x) for x in a[:3]) if a.size >= 3 else (float(a[0]),) * 3


def rgb(params, key, default=None):
    """``params[key]`` as an RGB tuple, ``default`` when absent."""
    if key not in params:
        return default
    return as_rgb(params[key], default)


def xform_point(m, p):
    r = m @ np.array([p[0], p[1], p[2], 1.0])
    return tuple(float(x) for x in r[:3] / r[3])


def xform_dir(m, d):
    r = m[:3, :3] @ np.array(d, dtype=np.float64)
    n = np.linalg.norm(r)
    return tuple(float(x) for x in r / n)


def matrix(t):
    return np.array(t.matrix, dtype=np.float64).reshape(-1, 4, 4)[0]


