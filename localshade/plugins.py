"""The one place that registers localshade's Mitsuba plugins: ``phong`` (BSDF) and ``local_phong``
(integrator).

Nothing in the library below imports this module; entry points (the CLI, the pytest plugin,
worker processes, :func:`localshade.init`) call :func:`ready` before they load a scene.
"""
from __future__ import annotations

from localshade import runtime

_registered_for: set[str] = set()


def register() -> None:
    """Register both plugins for the current Mitsuba variant (idempotent)."""
    import mitsuba as mi
    v = mi.variant()
    if v in _registered_for:
        return
    from localshade.local.integrator import LocalPhongIntegrator
    from localshade.reference.phong_bsdf import PhongBSDF
    mi.register_bsdf("phong", lambda props: PhongBSDF(props))
    mi.register_integrator("local_phong", lambda props: LocalPhongIntegrator(props))
    _registered_for.add(v)


def ready(variant: str | None = None):
    """:func:`localshade.runtime.init` (libLLVM, variant), then :func:`register`; return ``mitsuba``."""
    mi = runtime.init(variant)
    register()
    return mi
