"""Cryptomatte ID mattes (specification 1.2.0, Psyop): encoder and decoder.

A Cryptomatte *type* (e.g. ``CryptoObject``) is a set of RGBA layers ``{typename}00``,
``{typename}01``, … in a multichannel EXR.  Layer ``{typename}NN`` holds the IDs and coverages of
ranks ``2N`` and ``2N+1`` of every pixel::

    {typename}NN.R  ID of rank 2N        {typename}NN.G  its coverage
    {typename}NN.B  ID of rank 2N+1      {typename}NN.A  its coverage

An ID is the 32-bit MurmurHash3 (x86_32, seed 0) of the UTF-8 name, stored as a float32 with the
same bits except that an exponent of 0 or 255 (denormals, zeros, inf, NaN) gets its lowest bit
toggled (``uint32_to_float32``).  Coverage is the summed filter weight of the pixel's samples with
that ID over the total weight of the pixel's samples (here: a box filter, so the fraction of the
samples); IDs are ranked by coverage, highest first, so rank 0 is the ID that covers most.  A
sample that hits nothing has no ID (hash 0 in the specification) and no entry.  The header holds,
for a key of at most 7 characters (here the first 7 hex digits of the hash of the type name, the
specification's suggestion)::

    cryptomatte/<key>/name        the type name (e.g. CryptoObject)
    cryptomatte/<key>/hash        MurmurHash3_32
    cryptomatte/<key>/conversion  uint32_to_float32
    cryptomatte/<key>/manifest    JSON {name: "%08x" of the float's bits}
    cryptomatte/<key>/manif_file  (instead of manifest) a JSON file relative to the EXR's folder

The deprecated preview layer ``{typename}.RGB`` is not written (the specification allows
skipping it); decoders here ignore it.  Decoding accepts channel suffixes ``R/G/B/A``,
``r/g/b/a`` and ``red/green/blue/alpha`` (all occur in the specification's sample images).

Reference: Jonah Friedman, Andrew C. Jones, "Fully automatic ID mattes with support for motion
blur and transparency", SIGGRAPH 2015 poster; Cryptomatte specification 1.2.0
(github.com/Psyop/Cryptomatte, ``specification/cryptomatte_specification.pdf``).
"""
from __future__ import annotations

import json
import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from localshade.errors import InputError

HASH = "MurmurHash3_32"
CONVERSION = "uint32_to_float32"
#: ranks written per type (the specification's suggested default: 6 ranks = 3 layers)
DEFAULT_LEVELS = 6
OBJECT = "CryptoObject"
MATERIAL = "CryptoMaterial"

_SUFFIXES = (("R", "G", "B", "A"), ("r", "g", "b", "a"), ("red", "green", "blue", "alpha"))


# ---- ID generation -----------------------------------------------------------------------
def murmurhash3_32(data: bytes | str, seed: int = 0) -> int:
    """MurmurHash3_x86_32 (Austin Appleby, public domain) of ``data`` (str: its UTF-8 bytes).

    Returns the unsigned 32-bit hash.  Spec 1.2.0's examples: ``"torus"`` → 4053562365,
    ``"равнина"`` → 2518896926.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    c1, c2, mask = 0xCC9E2D51, 0x1B873593, 0xFFFFFFFF
    h = seed & mask
    n_blocks = len(data) // 4
    for (k,) in struct.iter_unpack("<I", data[:4 * n_blocks]):
        k = (k * c1) & mask
        k = ((k << 15) | (k >> 17)) & mask
        k = (k * c2) & mask
        h ^= k
        h = ((h << 13) | (h >> 19)) & mask
        h = (h * 5 + 0xE6546B64) & mask
    tail = data[4 * n_blocks:]
    k = 0
    for i, byte in enumerate(tail):
        k |= byte << (8 * i)
    if tail:
        k = (k * c1) & mask
        k = ((k << 15) | (k >> 17)) & mask
        k = (k * c2) & mask
        h ^= k
    h ^= len(data)
    h ^= h >> 16
    h = (h * 0x85EBCA6B) & mask
    h ^= h >> 13
    h = (h * 0xC2B2AE35) & mask
    h ^= h >> 16
    return h


def uint32_to_float32(h: int) -> float:
    """The specification's conversion: the hash's bits as a float32, exponent kept in [1, 254]."""
    exponent = (h >> 23) & 0xFF
    if exponent in (0, 255):
        h ^= 1 << 23
    return struct.unpack("<f", struct.pack("<I", h & 0xFFFFFFFF))[0]


def float32_bits(value: float) -> int:
    """The 32 bits of a float32 (what a manifest's hex string spells)."""
    return struct.unpack("<I", struct.pack("<f", value))[0]


def name_id(name: str) -> float:
    """The float32 ID of ``name``: ``uint32_to_float32(murmurhash3_32(name))``."""
    return uint32_to_float32(murmurhash3_32(name))


def manifest_hex(name: str) -> str:
    """The manifest value of ``name``: 8 lower-case hex digits of its float ID's bits."""
    return f"{float32_bits(name_id(name)):08x}"


def type_key(typename: str) -> str:
    """Metadata key of a type: the first 7 hex digits of MurmurHash3_32 of its name."""
    return f"{murmurhash3_32(typename):08x}"[:7]


# ---- Encoder -----------------------------------------------------------------------------
def encode(typename: str, names: list[str], pixel: np.ndarray, index: np.ndarray, weight: np.ndarray,
           *, width: int, height: int, total_weight, levels: int = DEFAULT_LEVELS):
    """Rank the IDs of every pixel and return ``(channels, attributes)`` for a Frame.

    Parameters
    ----------
    typename : str
        Cryptomatte type, e.g. ``CryptoObject``.
    names : list of str
        Name of every ID index (hashed for the pixels and the manifest).
    pixel, index, weight : arrays of equal length
        Sparse sample weights: pixel ``pixel[k]`` (row-major) holds ID ``names[index[k]]`` with
        summed filter weight ``weight[k]``; one entry per (pixel, ID).
    total_weight : float or H×W array
        Summed weight of all the pixel's samples (hits or not): coverage = weight / total.
    levels : int
        Ranks to write (even; ``levels / 2`` RGBA layers).  IDs beyond are dropped (the
        coverage they had is then missing from the pixel's sum).

    Ranking: coverage descending, ties by ascending ID index (deterministic).
    """
    if levels < 2 or levels % 2:
        raise ValueError(f"cryptomatte levels must be a positive even number, got {levels}")
    npix = width * height
    pixel = np.asarray(pixel, np.int64)
    index = np.asarray(index, np.int64)
    weight = np.asarray(weight, np.float64)
    total = np.broadcast_to(np.asarray(total_weight, np.float64), (height, width)).reshape(-1)
    order = np.lexsort((index, -weight, pixel))
    pixel, index, weight = pixel[order], index[order], weight[order]
    first = np.searchsorted(pixel, pixel, side="left")
    rank = np.arange(len(pixel)) - first
    keep = rank < levels
    ids = np.zeros((npix, levels), np.float32)
    cov = np.zeros((npix, levels), np.float32)
    hashes = np.array([name_id(n) for n in names], dtype=np.float32)
    p, r, i = pixel[keep], rank[keep], index[keep]
    ids[p, r] = hashes[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        cov[p, r] = np.where(total[p] > 0, weight[keep] / total[p], 0.0)
    channels = {}
    for layer in range(levels // 2):
        pre = f"{typename}{layer:02d}"
        for c, (col, arr) in zip("RGBA", ((2 * layer, ids), (2 * layer, cov), (2 * layer + 1, ids),
                                          (2 * layer + 1, cov))):
            channels[f"{pre}.{c}"] = np.ascontiguousarray(arr[:, col].reshape(height, width))
    key = type_key(typename)
    manifest = {n: manifest_hex(n) for n in names}
    attributes = {f"cryptomatte/{key}/name": typename, f"cryptomatte/{key}/hash": HASH,
                  f"cryptomatte/{key}/conversion": CONVERSION,
                  f"cryptomatte/{key}/manifest": json.dumps(manifest, ensure_ascii=False, sort_keys=True)}
    return channels, attributes


# ---- Decoder -----------------------------------------------------------------------------
@dataclass
class CryptomatteType:
    """One Cryptomatte type found in a file: its metadata and its ranked layers."""

    key: str
    name: str
    hash: str
    conversion: str
    #: name → hex bits (from ``manifest`` or the sidecar ``manif_file``); may be empty
    manifest: dict[str, str] = field(default_factory=dict)
    #: (id channel, coverage channel) of every rank, rank 0 first
    ranks: list[tuple[str, str]] = field(default_factory=list)


def _attr_text(v) -> str:
    return v.decode("utf-8") if isinstance(v, bytes) else str(v)


def find_types(channels, attributes, *, exr_path: str | os.PathLike | None = None) -> dict[str, CryptomatteType]:
    """Every Cryptomatte type described in ``attributes`` (name → type), with its rank channels.

    ``attributes`` may carry keys with or without a Nuke-style ``exr/`` prefix.  A sidecar
    ``manif_file`` is read relative to ``exr_path``'s folder (spec 1.2.0: relative paths only).
    Raises :class:`InputError` for an unsupported hash or conversion, or a type without layers.
    """
    meta: dict[str, dict[str, str]] = {}
    for k, v in attributes.items():
        m = re.fullmatch(r"(?:exr/)?cryptomatte/([^/]{1,7})/(\w+)", k)
        if m:
            meta.setdefault(m.group(1), {})[m.group(2)] = _attr_text(v)
    where = str(exr_path) if exr_path is not None else "<frame>"
    out = {}
    for key, md in meta.items():
        name = md.get("name")
        if not name:
            raise InputError(where, f"cryptomatte/{key} has no name")
        hash_, conv = md.get("hash", HASH), md.get("conversion", CONVERSION)
        if hash_ != HASH or conv != CONVERSION:
            raise InputError(where, f"cryptomatte '{name}': unsupported hash/conversion {hash_}/{conv} "
                                    f"(only {HASH}/{CONVERSION} exist in spec 1.2.0)")
        manifest = {}
        if "manifest" in md:
            manifest = json.loads(md["manifest"])
        elif "manif_file" in md and exr_path is not None:
            side = Path(exr_path).parent / md["manif_file"]
            if side.is_file():
                manifest = json.loads(side.read_text(encoding="utf-8"))
        ranks = []
        layer = 0
        while True:
            pre = f"{name}{layer:02d}."
            suffix = next((s for s in _SUFFIXES if all(pre + c in channels for c in s)), None)
            if suffix is None:
                break
            ranks += [(pre + suffix[0], pre + suffix[1]), (pre + suffix[2], pre + suffix[3])]
            layer += 1
        if not ranks:
            raise InputError(where, f"cryptomatte '{name}' has no {name}00 layer")
        out[name] = CryptomatteType(key, name, hash_, conv, manifest, ranks)
    return out


def id_coverage(channels, ctype: CryptomatteType) -> dict[int, np.ndarray]:
    """Coverage of every ID present in the pixels: float bits (uint32) → H×W coverage."""
    out: dict[int, np.ndarray] = {}
    for id_ch, cov_ch in ctype.ranks:
        ids = np.ascontiguousarray(channels[id_ch], dtype=np.float32)
        cov = np.asarray(channels[cov_ch], dtype=np.float32)
        bits = ids.view(np.uint32)
        present = (bits != 0) & (cov != 0)
        for b in np.unique(bits[present]):
            m = bits == b
            acc = out.setdefault(int(b), np.zeros(ids.shape, np.float32))
            acc[m] += cov[m]
    return out


def decode(frame, typename: str = OBJECT, *, exr_path=None) -> dict[str, np.ndarray]:
    """Mattes of a Frame's Cryptomatte type: name → H×W coverage.

    Names come from the manifest; an ID in the pixels that the manifest lacks is named by its
    8-digit hex bits (spec: decoders must not rely on the manifest).
    """
    types = find_types(frame.channels, frame.attributes, exr_path=exr_path)
    if typename not in types:
        have = ", ".join(types) or "none"
        raise InputError(exr_path or "<frame>", f"no Cryptomatte type '{typename}' (have: {have})")
    ctype = types[typename]
    by_bits = {int(v, 16): k for k, v in ctype.manifest.items()}
    return {by_bits.get(b, f"{b:08x}"): cov for b, cov in id_coverage(frame.channels, ctype).items()}


def matte(frame, names: str | list[str], typename: str = OBJECT, *, exr_path=None) -> np.ndarray:
    """The summed coverage of ``names`` (a keyable matte, H×W), as a compositor's picker builds it."""
    names = [names] if isinstance(names, str) else list(names)
    mattes = decode(frame, typename, exr_path=exr_path)
    h, w = next(iter(frame.channels.values())).shape
    out = np.zeros((h, w), np.float32)
    for n in names:
        if n in mattes:
            out += mattes[n]
    return out
