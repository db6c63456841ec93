"""Reading traversed Mitsuba values (``mi.traverse``) as plain Python: RGB triples, 4×4 matrices,
transformed points and directions.  Shared by the light, mesh and sensor import."""
from __future__ import annotations

import numpy as np


def vec3(v):
    a = np.array(v, dtype=np.float64).reshape(-1)
    return tuple(float(x) for x in a[:3]) if a.size >= 3 else (float(a[0]),) * 3


def rgb(params, key, default=None):
    if key not in params:
        return default
    a = np.array(params[key], dtype=np.float64).reshape(-1)
    return (float(a[0]),) * 3 if a.size == 1 else tuple(float(x) for x in a[:3])


def xform_point(m, p):
    r = m @ np.array([p[0], p[1], p[2], 1.0])
    return tuple(float(x) for x in r[:3] / r[3])


def xform_dir(m, d):
    r = m[:3, :3] @ np.array(d, dtype=np.float64)
    n = np.linalg.norm(r)
    return tuple(float(x) for x in r / n)


def matrix(t):
    return np.array(t.matrix, dtype=np.float64).reshape(-1, 4, 4)[0]


