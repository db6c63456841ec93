"""Register localshade's Mitsuba plugins for the current variant.

``local_phong`` (integrator) and ``phong`` (BSDF).  Called by :func:`localshade.runtime.init`.
"""
from __future__ import annotations

_registered_for: set[str] = set()


def register() -> None:
    import mitsuba as mi
    v = mi.variant()
    if v in _registered_for:
        return
    from .phong_bsdf import PhongBSDF
    mi.register_bsdf("phong", lambda props: PhongBSDF(props))
    try:
        from .integrator import LocalPhongIntegrator
    except ModuleNotFoundError as exc:  # while the integrator is being written
        if exc.name != "localshade.integrator":
            raise
    else:
        mi.register_integrator("local_phong", lambda props: LocalPhongIntegrator(props))
    _registered_for.add(v)
