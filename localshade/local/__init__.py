"""The local (Phong) renderer.

============================  ===============================================================
``config``                    the typed local-model configuration and its presets
``description``               the local scene description (plain dataclasses of Dr.Jit arrays)
``departures``                how each scene object is reproduced: exact / approximate / unsupported
``scene_import``              Mitsuba scene → local scene description (sensor, film, camera)
``light_import``              Mitsuba emitters → local lights and the ambient term
``mesh_import``               shapes, instances, meshes, vertex-normal rules
``materials``                 Mitsuba BSDF → local Phong parameters (the mapping table)
``traversal``                 reading ``mi.traverse`` values as plain Python
``lights``                    point/spot/directional lights: attenuation, spot falloff, flaps
``illumination``              ambient, Lambert, Phong and Blinn-Phong terms
``shading``                   unlit / flat / Gouraud / Phong shading and interpolation
``light_loop``                lights as data: every light in one symbolic loop over arrays
``integrator``                the ``local_phong`` Mitsuba integrator plugin
``film_bypass``               its 1-spp path that skips the film's image block (bit-identical)
``primary``                   the render's own camera samples: coverage, Z, Cryptomatte ids
``render``                    render a scene into a Frame (pass schedule, provenance)
============================  ===============================================================
"""
