"""localshade — how far does the classic local illumination model depart from physically based
direct illumination?  A validation suite on Mitsuba 3 and Dr.Jit.

Data flows one way::

    scene file ─► local scene description ─► local render ─► Frame ─► EXR
    scene file ─► reference render (Mitsuba direct) ─────► Frame ─► EXR
    two Frames ─► comparison ─► thresholds (check) ─► report

Modules (one concept each):

==========================  =====================================================================
``runtime``                 libLLVM discovery, Mitsuba variant selection (call ``init()`` first)
``config``                  the typed local-model configuration and its presets
``scene_description``       the local scene description (plain dataclasses of Dr.Jit arrays)
``scene_import``            Mitsuba scene → local scene description
``materials``               Mitsuba BSDF → local Phong parameters (the mapping table)
``lights``                  point/spot/directional lights, attenuation, spot falloff, flaps
``illumination``            ambient, Lambert, Phong and Blinn-Phong terms
``shading``                 unlit / flat / Gouraud / Phong shading and interpolation
``integrator``              the ``local_phong`` Mitsuba integrator plugin
``phong_bsdf``              the energy-normalised ``phong`` Mitsuba BSDF plugin
``render`` / ``reference``  render a scene locally / with Mitsuba ``direct`` into a Frame
``frame`` / ``exr``         the Frame (beauty + layers) and its EXR input/output
``metrics`` / ``compare``   image metrics and reference-vs-test comparisons
``tessellation``            analytic spheres → UV-sphere meshes (for flat and Gouraud)
``ladder``                  the exactness ladder (departures attributed term by term)
``suite`` / ``cache``       CI suite files, the reference cache
``check``                   apply suite thresholds; JUnit/JSON output
``pytest_plugin``           suite cases as pytest items
``study`` / ``study_plots`` parameter sweeps and their plots
``report``                  static HTML reports
``cli``                     the ``localshade`` command (one module per subcommand)
==========================  =====================================================================
"""
from localshade._version import __version__


def init(variant: str | None = None):
    """Set up libLLVM and the Mitsuba variant, register the ``phong`` BSDF and the ``local_phong``
    integrator; return the ``mitsuba`` module.  Call it before loading a scene (as
    ``mi.set_variant`` in Mitsuba)."""
    from localshade.plugins import ready
    return ready(variant)


__all__ = ["__version__", "init"]
