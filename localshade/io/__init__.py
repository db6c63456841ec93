"""Input/output with no rendering in it: the :class:`~localshade.io.frame.Frame` (beauty + layers),
OpenEXR reading and writing (``exr``), atomic writes and folder publishing (``atomic``), strict JSON
(``jsonio``).  The bottom layer: imports nothing else from localshade but ``errors``."""
