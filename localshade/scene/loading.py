"""Load a Mitsuba scene (XML file or dict) for rendering, with the sensor both renderers share.

Both the local renderer and the reference render the scene returned here with the same sensor,
film and sampler, so their images are registered sample for sample (``docs/design.md`` §1).  The sensor is
rebuilt with a **box** reconstruction filter and a float32 RGBA film (a Gaussian filter spreads
samples into neighbouring pixels), at the scene's resolution unless ``resolution`` overrides it;
the scene's sampler is kept (``spp`` overrides its sample count).  A film crop window is kept
(the same crop of the same image in both renderers; see :func:`_film_window`).

Scenes load with ``optimize=False`` so every XML shape keeps its own id.
"""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from localshade.errors import InputError
from localshade.scene.tessellation import tessellate_spheres

MAX_SAMPLES = 2**31 - 1          # Dr.Jit arrays are indexed by 32-bit integers
SAMPLES_PER_PASS = 1 << 24       # samples per render pass (see localshade.local.render)
BYTES_PER_SAMPLE_ESTIMATE = 600  # peak bytes per in-flight sample of a local render (measured)


@dataclass
class LoadedScene:
    scene: Any          # mi.Scene
    sensor: Any         # mi.Sensor with a box filter
    path: Path | None   # the scene file (None for a dict)
    label: str          # file path or "<dict>"
    spp: int
    resolution: tuple[int, int]
    sha256: str
    #: segments analytic spheres were tessellated into (0: not tessellated)
    tessellated: int = 0


def parse_resolution(text, where: str = "--resolution") -> tuple[int, int] | None:
    """``"640x480"`` or ``[640, 480]`` → (640, 480); None passes through.

    ``where`` names the source in messages (a suite passes ``"ci.toml: case 'x': resolution"``)."""
    if text is None:
        return None
    if isinstance(text, (list, tuple)):
        parts = list(text)
    else:
        m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", str(text))
        if not m:
            raise InputError(where, f"expected WIDTHxHEIGHT (e.g. 640x480), got '{text}'")
        parts = [m.group(1), m.group(2)]
    try:
        w, h = int(parts[0]), int(parts[1])
    except (ValueError, IndexError, TypeError):
        raise InputError(where, f"expected two integers, got {text!r}") from None
    if w < 1 or h < 1 or len(parts) != 2:
        raise InputError(where, f"width and height must be >= 1, got {w}x{h}")
    if w > 65536 or h > 65536:
        raise InputError(where, f"{w}x{h} is larger than 65536 pixels on a side")
    return w, h


def check_budget(resolution, spp, *, where="--spp", channels: int = 64,
                 resolution_where: str = "--resolution") -> None:
    """Refuse up front a render that would not fit, with the estimate.

    Renders run in passes of at most :data:`SAMPLES_PER_PASS` samples (whole images), so the
    in-flight memory is ``min(W·H·spp, max(W·H, SAMPLES_PER_PASS))`` samples at ~600 bytes,
    plus the film and its float64 accumulation, ``W·H·channels·(4+4+8)`` bytes.  One pass must
    fit Dr.Jit's 32-bit indices: ``W·H`` ≤ 2³¹−1.
    """
    w, h = resolution
    if spp < 1:
        raise InputError(where, f"spp must be >= 1, got {spp}")
    if w * h > MAX_SAMPLES:
        raise InputError(resolution_where, f"{w}x{h} is {w * h:,} pixels, more than one render pass can hold "
                                         f"({MAX_SAMPLES:,}); lower the resolution")
    in_flight = min(w * h * spp, max(w * h, SAMPLES_PER_PASS))
    need = in_flight * BYTES_PER_SAMPLE_ESTIMATE + w * h * channels * 16
    avail = _available_memory()
    if avail and need > avail:
        raise InputError(where if w * h * channels * 16 < avail else resolution_where,
                         f"{w}x{h} at {spp} spp needs about {need / 2**30:.1f} GiB, more than the "
                         f"{avail / 2**30:.1f} GiB available; lower the resolution or spp")


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _mitsuba_message(exc: Exception) -> str:
    msg = str(exc).strip()
    # A Python plugin's exception arrives with its traceback: keep the text before it and the
    # exception's own last line.
    if "Traceback (most recent call last):" in msg:
        head, _, tail = msg.partition("Traceback (most recent call last):")
        last = [ln for ln in tail.splitlines() if ln.strip()][-1].strip()
        msg = head.strip() + " " + re.sub(r"^\w+(Error|Exception): ", "", last)
    # Mitsuba prefixes "[xml.cpp:123] Error while loading ...": keep the informative tail.
    lines = [ln.strip() for ln in msg.splitlines() if ln.strip()]
    text = " ".join(lines) if lines else type(exc).__name__
    text = re.sub(r"\[[\w./]+:\d+\]\s*", "", text)
    return text[:400]


def _reraise_interrupt(exc: Exception) -> None:
    """A KeyboardInterrupt that crossed Mitsuba's C++ (a Python plugin's constructor) arrives as
    another exception naming it: raise it as the interrupt it was."""
    e, seen = exc, 0
    while e is not None and seen < 8:
        if isinstance(e, KeyboardInterrupt) or "KeyboardInterrupt" in str(e):
            raise KeyboardInterrupt from None
        e, seen = e.__cause__ or e.__context__, seen + 1


def load_scene(scene, *, resolution=None, spp: int | None = None, params: dict | None = None,
               check_memory: bool = True, tessellate: int = 0, where: str | None = None) -> LoadedScene:
    """Load ``scene`` (a path or a Mitsuba scene dict) and build the shared sensor.

    ``params`` are XML ``$name`` substitutions passed to ``mi.load_file``; ``tessellate`` > 0
    replaces analytic spheres by UV-sphere meshes (:mod:`localshade.scene.tessellation`).
    Raises :class:`InputError` naming the file for a missing or malformed scene, a scene
    without a sensor, emitters or shapes.  ``where`` (e.g. ``"ci.toml: case 'x'"``) names the
    source of ``spp`` and ``resolution`` in their messages instead of ``--spp``/``--resolution``.
    """
    from localshade import runtime
    mi = runtime.init()
    path = None
    if isinstance(scene, dict):
        label = "<dict>"
        try:
            with runtime.defer_interrupts():     # Ctrl-C inside a Python plugin is not bad input
                s = mi.load_dict(scene, optimize=False)
        except Exception as exc:
            _reraise_interrupt(exc)
            raise InputError(label, f"cannot load scene: {_mitsuba_message(exc)}") from None
        sha = hashlib.sha256(repr(sorted(scene.items(), key=lambda kv: kv[0])).encode()).hexdigest()
    else:
        path = Path(scene)
        label = str(path)
        _check_scene_file(path)
        try:
            with runtime.defer_interrupts():
                s = mi.load_file(str(path), optimize=False, **(params or {}))
        except Exception as exc:
            _reraise_interrupt(exc)
            raise InputError(path, f"cannot load scene: {_mitsuba_message(exc)}") from None
        sha = file_sha256(path)
    if not s.sensors():
        raise InputError(label, "the scene has no sensor (add a <sensor> to render it)")
    if not s.emitters():
        raise InputError(label, "the scene has no emitters: nothing lights it")
    if not s.shapes():
        raise InputError(label, "the scene has no shapes: nothing to render")
    check_scene_values(mi, s, label)
    base = s.sensors()[0]
    res = resolution or tuple(int(x) for x in base.film().crop_size())
    n = int(spp) if spp is not None else int(base.sampler().sample_count())
    if n < 1:
        raise InputError(label if spp is None else (f"{where}: spp" if where else "--spp"), f"spp must be >= 1, got {n}")
    from localshade.limits import check_spp
    spp_where = f"{where}: spp" if where else "--spp"
    check_spp(n, f"{label}: sampler sample_count" if spp is None else spp_where)
    if check_memory:
        check_budget(res, n, where=spp_where, resolution_where=f"{where}: resolution" if where else "--resolution")
    sensor = _rebuild_sensor(mi, base, res, n, label)
    # a stratified sampler rounds the count up to a square: record what it really takes
    n = int(sensor.sampler().sample_count())
    loaded = LoadedScene(scene=s, sensor=sensor, path=path, label=label, spp=n, resolution=tuple(res), sha256=sha)
    if tessellate:
        loaded = tessellated(loaded, tessellate)
    return loaded


def check_scene_name(path) -> None:
    """A scene name Mitsuba's loader takes (it takes only UTF-8), else :class:`InputError`."""
    text = str(path)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(ascii(text)[1:-1], "the file name is not valid UTF-8, which Mitsuba cannot open; "
                                            "rename the file") from None


def _check_scene_file(path: Path) -> None:
    """A scene file Mitsuba can open, else :class:`InputError` in one line."""
    check_scene_name(path)
    text = str(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise InputError(path, "no such scene file") from None
    except OSError as exc:
        short = text if len(text) <= 120 else text[:60] + "…"
        raise InputError(short, f"cannot open the scene: {exc.strerror or exc}") from None
    import stat
    if stat.S_ISDIR(st.st_mode):
        raise InputError(path, "is a folder, not a scene file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(path, "is not a regular file (a FIFO or device?), not a scene file")


_SENSORS = {"PerspectiveCamera": "perspective", "ThinLensCamera": "thinlens", "OrthographicCamera": "orthographic"}


def tessellated(loaded: LoadedScene, segments: int) -> LoadedScene:
    """``loaded`` with its non-emitting analytic spheres replaced by UV-sphere meshes
    (:func:`localshade.scene.tessellation.tessellate_spheres`)."""
    scene = tessellate_spheres(loaded.scene, loaded.sensor, segments, label=loaded.label)
    return replace(loaded, scene=scene or loaded.scene, tessellated=segments)


def _rebuild_sensor(mi, base, res, spp, label):
    kind = _SENSORS.get(base.class_name())
    if kind is None:
        raise InputError(label, f"sensor '{base.class_name()}' is not supported (perspective, thinlens, orthographic)")
    p = mi.traverse(base)
    d = {"type": kind, "to_world": mi.ScalarTransform4f(_matrix(base.world_transform())),
         "film": dict({"type": "hdrfilm", "rfilter": {"type": "box"}, "pixel_format": "rgba",
                       "component_format": "float32"}, **_film_window(base.film(), res, label))}
    if "near_clip" in p:
        d["near_clip"] = float(p["near_clip"])
        d["far_clip"] = float(p["far_clip"])
    if kind in ("perspective", "thinlens"):
        d["fov"] = float(p["x_fov"][0] if hasattr(p["x_fov"], "__len__") else p["x_fov"])
        d["fov_axis"] = "x"
        if "principal_point_offset_x" in p:
            d["principal_point_offset_x"] = float(p["principal_point_offset_x"][0])
            d["principal_point_offset_y"] = float(p["principal_point_offset_y"][0])
    if kind == "thinlens":
        d["aperture_radius"] = float(p["aperture_radius"][0])
        d["focus_distance"] = float(p["focus_distance"][0])
    sampler = base.sampler().clone()
    sampler.set_sample_count(spp)
    d["sampler"] = sampler
    return mi.load_dict(d)


def _film_window(film, res, label) -> dict:
    """Film size and crop window of the rebuilt film: ``res`` wide and high, or — where the
    scene's film has a crop window (``crop_offset_x/y``, ``crop_width/height``) — the full film
    with the same window, so both renderers render the same crop of the same image.  A crop
    window combined with another ``resolution`` is refused (which of the two was meant?)."""
    size = tuple(int(x) for x in film.size())
    crop = tuple(int(x) for x in film.crop_size())
    offset = tuple(int(x) for x in film.crop_offset())
    if crop == size and offset == (0, 0):
        return {"width": int(res[0]), "height": int(res[1])}
    if tuple(int(x) for x in res) != crop:
        raise InputError(label, f"the film has a crop window ({crop[0]}x{crop[1]} at {offset[0]},{offset[1]} of "
                                f"{size[0]}x{size[1]}); a resolution of {res[0]}x{res[1]} cannot be combined with it "
                                "(remove the crop window or the resolution)")
    return {"width": size[0], "height": size[1], "crop_offset_x": offset[0], "crop_offset_y": offset[1],
            "crop_width": crop[0], "crop_height": crop[1]}


def _matrix(transform):
    import numpy as np
    m = np.array(transform.matrix, dtype=np.float64).reshape(-1, 4, 4)[0]
    if not np.all(np.isfinite(m)):
        raise InputError("sensor", "camera transform is not finite")
    return m.tolist()


def _object_name(node, key: str) -> str:
    """``emitter 'id'``, ``shape 'id'``, ``instance 'id'``, ``bsdf 'id'``, ``texture 'id'`` (the
    traversal path where the object has no id)."""
    import mitsuba as mi
    kinds = [(mi.Emitter, "emitter"), (mi.BSDF, "bsdf"), (mi.Texture, "texture"), (mi.Shape, "shape")]
    kind = next((name for cls, name in kinds if isinstance(node, cls)), "object")
    if node.class_name() == "Instance":
        kind = "instance"
    return f"{kind} '{node.id() or key.rpartition('.')[0] or node.class_name()}'"


def check_scene_values(mi, scene, label) -> None:
    """Refuse non-finite or degenerate geometry and light values before either renderer runs.

    Every traversed value of the scene's shapes, shape groups, emitters and their BSDFs and
    textures must be finite (vertex positions, normals, UVs, transforms, positions, directions,
    intensities); every face index must name a vertex of its mesh; a directional or spot
    emitter's transform must be invertible (a zero direction is not).  Sensor, film and sampler
    values are checked where the sensor is rebuilt.  Raises :class:`InputError` naming the file,
    the object and the parameter.
    """
    import numpy as np
    params = mi.traverse(scene)
    skip = (mi.Sensor, mi.Film, mi.Sampler, mi.ReconstructionFilter)
    for key, entry in params.properties.items():
        node = entry[2]
        if node is None or isinstance(node, skip) or key == "allow_thread_reordering":
            continue
        try:
            value = params[key]
            value = value.matrix if hasattr(value, "matrix") else value
            arr = np.array(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError, RuntimeError):
            continue
        name = key.rpartition(".")[2]
        if not np.all(np.isfinite(arr)):
            hint = " (a zero or non-finite direction?)" if name == "to_world" and isinstance(node, mi.Emitter) else ""
            raise InputError(label, f"{_object_name(node, key)}: '{name}' has non-finite values (NaN or "
                                    f"infinity){hint}")
        if name == "to_world" and arr.size == 16 and isinstance(node, mi.Emitter):
            if abs(float(np.linalg.det(arr.reshape(4, 4)[:3, :3]))) < 1e-30:
                raise InputError(label, f"{_object_name(node, key)}: to_world is singular (a zero direction?)")
    seen = set()
    for entry in params.properties.values():
        node = entry[2]
        if isinstance(node, mi.Mesh) and id(node) not in seen:
            seen.add(id(node))
            faces = np.array(node.faces_buffer(), dtype=np.int64)
            n = int(node.vertex_count())
            if faces.size and (faces.min() < 0 or faces.max() >= n):
                raise InputError(label, f"shape '{node.id() or node.class_name()}': face index {int(faces.max())} is "
                                        f"out of range (the mesh has {n} vertices)")
