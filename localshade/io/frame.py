"""The frame: one rendered image with its layers, the currency between renderers and comparisons.

A :class:`Frame` is a set of named float32 channels of one size, named as in EXR
(``R``, ``G``, ``B``, ``A`` for the beauty; ``layer.C`` for the rest) plus header attributes.

Layers a local render writes (the full contract, with the compositor convention behind each
channel, is ``docs/exr-layers.md``; radiance in W·m⁻²·sr⁻¹ per RGB channel unless noted):

=============  ===============================================================================
``R,G,B,A``    beauty radiance; ``A`` is coverage (fraction of the pixel's samples that hit a
               surface: 0 over a visible sky, whose radiance stays in R,G,B)
``Z``          depth: camera-space z of the nearest hitting sample, scene units; 1e10 where
               nothing is hit (OpenEXR's reserved name, which OpenImageIO reads as depth)
``ambient``    the ambient term, :math:`\\tfrac{1}{\\pi} K_a I_a`
``diffuse``    the Lambert term summed over lights
``specular``   the specular term summed over lights (ambient + diffuse + specular = beauty)
``albedo``     :math:`K_d` (diffuse reflectance, unitless)
``N``          unit shading normal in world space (X, Y, Z), renormalised after averaging
``P``          world-space hit position in scene units (mean of the hitting samples)
``light_K``    per-light contribution (optional), ``K`` a sanitized emitter id;
               ambient + emission + Σ light_K = beauty
``Crypto*NN``  Cryptomatte ID mattes (optional; :mod:`localshade.io.cryptomatte`)
``variance``   per-pixel sample variance of the beauty (references)
=============  ===============================================================================
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

BEAUTY = ("R", "G", "B", "A")
RGB = ("R", "G", "B")
XYZ = ("X", "Y", "Z")


@dataclass
class Frame:
    """Named float32 channels of one size (H×W) plus string/number header attributes."""

    channels: dict[str, np.ndarray]
    attributes: dict[str, object] = field(default_factory=dict)

    def __post_init__(self):
        shapes = {c.shape for c in self.channels.values()}
        if len(shapes) > 1:
            raise ValueError(f"channels differ in size: {sorted(shapes)}")
        for k, v in list(self.channels.items()):
            if v.ndim != 2:
                raise ValueError(f"channel {k} must be 2-D (H×W), got shape {v.shape}")
            self.channels[k] = np.ascontiguousarray(v, dtype=np.float32)

    # ---- shape -----------------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        h, w = next(iter(self.channels.values())).shape
        return w, h

    # ---- layers ----------------------------------------------------------------------
    def layers(self) -> list[str]:
        """Layer names in order; ``""`` is the beauty."""
        out: list[str] = []
        for name in self.channels:
            layer = name.rpartition(".")[0]
            if layer not in out:
                out.append(layer)
        return out

    def has_layer(self, layer: str) -> bool:
        return layer in self.layers()

    def layer_channels(self, layer: str) -> list[str]:
        """Channel suffixes of ``layer`` in file order (e.g. ``['R','G','B']``)."""
        out = []
        for name in self.channels:
            owner, _, suffix = name.rpartition(".")
            if owner == layer:
                out.append(suffix)
        return out

    def layer(self, layer: str, names: tuple[str, ...] | None = None) -> np.ndarray:
        """The layer as an H×W×C array (C = len(names)); beauty RGB for ``""``."""
        if names is None:
            avail = self.layer_channels(layer)
            names = tuple(c for c in (RGB if layer == "" else avail) if c in avail) or tuple(avail)
        pre = f"{layer}." if layer else ""
        missing = [pre + n for n in names if pre + n not in self.channels]
        if missing:
            raise KeyError(f"frame has no channel(s) {', '.join(missing)}")
        return np.stack([self.channels[pre + n] for n in names], axis=-1)

    @property
    def rgb(self) -> np.ndarray:
        """Beauty radiance, H×W×3."""
        return self.layer("", RGB)

    @property
    def alpha(self) -> np.ndarray:
        """Coverage, H×W (ones when the frame has no A channel)."""
        a = self.channels.get("A")
        return np.ones(self.rgb.shape[:2], np.float32) if a is None else a

    def set_layer(self, layer: str, data: np.ndarray, names: tuple[str, ...]) -> None:
        """Store an H×W×C array as channels ``layer.names[i]``."""
        data = np.asarray(data, np.float32)
        if data.ndim == 2:
            data = data[..., None]
        if data.shape[-1] != len(names):
            raise ValueError(f"layer {layer}: {data.shape[-1]} channels but {len(names)} names")
        pre = f"{layer}." if layer else ""
        for i, n in enumerate(names):
            self.channels[pre + n] = np.ascontiguousarray(data[..., i], dtype=np.float32)

    def copy(self) -> "Frame":
        return Frame({k: v.copy() for k, v in self.channels.items()}, dict(self.attributes))
