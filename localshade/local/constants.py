"""Per-render numbers as kernel inputs, made once: :func:`opaque` is ``dr.opaque`` with a cache.

Light parameters, the ambient colour and the camera row enter the render kernel as opaque
one-element arrays (:func:`drjit.opaque`), not literals, so that new values compile nothing
(:mod:`~localshade.local.lights`).  Each ``dr.opaque`` call evaluates its value on the device (a
``Memset`` launch on the LLVM backend: 0.02–0.4 ms each on a loaded machine), and a render of 4
point lights made about 30 of them — again for every render of the same scene.  :func:`opaque`
keeps the arrays it made (the last :data:`CACHE_SIZE`), keyed by type and value bits (``-0.0`` is
not ``0.0``): a repeated render launches none, and a changed value (a light sweep) makes a new
array of the same type.

The kernel must not depend on the values: two inputs that happen to be equal (two lights of one
intensity) must stay two kernel inputs, or a sweep that makes them differ would compile a new
kernel.  So one kernel never receives the same cached array twice: :func:`new_kernel` (called
where a kernel's tracing starts, ``local_phong.sample``) starts a new set of handed-out arrays,
and a value asked for again within it gets another array.  Each call returns a new Python object
(callers may update it in place).
"""
from __future__ import annotations

import threading

from localshade import runtime

runtime.init()  # Mitsuba types below need the variant set (and libLLVM found) first

import drjit as dr  # noqa: E402

#: arrays kept (a few per light; a sweep over many values drops the oldest)
CACHE_SIZE = 4096

_cache: dict = {}            # (type, value bits) -> [arrays], insertion order = age
_lock = threading.Lock()
_local = threading.local()   # .used: ids of the arrays handed to the kernel being traced


def _bits(value) -> tuple:
    items = tuple(value) if hasattr(value, "__iter__") else (value,)
    return tuple(x if isinstance(x, (bool, int)) else float(x).hex() for x in items)


def new_kernel() -> None:
    """Start tracing a new kernel (in this thread): every cached array may be handed out again."""
    _local.used = set()


def opaque(cls, value):
    """``dr.opaque(cls, value)``, reusing an array of the same type and value made before (but
    none already handed out since :func:`new_kernel`)."""
    key = (cls, _bits(value))
    used = getattr(_local, "used", None)
    if used is None:
        used = _local.used = set()
    found = None
    with _lock:
        for arr in _cache.get(key, ()):
            if id(arr) not in used:
                found = arr
                break
    if found is None:
        found = dr.opaque(cls, value)
        with _lock:
            _cache.setdefault(key, []).append(found)
            _trim()
    used.add(id(found))
    return cls(found)


def _trim() -> None:
    n = sum(len(v) for v in _cache.values())
    while n > CACHE_SIZE and _cache:
        key = next(iter(_cache))
        n -= len(_cache.pop(key))
