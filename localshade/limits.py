"""Bounds on the numbers a user can pass (CLI, suite and study files), stated once.

``spp`` is bounded so that Mitsuba's samplers neither overflow nor hang (its stratified sampler
loops forever at 2³²−1); ``seed`` so that the per-pass seeds of a split render
(``seed + i·PASS_SEED_STRIDE``) stay inside Mitsuba's 32-bit seed.
"""
from __future__ import annotations

from localshade.errors import InputError

#: most samples per pixel accepted anywhere (2²⁰)
MAX_SPP = 1 << 20
#: largest seed accepted anywhere (leaves room for the pass offsets of a split render)
MAX_SEED = (1 << 31) - 1


def check_spp(value, where: str) -> int:
    """``value`` as an int in 1 … :data:`MAX_SPP`, else :class:`InputError` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_SPP:
        raise InputError(where, f"spp must be an integer in 1 … {MAX_SPP}, got {value!r}")
    return value


def check_seed(value, where: str) -> int:
    """``value`` as an int in 0 … :data:`MAX_SEED`, else :class:`InputError` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise InputError(where, f"seed must be an integer in 0 … {MAX_SEED}, got {value!r}")
    return value
