"""Differentiable image losses in Dr.Jit, the same formulas as :mod:`localshade.measure.metrics`.

Each loss takes the reference first and the test second, as lists of ``mi.Float`` channels (one
row-major value per pixel), and a per-pixel weight ``w`` (1 = measured, 0 = excluded: the mask
of :func:`localshade.measure.compare.build_mask`); averages run over the measured pixels and
all channels, N·C terms:

==========  ===========================================  ===========================
name        formula (Δ = t − r)                          gradient
==========  ===========================================  ===========================
``relmse``  mean Δ²/(r² + ε), ε = 1e-2 (radiance²)       smooth
``rmse``    sqrt(mean Δ²)                                smooth where Δ ≠ 0
``mae``     mean |Δ|                                     sub-gradient sign(Δ)
``smape``   mean |Δ|/(|t| + |r| + ε), ε = 1e-2           sub-gradient at Δ = 0
==========  ===========================================  ===========================

relMSE: Rousselle, Knaus and Zwicker 2011; SMAPE as in Vogels et al. 2018.  Evaluated in
float32 (the metrics module uses float64: values agree to ~1e-6 relative).
"""
from __future__ import annotations

from localshade.errors import InputError
from localshade.measure.metrics import RELMSE_EPS, SMAPE_EPS, spec

LOSSES = ("relmse", "rmse", "mae", "smape")
DEFAULT_EPS = {"relmse": RELMSE_EPS, "smape": SMAPE_EPS}


def check_loss(name: str, eps=None) -> dict:
    """Validate a loss name and ε; return ``{"name", "formula", "eps"}`` (the stated parameters)."""
    if name not in LOSSES:
        raise InputError("--metric", f"'{name}' has no gradient here (choose from {', '.join(LOSSES)})")
    if eps is not None and name not in DEFAULT_EPS:
        raise InputError("--eps", f"metric '{name}' takes no ε")
    e = DEFAULT_EPS.get(name) if eps is None else float(eps)
    if e is not None and not (e > 0 and e < float("inf")):
        raise InputError("--eps", f"must be a finite number > 0, got {eps!r}")
    out = {"name": name, "formula": spec(name).formula}
    if e is not None:
        out["eps"] = e
    return out


def loss(dr, name: str, reference, test, w, count: int, eps=None):
    """The loss ``name`` as a one-element Dr.Jit float (differentiable in ``test``)."""
    total = 0.0
    for r, t in zip(reference, test):
        d = t - r
        if name == "relmse":
            term = d * d / (r * r + eps)
        elif name == "rmse":
            term = d * d
        elif name == "mae":
            term = dr.abs(d)
        else:  # smape
            term = dr.abs(d) / (dr.abs(t) + dr.abs(r) + eps)
        total = total + dr.sum(w * term)
    value = total / float(count * len(reference))
    return dr.sqrt(value) if name == "rmse" else value
