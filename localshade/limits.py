"""Bounds on the numbers a user can pass (CLI, suite and study files), stated once.

``spp`` is bounded so that Mitsuba's samplers neither overflow nor hang (its stratified sampler
loops forever at 2³²−1).  ``seed`` is bounded to 31 bits; the per-pass seeds of a split render
(``(seed + i·PASS_SEED_STRIDE) mod 2³²``, see :mod:`localshade.local.render`) always fit
Mitsuba's 32-bit seed and stay distinct within one render, the stride being odd.
"""
from __future__ import annotations

from localshade.errors import InputError

#: most samples per pixel accepted anywhere (2²⁰)
MAX_SPP = 1 << 20
#: largest seed accepted anywhere
MAX_SEED = (1 << 31) - 1
#: most segments of a tessellated sphere (4097 × 2049 vertices, ~16.8 M triangles, ~0.6 GiB)
MAX_TESSELLATE = 4096
#: longest path of ``--integrator path`` (Mitsuba: -1 = unbounded)
MAX_DEPTH = 1024


def _int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_spp(value, where: str) -> int:
    """``value`` as an int in 1 … :data:`MAX_SPP`, else :class:`InputError` naming ``where``."""
    if not _int(value) or not 1 <= value <= MAX_SPP:
        raise InputError(where, f"spp must be an integer in 1 … {MAX_SPP}, got {value!r}")
    return value


def check_seed(value, where: str) -> int:
    """``value`` as an int in 0 … :data:`MAX_SEED`, else :class:`InputError` naming ``where``."""
    if not _int(value) or not 0 <= value <= MAX_SEED:
        raise InputError(where, f"seed must be an integer in 0 … {MAX_SEED}, got {value!r}")
    return value


def check_tessellate(value, where: str) -> int:
    """0 (no tessellation) or 3 … :data:`MAX_TESSELLATE` segments."""
    if not _int(value) or not (value == 0 or 3 <= value <= MAX_TESSELLATE):
        raise InputError(where, f"must be 0 (off) or an integer in 3 … {MAX_TESSELLATE} segments, got {value!r}")
    return value


def check_max_depth(value, where: str) -> int:
    """-1 (unbounded, as in Mitsuba) or 1 … :data:`MAX_DEPTH`."""
    if not _int(value) or not (value == -1 or 1 <= value <= MAX_DEPTH):
        raise InputError(where, f"must be -1 (unbounded) or an integer in 1 … {MAX_DEPTH}, got {value!r}")
    return value
