"""OpenEXR input and output of :class:`~localshade.io.frame.Frame` (the official OpenEXR bindings).

Written files are scanline, float32, lossless (ZIP by default; PIZ, ZIPS, RLE, NONE on request;
DWAA/DWAB only when asked, since DWA is lossy on channels whose names end in R, G or B), carry
Rec. 709 / D65 ``chromaticities`` (linear sRGB primaries, what Mitsuba's RGB variants use) and
provenance as string attributes prefixed ``localshade:``.  Arrays are made C-contiguous float32
before they are handed to OpenEXR (a transposed view would be written wrong without an error).

Channel order in the file is alphabetical (an EXR rule); :func:`read_exr` restores beauty first.

Writing compresses chunks on OpenEXR's own thread pool (:func:`exr_threads`: one thread per CPU,
``LOCALSHADE_EXR_THREADS`` overrides, 0 writes on the calling thread only); the bytes written are
the same whatever the thread count (chunks are compressed independently and stored in line order).

Reading refuses, in one line, what it cannot take as a radiance image: multipart, deep and
mipmapped/ripmapped files, UINT channels, folders and other non-regular files.
"""
from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import numpy as np

from localshade.io import atomic
from localshade.errors import InputError
from localshade.io.frame import Frame

#: Rec. ITU-R BT.709 primaries and D65 white: (red x,y, green x,y, blue x,y, white x,y).
REC709_D65 = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)

_COMPRESSION = {
    "none": "NO_COMPRESSION", "rle": "RLE_COMPRESSION", "zips": "ZIPS_COMPRESSION",
    "zip": "ZIP_COMPRESSION", "piz": "PIZ_COMPRESSION",
    "dwaa": "DWAA_COMPRESSION", "dwab": "DWAB_COMPRESSION",
}
_STD_ATTRS = {"channels", "compression", "dataWindow", "displayWindow", "lineOrder",
              "pixelAspectRatio", "screenWindowCenter", "screenWindowWidth", "type",
              "chromaticities"}


def _attr_value(v):
    if isinstance(v, (str, int, float)) and not isinstance(v, bool):
        return v
    return json.dumps(v, sort_keys=True, default=str)


#: OpenEXR standard attributes written under their own names (not ``localshade:``-prefixed)
MATRIX_ATTRS = ("worldToCamera", "worldToNDC")
#: prefixes of other programs' conventions, kept as they are (Cryptomatte 1.2.0 metadata)
FOREIGN_PREFIXES = ("cryptomatte/",)


def header_attribute(key: str, value):
    """(header name, value) of one Frame attribute, as written to the EXR header.

    ``worldToCamera`` / ``worldToNDC`` are OpenEXR standard attributes of type M44f (a 4×4
    float32 matrix, Imath's row-vector convention); ``cryptomatte/<key>/…`` are Cryptomatte's
    own names.  Everything else is provenance, a string or number under ``localshade:<key>``
    unless the key already names its owner with a colon.
    """
    if key in MATRIX_ATTRS:
        m = np.asarray(value, dtype=np.float32)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError(f"{key} must be a finite 4x4 matrix, got shape {m.shape}")
        return key, np.ascontiguousarray(m)
    if key.startswith(FOREIGN_PREFIXES) or ":" in key:
        return key, _attr_value(value)
    return f"localshade:{key}", _attr_value(value)


_threads_set = False


def exr_threads() -> int:
    """Set (once) and return the size of OpenEXR's global thread pool used for writing."""
    global _threads_set
    import OpenEXR
    if not _threads_set:
        env = os.environ.get("LOCALSHADE_EXR_THREADS")
        try:
            n = int(env) if env is not None else (os.cpu_count() or 1)
        except ValueError:
            raise InputError("LOCALSHADE_EXR_THREADS", f"must be an integer >= 0, got {env!r}") from None
        OpenEXR.set_global_thread_count(max(0, min(n, 64)))
        _threads_set = True
    return int(OpenEXR.global_thread_count())


def write_exr(path: str | os.PathLike, frame: Frame, *, compression: str = "zip",
              half: bool = False) -> None:
    """Write ``frame`` to ``path`` atomically (temporary file, then rename).

    ``compression`` is one of ``none, rle, zips, zip, piz`` (lossless) or ``dwaa, dwab``
    (lossy).  ``half`` stores float16 instead of float32.
    """
    import OpenEXR

    if compression not in _COMPRESSION:
        raise InputError(path, f"unknown EXR compression '{compression}' (choose from {', '.join(_COMPRESSION)})")
    header = {
        "compression": getattr(OpenEXR, _COMPRESSION[compression]),
        "type": OpenEXR.scanlineimage,
        "chromaticities": REC709_D65,
    }
    for k, v in frame.attributes.items():
        key, value = header_attribute(k, v)
        header[key] = value
    dtype = np.float16 if half else np.float32
    channels = {k: np.ascontiguousarray(v, dtype=dtype) for k, v in frame.channels.items()}
    exr_threads()
    with atomic.atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))


#: scanlines per chunk for each compression (OpenEXR's file layout)
_LINES_PER_CHUNK = {"NO_COMPRESSION": 1, "RLE_COMPRESSION": 1, "ZIPS_COMPRESSION": 1, "ZIP_COMPRESSION": 16,
                    "PIZ_COMPRESSION": 32, "PXR24_COMPRESSION": 16, "B44_COMPRESSION": 32,
                    "B44A_COMPRESSION": 32, "DWAA_COMPRESSION": 32, "DWAB_COMPRESSION": 256}
MAX_PIXELS = 1 << 30


def _check_plausible(path: Path) -> None:
    """Read only the header and refuse sizes the file cannot hold (before any allocation).

    A garbled data window would otherwise make the reader allocate gigabytes; a scanline file
    of H lines holds at least one 8-byte chunk offset per ``lines_per_chunk`` lines.
    """
    import OpenEXR
    try:
        with _opened(path) as src, OpenEXR.File(src, header_only=True) as f:
            parts = [p.name() or f"#{i}" for i, p in enumerate(f.parts)]
            header = dict(f.header())
    except Exception as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(path, f"not a readable EXR file ({msg})") from None
    if len(parts) > 1:
        names = ", ".join(repr(p) for p in parts[:6])
        raise InputError(path, f"a multipart EXR ({len(parts)} parts: {names}); localshade reads single-part "
                               "files: extract one (e.g. oiiotool IN.exr --subimage NAME -o OUT.exr)")
    kind = header.get("type")
    if kind is not None and getattr(kind, "name", str(kind)) in ("deepscanline", "deeptile"):
        raise InputError(path, "a deep EXR (several samples per pixel); localshade reads flat images only")
    tiles = header.get("tiles")
    mode = getattr(getattr(tiles, "mode", None), "name", "ONE_LEVEL")
    if tiles is not None and mode != "ONE_LEVEL":
        raise InputError(path, f"a tiled EXR with {mode.lower().replace('_', ' ')} (mipmapped); localshade "
                               "reads single-level images: write level 0 only (e.g. oiiotool IN.exr -o OUT.exr)")
    lo, hi = header.get("dataWindow", ((0, 0), (0, 0)))
    w, h = int(hi[0]) - int(lo[0]) + 1, int(hi[1]) - int(lo[1]) + 1
    if w < 1 or h < 1 or w * h > MAX_PIXELS:
        raise InputError(path, f"implausible data window {w}x{h} (corrupt header?)")
    comp = getattr(header.get("compression"), "name", str(header.get("compression")))
    chunks = -(-h // _LINES_PER_CHUNK.get(comp, 1))
    if path.stat().st_size < chunks * 8:
        raise InputError(path, f"truncated EXR file: {w}x{h} needs {chunks} chunk offsets, the file has "
                               f"{path.stat().st_size} bytes")


@contextlib.contextmanager
def _opened(path: Path):
    """The file name for OpenEXR, or an open binary stream where the name is not UTF-8 (the
    bindings take only UTF-8 names)."""
    try:
        name = str(path)
        name.encode("utf-8")
    except UnicodeEncodeError:
        with open(path, "rb") as f:
            yield f
        return
    yield name


def read_exr(path: str | os.PathLike) -> Frame:
    """Read an EXR into a :class:`Frame` (float32 channels, beauty R,G,B,A first).

    Raises :class:`InputError` naming the file for a missing, truncated or corrupt file.
    """
    import OpenEXR

    path = Path(path)
    if path.is_dir():
        raise InputError(path, "is a folder, not an EXR file")
    if not path.exists():
        raise InputError(path, "no such EXR file")
    if not path.is_file():
        raise InputError(path, "is not a regular file (a FIFO or device?), not an EXR file")
    _check_plausible(path)
    try:
        with _opened(path) as src, OpenEXR.File(src, separate_channels=True) as f:
            header = dict(f.header())
            raw = {name: np.array(ch.pixels) for name, ch in f.channels().items()}
    except Exception as exc:  # OpenEXR raises plain Exceptions for corrupt data
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(path, f"not a readable EXR file ({msg})") from None
    if not raw:
        raise InputError(path, "EXR file has no channels")
    order = [c for c in ("R", "G", "B", "A") if c in raw] + sorted(c for c in raw if c not in ("R", "G", "B", "A"))
    chans = {}
    for name in order:
        a = raw[name]
        if a.dtype.kind in "ui":
            raise InputError(path, f"channel {name} holds UINT data (IDs or counts, not radiance); localshade "
                                   "compares HALF or FLOAT channels only")
        if a.ndim != 2:
            raise InputError(path, f"channel {name} is not a flat image (shape {a.shape})")
        chans[name] = np.ascontiguousarray(a, dtype=np.float32)
    attrs = {}
    for k, v in header.items():
        if k in _STD_ATTRS:
            continue
        attrs[k.removeprefix("localshade:")] = v
    try:
        return Frame(chans, attrs)
    except ValueError as exc:
        raise InputError(path, str(exc)) from None
