"""localshade — how far does the classic local illumination model depart from physically based
direct illumination?  A validation suite on Mitsuba 3 and Dr.Jit.

Data flows one way::

    scene file ─► local scene description ─► local render ─► Frame ─► EXR
    scene file ─► reference render (Mitsuba direct) ─────► Frame ─► EXR
    two Frames ─► comparison ─► thresholds (check) ─► report

Subpackages, lower layers first (imports flow one way, ``tests/test_architecture.py``):

==================  =============================================================================
``runtime``         libLLVM discovery, the Mitsuba variant; ``limits``: spp/seed bounds
``io``              the Frame, OpenEXR and Cryptomatte I/O, atomic writes, JSON, TOML schema
``scene``           loading a scene with the registered sensor; sphere tessellation
``local``           the local Phong renderer: model, scene import, departures, lights,
                    illumination, shading, the ``local_phong`` integrator
``reference``       the Mitsuba ``direct`` reference, the ``phong`` BSDF, the reference service/cache
``plugins``         registers ``phong`` and ``local_phong`` (:func:`init`)
``measure``         metrics, comparisons, the exactness ladder, error by object
``ci`` / ``study``  suites, check, JUnit/JSON, the pytest plugin / parameter studies
``fit``             the local model's parameters fitted by AD through the renderer
``report``          static HTML reports
``cli``             the ``localshade`` command
==================  =============================================================================
"""
from localshade._version import __version__


def init(variant: str | None = None):
    """Set up libLLVM and the Mitsuba variant, register the ``phong`` BSDF and the ``local_phong``
    integrator; return the ``mitsuba`` module.  Call it before loading a scene (as
    ``mi.set_variant`` in Mitsuba)."""
    from localshade.plugins import ready
    return ready(variant)


__all__ = ["__version__", "init"]
