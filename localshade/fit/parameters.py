"""What a fit may change, where it starts, and the ranges it is kept in.

=============  ==========================  ====================  ================================
name           per                         optimised as          valid range (projected after
                                                                 every Adam step)
=============  ==========================  ====================  ================================
``kd``         material (shape), RGB       Kd                    Kd ≥ 0
``ks``         material (shape), RGB       Ks                    Ks ≥ 0
``exponent``   material (shape)            u = ln n              n = eᵘ ∈ [N_MIN, N_MAX] (so n ≥ 0)
``intensity``  light (Mitsuba emitter),    v = ln s, I = s·I₀    s = eᵛ > 0
               RGB scale s of I₀
=============  ==========================  ====================  ================================

With ``energy_conserving`` the pair (Kd, Ks) of each channel is also kept in the triangle
Kd + Ks ≤ 1 by Euclidean projection (``docs/design.md`` §3: with the energy-normalised lobe,
ρd + ρs ≤ 1 is the phong BSDF's energy bound).

Start values: ``KEY=VALUE`` items, ``KEY`` one of the names above, optionally prefixed by a
material (shape) id or, for ``intensity``, a light id (``ball.exponent=10``); ``VALUE`` one
number (grey) or three (``kd=0.5,0.2,0.1``).  A comma-separated string splits into items, a
number without ``=`` continuing the previous value: ``"kd=0.5,0.2,0.1,exponent=10"``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from localshade.errors import InputError
from localshade.local.materials import N_MAX

PARAMS = ("kd", "ks", "exponent", "intensity")
DEFAULT_PARAMS = ("kd", "ks", "exponent")
#: smallest exponent the log parameterisation reaches (a practically flat lobe)
N_MIN = 1e-3
#: Adam step sizes, per optimised quantity (Adam's steps are about this size in that quantity)
LEARNING_RATES = {"kd": 0.02, "ks": 0.02, "log_exponent": 0.05, "log_intensity": 0.02}


def parse_params(text) -> tuple[str, ...]:
    """``"kd,ks"`` or a sequence → a tuple of parameter names (validated, in :data:`PARAMS` order)."""
    items = [p.strip() for p in (text.split(",") if isinstance(text, str) else text) if p.strip()]
    if not items:
        raise InputError("--params", f"no parameter named (choose from {', '.join(PARAMS)})")
    for p in items:
        if p not in PARAMS:
            raise InputError("--params", f"unknown parameter '{p}' (choose from {', '.join(PARAMS)})")
    return tuple(p for p in PARAMS if p in items)


@dataclass(frozen=True)
class StartValue:
    """One start value: ``target`` a material or light id, or ``None`` for every one."""

    target: str | None
    name: str
    value: tuple[float, ...]


def parse_start(items) -> list[StartValue]:
    """``KEY=VALUE`` items (see the module notes) → :class:`StartValue` records."""
    if items is None:
        return []
    if isinstance(items, dict):
        items = [f"{k}={v}" if not isinstance(v, (list, tuple)) else f"{k}=" + ",".join(str(x) for x in v)
                 for k, v in items.items()]
    if isinstance(items, str):
        items = [items]
    pairs: list[list] = []
    for chunk in items:
        for tok in str(chunk).split(","):
            tok = tok.strip()
            if not tok:
                continue
            if "=" in tok:
                k, v = tok.split("=", 1)
                pairs.append([k.strip(), [v.strip()]])
            elif pairs:
                pairs[-1][1].append(tok)
            else:
                raise InputError(f"--start {tok}", "expected KEY=VALUE")
    out = []
    for key, vals in pairs:
        target, _, name = key.rpartition(".")
        if name not in PARAMS:
            raise InputError(f"--start {key}", f"unknown parameter '{name}' (choose from {', '.join(PARAMS)})")
        try:
            nums = tuple(float(v) for v in vals)
        except ValueError:
            raise InputError(f"--start {key}", f"expected numbers, got '{','.join(vals)}'") from None
        if len(nums) not in (1, 3) or (name == "exponent" and len(nums) != 1):
            raise InputError(f"--start {key}", f"expected {'one number' if name == 'exponent' else 'one or three numbers'}, "
                                               f"got {len(nums)}")
        if not all(math.isfinite(x) and x >= 0 for x in nums):
            raise InputError(f"--start {key}", f"values must be finite and >= 0, got {','.join(vals)}")
        if name in ("exponent", "intensity") and not all(x > 0 for x in nums):
            raise InputError(f"--start {key}", f"{name} is optimised in log space: it must be > 0, got {','.join(vals)}")
        if name == "exponent" and not N_MIN <= nums[0] <= N_MAX:
            raise InputError(f"--start {key}", f"exponent must lie in [{N_MIN:g}, {N_MAX:g}], got {nums[0]:g}")
        out.append(StartValue(target or None, name, nums if len(nums) == 3 or name == "exponent" else nums * 3))
    return out


def project_pair(dr, kd, ks, free_kd, free_ks):
    """Euclidean projection of (Kd, Ks) per channel onto {Kd ≥ 0, Ks ≥ 0, Kd + Ks ≤ 1}.

    Only free entries move: with one of the two fixed, the free one is clamped to
    ``[0, 1 − fixed]``; a fixed pair that already exceeds 1 is left as mapped.
    """
    kd = dr.select(free_kd, dr.maximum(kd, 0.0), kd)
    ks = dr.select(free_ks, dr.maximum(ks, 0.0), ks)
    both = free_kd & free_ks
    # both free: move along (−1, −1) onto Kd + Ks = 1, then to the nearer vertex if outside
    d = dr.maximum(kd + ks - 1.0, 0.0) * 0.5
    a, b = kd - d, ks - d
    a_neg, b_neg = a < 0.0, b < 0.0
    a2 = dr.select(a_neg, 0.0, dr.select(b_neg, 1.0, a))
    b2 = dr.select(a_neg, 1.0, dr.select(b_neg, 0.0, b))
    kd_out = dr.select(both, a2, dr.select(free_kd & ~free_ks, dr.minimum(kd, dr.maximum(1.0 - ks, 0.0)), kd))
    ks_out = dr.select(both, b2, dr.select(free_ks & ~free_kd, dr.minimum(ks, dr.maximum(1.0 - kd, 0.0)), ks))
    return kd_out, ks_out
