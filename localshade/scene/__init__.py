"""Mitsuba scene access shared by both renderers: loading a scene file with the registered sensor
(``loading``: box filter, float32 film, resolution/spp overrides, memory budget) and the
tessellation of analytic spheres into meshes (``tessellation``)."""
