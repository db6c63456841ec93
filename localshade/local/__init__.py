"""The local (Phong) renderer.

============================  ===============================================================
``config``                    the typed local-model configuration and its presets
``description``               the local scene description (plain dataclasses of Dr.Jit arrays)
``scene_import``              Mitsuba scene → local scene description
``materials``                 Mitsuba BSDF → local Phong parameters (the mapping table)
``lights``                    point/spot/directional lights: attenuation, spot falloff, flaps
``illumination``              ambient, Lambert, Phong and Blinn-Phong terms
``shading``                   unlit / flat / Gouraud / Phong shading and interpolation
``integrator``                the ``local_phong`` Mitsuba integrator plugin
``render``                    render a scene with it into a Frame (pass schedule, provenance)
============================  ===============================================================
"""
