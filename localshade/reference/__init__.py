"""The physically based reference: Mitsuba ``direct`` (or ``path``) renders registered with the
local ones (``direct``: the per-light sum for delta lights), the energy-normalised ``phong`` BSDF
plugin (``phong_bsdf``), and the one way to get a reference (``service``: settings → key → cache →
render) over the content-addressed reference cache (``cache``) and the scene fingerprint
(``fingerprint``)."""
