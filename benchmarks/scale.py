"""Scale benchmarks (issue #12): reference cost vs light count, whole process, EXR writers, big
meshes, light-count compile cost, Dask workers.  Each is measured side by side (interleaved
where it can be) in one run; see :mod:`benchmarks.timing` for the clocks.

==================================  ============================================================
``reference_256_over_4_lights``     ``render_reference`` (``auto``: the one-pass delta-light
                                    reference) of the benchmark scene with 256 point lights over
                                    the same with 4, cold (compiled from scratch: a reference is
                                    rendered once, then cached).  Target ≤ 3.  Warm and the
                                    per-emitter audit path are recorded beside it.
``end_to_end_over_floor``           ``render_local`` (scene import, render, Frame of every layer)
                                    over ``render_frame`` of the ``aov`` depth floor into a
                                    Frame (from :func:`benchmarks.measure.visibility_floor`).
                                    Target ≤ 1.5.
``mi_render_over_floor``            the local render through ``mi.render`` (Mitsuba's interleaved
                                    tensor) over the floor.  Target ≤ 1.2.
``cli_over_mitsuba_executable``     whole process: ``localshade render`` of the 1024² scene XML
                                    over the ``mitsuba`` executable rendering ``aov`` + ``direct``
                                    with as many float32 channels, each writing its EXR.
                                    Target ≤ 0.8.
``rss_1m_tris_over_mitsuba``        peak RSS (VmHWM) of a child process rendering a ~1M-triangle
                                    mesh at 1920×1080 with ``render_local`` (23 channels into a
                                    Frame) over one rendering it with Mitsuba's ``aov`` integrator
                                    writing the same number of float32 channels (``mi.render``,
                                    tensor to the host).  Target ≤ 1.3.  Also: the same ``aov``
                                    through ``render_frame`` into a Frame,
                                    ``over_depth_only`` (Mitsuba's ``aov`` with depth
                                    only, 1 channel) and ``output_planes`` (the bytes of the 23
                                    output planes, which account for that difference).
``cold_compile_256_over_4_lights``  cold (compile) time of the local render with 256 point
                                    lights over 4 (light-count dependence of the kernel).
                                    Target ≤ 1.5 (proposed here).
``dask_2_over_1_workers``           a study's wall time on a Dask ``LocalCluster`` with 2
                                    workers over 1 (``make bench`` only; information, a speed-up
                                    is a ratio below 1).
==================================  ============================================================
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import localshade

mi = localshade.init()
import drjit as dr  # noqa: E402

from localshade.local.render import render_local  # noqa: E402
from localshade.scene.loading import load_scene  # noqa: E402

from .measure import MODEL, _ms, _timing, entry, local_integrator, renderer  # noqa: E402
from .scene import build_scene, write_xml  # noqa: E402
from .timing import KernelCache, cold_interleaved, interleaved, median  # noqa: E402

RUN_PY = Path(__file__).resolve().parent / "run.py"
REPO = Path(__file__).resolve().parents[1]


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ---- 1. the reference: 256 lights over 4 ------------------------------------------------------

def reference_lights(cfg, cache: KernelCache) -> dict:
    from localshade.reference.direct import render_reference
    r, spp = cfg.ref_resolution, cfg.ref_spp
    counts = (4, cfg.ref_lights)
    loaded = {}
    keep = []
    for n in counts:
        b = build_scene(triangles=cfg.ref_triangles, lights=n, resolution=(r, r), spp=spp)
        keep.append(b)
        loaded[n] = load_scene(b.scene, spp=spp)
    fns = {f"{n}": (lambda l=loaded[n]: render_reference(None, loaded=l)) for n in counts}
    cold = cold_interleaved(fns, cfg.scale_cold_reps, cache)
    warm = interleaved(fns, cfg.warm_reps_slow)
    a, b = str(counts[1]), str(counts[0])
    mode = json.loads(render_reference(None, loaded=loaded[counts[0]]).attributes["settings"])["mode"]
    audit = {}
    for n in cfg.ref_audit_lights:              # the per-emitter path, once each (the "before")
        l = loaded.get(n)
        if l is None:
            bb = build_scene(triangles=cfg.ref_triangles, lights=n, resolution=(r, r), spp=spp)
            keep.append(bb)
            l = load_scene(bb.scene, spp=spp)
        cache.make_cold()
        t0 = time.perf_counter()
        render_reference(None, loaded=l, mode="per_light")
        audit[str(n)] = round(time.perf_counter() - t0, 3)
    value = cold[a]["median_s"] / cold[b]["median_s"]
    extra = {}
    if str(counts[0]) in audit:
        extra["over_per_light_4_cold"] = cold[a]["median_s"] / audit[str(counts[0])]
    if str(counts[1]) in audit:
        extra["speedup_over_per_light_cold"] = audit[str(counts[1])] / cold[a]["median_s"]
    return entry(value, 3.0, "<=", "ratio", **extra,
                 cold={"ratio": value, "kind": cache.kind, "ms": {k: _ms(v["median_s"]) for k, v in cold.items()},
                       "kernels": {k: v["kernels"] for k, v in cold.items()}},
                 warm={"ratio": median(warm[a]) / median(warm[b]), **{k: _timing(v) for k, v in warm.items()}},
                 mode=mode, per_light_cold_s=audit,
                 resolution=f"{r}x{r}", spp=spp, triangles=keep[0].triangles,
                 what=f"render_reference (auto = {mode}) with {counts[1]} point lights over {counts[0]}, cold "
                      "(kernel compiled from scratch, as a reference is rendered once and then cached); "
                      "per_light_cold_s: the per-emitter audit path (one render per emitter); "
                      "over_per_light_4_cold: the 256-light one-pass reference over the 4-light reference as "
                      "it was rendered before (per emitter)")


# ---- 2. end to end and mi.render over the floor (numbers from visibility_floor) ---------------

def floor_ratios(vis: dict) -> dict:
    e2e = vis.get("end_to_end", {})
    via = vis.get("via_mi_render", {})
    return {
        "end_to_end_over_floor": entry(e2e.get("ratio", float("nan")), 1.5, "<=", "ratio",
                                       render_local_ms=e2e.get("render_local_ms"),
                                       render_frame_floor_ms=e2e.get("render_frame_floor_ms"),
                                       what=e2e.get("what")),
        "mi_render_over_floor": entry(via.get("ratio", float("nan")), 1.2, "<=", "ratio",
                                      cold_ratio=via.get("cold_ratio"), local=via.get("local"),
                                      what=via.get("what")),
    }


# ---- 3. whole process: localshade render vs the mitsuba executable ---------------------------

AOV_CHOICES = [("alb", "albedo", 3), ("nn", "sh_normal", 3), ("ng", "geo_normal", 3), ("pp", "position", 3),
               ("du", "dp_du", 3), ("dv", "dp_dv", 3), ("uv", "uv", 2), ("dd.y", "depth", 1),
               ("pi", "prim_index", 1), ("si", "shape_index", 1)]


def _aov_list(extra: int) -> str:
    """Mitsuba ``aov`` channels adding up to ``extra`` film channels.

    The ``aov`` integrator's film holds exactly these channels when it has no nested integrator
    (no ``R,G,B,A``: ``mitsuba_aov_23`` asks for all 23); with a nested integrator the film adds
    its ``R,G,B,A`` and the nested one's ``R,G,B,A`` AOV (:func:`whole_process` subtracts 8).
    """
    out, left = [], extra
    for name, kind, k in AOV_CHOICES:
        if k <= left:
            out.append(f"{name}:{kind}")
            left -= k
    if left:
        raise RuntimeError(f"cannot make {extra} aov channels")
    return ",".join(out)


def _exr_channels(path) -> int:
    import OpenEXR
    with OpenEXR.File(str(path), separate_channels=True) as f:
        return len(f.channels())


def _mitsuba_executable() -> str:
    exe = Path(sys.executable).with_name("mitsuba")
    return str(exe) if exe.exists() else "mitsuba"


def whole_process(cfg) -> dict:
    r = cfg.resolution
    bench = build_scene(triangles=cfg.triangles, lights=cfg.lights, resolution=(r, r), spp=1)
    tmp = tempfile.mkdtemp(prefix="localshade-bench-cli-")
    env = dict(os.environ)          # DRJIT_LIBLLVM_PATH (set by runtime.init) and the private kernel cache
    ls_xml = write_xml(bench, os.path.join(tmp, "ls"))
    ls_out = os.path.join(tmp, "ls.exr")
    ls_cmd = [sys.executable, "-m", "localshade", "render", ls_xml, "-o", ls_out]
    p = subprocess.run(ls_cmd, capture_output=True, text=True, env=env, timeout=600)
    if p.returncode:
        raise RuntimeError(f"localshade render failed: {p.stderr[-1500:]}")
    n_ls = _exr_channels(ls_out)
    aovs = _aov_list(n_ls - 8)      # the film's R,G,B,A and the nested direct's own R,G,B,A AOV
    mts_xml = write_xml(bench, os.path.join(tmp, "mts"),
                        integrator=f'<integrator type="aov"><string name="aovs" value="{aovs}"/>'
                                   '<integrator type="direct"/></integrator>',
                        film='<string name="component_format" value="float32"/><string name="pixel_format" value="rgba"/>')
    mts_out = os.path.join(tmp, "mts.exr")
    mts_cmd = [_mitsuba_executable(), "-m", mi.variant(), "-o", mts_out, mts_xml]

    def run(cmd):
        def go():
            q = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
            if q.returncode:
                raise RuntimeError(f"{cmd[0]} failed ({q.returncode}): {q.stderr[-1500:]}")
        return go
    try:
        times = interleaved({"localshade": run(ls_cmd), "mitsuba": run(mts_cmd)}, cfg.cli_reps)
        n_mts = _exr_channels(mts_out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    startup = _startup_breakdown(env)
    value = median(times["localshade"]) / median(times["mitsuba"])
    return entry(value, 0.8, "<=", "ratio",
                 localshade=_timing(times["localshade"]), mitsuba=_timing(times["mitsuba"]),
                 channels={"localshade": n_ls, "mitsuba": n_mts}, mitsuba_aovs=aovs,
                 compression={"localshade": "zip (its default)", "mitsuba": "piz (Bitmap's only lossless)"},
                 startup=startup, resolution=f"{r}x{r}", spp=1,
                 what="whole process, wall clock: `python -m localshade render scene.xml -o out.exr` over "
                      "`mitsuba -m <variant> -o out.exr scene.xml` with Mitsuba's aov integrator around direct, "
                      "as many float32 channels; both after one untimed round (kernels in the on-disk cache)")


def _startup_breakdown(env) -> dict:
    """Seconds of each start-up step in a fresh process (imports, set_variant, plugins)."""
    code = ("import time; t=[time.perf_counter()]\n"
            "import localshade.runtime as r; r.ensure_libllvm(); t.append(time.perf_counter())\n"
            "import drjit; t.append(time.perf_counter())\n"
            "import mitsuba; t.append(time.perf_counter())\n"
            "r.init(); t.append(time.perf_counter())\n"
            "import localshade.plugins as p; p.register(); t.append(time.perf_counter())\n"
            "import localshade.cli as c; t.append(time.perf_counter())\n"
            "print(' '.join(f'{b-a:.4f}' for a, b in zip(t, t[1:])))")
    keys = ("find_libllvm_s", "import_drjit_s", "import_mitsuba_s", "set_variant_s", "register_plugins_s",
            "import_cli_s")
    out = {}
    for label, eager in (("deferred_syntax", "0"), ("eager_syntax", "1")):
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                           env=dict(env, LOCALSHADE_EAGER_SYNTAX=eager))
        if p.returncode == 0:
            out[label] = dict(zip(keys, (float(x) for x in p.stdout.split())))
    return out


# ---- 4. EXR writers ------------------------------------------------------------------------

def exr_writers(cfg, loaded) -> dict:
    """Write one render_local Frame (every layer) with each writer; interleaved, median ms."""
    import OpenEXR
    frame = render_local(None, MODEL, loaded=loaded)
    names = sorted(frame.channels)
    chans = {k: np.ascontiguousarray(frame.channels[k], dtype=np.float32) for k in names}
    stack = np.ascontiguousarray(np.stack([chans[k] for k in names], axis=-1))
    tmp = tempfile.mkdtemp(prefix="localshade-bench-exr-")
    threads = max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
    from localshade.io.exr import exr_threads, write_exr
    exr_pool = exr_threads()              # sets the pool once, as write_exr does; restored below
    before = OpenEXR.global_thread_count()

    def openexr(comp, nthreads):
        def go():
            OpenEXR.set_global_thread_count(nthreads)
            header = {"compression": comp, "type": OpenEXR.scanlineimage}
            with OpenEXR.File(header, chans, num_threads=max(1, nthreads)) as f:
                f.write(os.path.join(tmp, "o.exr"))
        return go

    def bitmap():
        b = mi.Bitmap(stack, pixel_format=mi.Bitmap.PixelFormat.MultiChannel, channel_names=names)
        b.write(os.path.join(tmp, "b.exr"))

    fns = {"openexr_zip_1thread": openexr(OpenEXR.ZIP_COMPRESSION, 0),
           f"openexr_zip_{threads}threads": openexr(OpenEXR.ZIP_COMPRESSION, threads),
           "openexr_piz_1thread": openexr(OpenEXR.PIZ_COMPRESSION, 0),
           f"openexr_piz_{threads}threads": openexr(OpenEXR.PIZ_COMPRESSION, threads),
           "mi_bitmap_piz": bitmap,
           # what `localshade render` runs: ZIP, OpenEXR's global pool sized by io.exr.exr_threads
           "localshade_write_exr": lambda: (OpenEXR.set_global_thread_count(exr_pool),
                                            write_exr(os.path.join(tmp, "w.exr"), frame))}
    try:
        t = interleaved(fns, cfg.exr_reps)
    finally:
        OpenEXR.set_global_thread_count(before)
        shutil.rmtree(tmp, ignore_errors=True)
    ms = {k: _timing(v) for k, v in t.items()}
    best = min(ms, key=lambda k: ms[k]["median_ms"])
    base = ms["localshade_write_exr"]["median_ms"]
    one = ms["openexr_zip_1thread"]["median_ms"]
    return {"ms": ms, "winner": best, "speedup_over_current": round(base / ms[best]["median_ms"], 3),
            "zip_threads_speedup": round(one / ms[f"openexr_zip_{threads}threads"]["median_ms"], 3),
            "current_over_1thread": round(one / base, 3),
            "channels": len(names), "resolution": f"{frame.size[0]}x{frame.size[1]}", "threads": threads,
            "exr_pool": exr_pool,
            "current": f"localshade_write_exr (localshade.io.exr.write_exr: ZIP, OpenEXR.File(header, channels).write "
                       f"with OpenEXR's global thread pool of {exr_pool} threads, set by exr_threads)",
            "what": "the same float32 channels written by OpenEXR's File API (ZIP, localshade's default, and PIZ) "
                    "single-threaded and with set_global_thread_count(cores) + num_threads=cores, and by "
                    "mi.Bitmap.write (MultiChannel, PIZ: Mitsuba's lossless EXR)"}


# ---- 5. a ~1M-triangle mesh: peak memory vs Mitsuba, time vs the floor ----------------------

def rss_child(resolution, triangles: int, renderer_name: str) -> dict:
    """In the child: build the 1M-triangle scene, render it once into a Frame, report VmHWM (MiB).

    ``renderer_name``: ``local`` (``render_local``, every layer), ``mitsuba_aov`` (Mitsuba's
    ``aov`` integrator, depth only) or ``mitsuba_aov_<n>`` (``aov`` writing ``n`` float32
    channels, :func:`_aov_list`; asserted), all through ``render_frame`` into a Frame, or
    ``mitsuba_aov_tensor_<n>``: the same ``aov`` through ``mi.render`` alone, its H×W×n tensor
    copied to the host once (no Frame, none of localshade's film-tensor path).  Also returns the
    channel count, their dtypes and the bytes of the output planes.
    """
    bench = build_scene(triangles=triangles, lights=4, resolution=resolution, spp=1)
    t0 = time.perf_counter()
    want = None
    if renderer_name == "local":
        frame = render_local(bench.scene, MODEL, spp=1)
    else:
        from localshade.local.render import render_frame
        loaded = load_scene(bench.scene, spp=1)
        if renderer_name.startswith("mitsuba_aov_tensor_"):
            want = int(renderer_name.rpartition("_")[2])
            integ = mi.load_dict({"type": "aov", "aovs": _aov_list(want)})
            img = mi.render(loaded.scene, sensor=loaded.sensor, integrator=integ, spp=1, seed=0)
            host = np.array(img)
            seconds = time.perf_counter() - t0
            dtypes = [str(host.dtype)]
            if host.ndim != 3 or host.shape[2] != want or dtypes != ["float32"]:
                raise RuntimeError(f"{renderer_name}: the tensor is {host.shape} of {dtypes}, not {want} float32")
            return {"vmhwm_mib": _vmhwm_mib(), "seconds": seconds, "channels": int(host.shape[2]), "dtypes": dtypes,
                    "planes_mib": host.nbytes / 2**20, "triangles": bench.triangles, "aovs": _aov_list(want)}
        if renderer_name == "mitsuba_aov":
            aovs = "dd.y:depth"
        elif renderer_name.startswith("mitsuba_aov_"):
            want = int(renderer_name.rpartition("_")[2])
            aovs = _aov_list(want)
        else:
            raise ValueError(f"unknown renderer {renderer_name!r}")
        integ = mi.load_dict({"type": "aov", "aovs": aovs})
        frame = render_frame(loaded, integ, channel_names=list(integ.aov_names()))
    seconds = time.perf_counter() - t0
    channels = len(frame.channels)
    dtypes = sorted({str(a.dtype) for a in frame.channels.values()})
    nbytes = int(sum(a.nbytes for a in frame.channels.values()))
    if want is not None and (channels != want or dtypes != ["float32"]):
        raise RuntimeError(f"{renderer_name}: the Frame has {channels} channels of {dtypes}, not {want} float32")
    return {"vmhwm_mib": _vmhwm_mib(), "seconds": seconds, "channels": channels, "dtypes": dtypes,
            "planes_mib": nbytes / 2**20, "triangles": bench.triangles,
            **({"aovs": aovs} if renderer_name != "local" else {})}


def _vmhwm_mib() -> float | None:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return None


def _child(args: list[str]) -> dict:
    p = subprocess.run([sys.executable, str(RUN_PY), *args], capture_output=True, text=True, timeout=900,
                       env=dict(os.environ))
    if p.returncode != 0:
        raise RuntimeError(f"child {args} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    return json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("{")][-1])


def _device_mib(*arrays) -> float:
    """Bytes of Dr.Jit arrays (MiB): width × components × 4 B (float32 / uint32)."""
    total = 0
    for a in arrays:
        if a is None:
            continue
        n = len(a) if dr.depth_v(a) > 1 else 1
        total += dr.width(a) * n * 4
    return total / 2**20


def mesh_tables(loaded) -> dict:
    """Does the local render copy Mitsuba's mesh buffers for this scene, and what would they cost?

    ``import_scene`` under the benchmark's model (Phong shading with the mesh's normals) reads
    Mitsuba's interpolated shading frame and builds no local mesh table (``mesh is None``);
    flat and Gouraud shading, recomputed vertex normals and affine interpolation build them
    (positions, vertex normals, faces, face normals, float32 / uint32 on the device).
    """
    from dataclasses import replace as _replace

    from localshade.local.scene_import import import_scene
    t0 = time.perf_counter()
    desc = import_scene(loaded, MODEL)
    t_model = time.perf_counter() - t0
    t0 = time.perf_counter()
    # interpolation=affine builds the tables and, unlike flat/Gouraud, accepts the analytic ground
    flat = import_scene(loaded, _replace(MODEL, interpolation="affine"))
    t_flat = time.perf_counter() - t0
    m = flat.mesh
    own = [sh for sh in loaded.scene.shapes() if sh.is_mesh()]
    mitsuba_mib = sum(_device_mib(sh.vertex_positions_buffer(), sh.faces_buffer(),
                                  sh.vertex_normals_buffer() if sh.has_vertex_normals() else None) for sh in own)
    return {"copies_mesh_for_this_scene": desc.mesh is not None,
            "import_s": round(t_model, 3),
            "tables_if_built": {"mib": _device_mib(m.positions, m.vertex_normals, m.faces, m.face_normals),
                                "vertices": m.vertex_count, "faces": m.face_count, "import_s": round(t_flat, 3),
                                "measured_with": "interpolation=affine",
                                "built_by": "shading flat/gouraud, vertex_normals != mesh, interpolation=affine"},
            "mitsuba_mesh_buffers_mib": mitsuba_mib,
            "what": "import_scene of the benchmark's model (Phong shading, the mesh's own normals) builds no local "
                    "mesh table (copies_mesh_for_this_scene); tables_if_built: the device bytes of the tables "
                    "(positions, vertex normals, faces, face normals) where a mode needs them, measured with "
                    "interpolation=affine; mitsuba_mesh_buffers_mib: Mitsuba's own positions, normals and faces"}


def big_mesh(cfg, cache: KernelCache) -> dict:
    w, h = cfg.big_resolutions[0]
    tri = cfg.big_triangles
    kids = {name: _child(["--big-child", f"{w}x{h}", "--triangles", str(tri), "--renderer", name])
            for name in ("local", "mitsuba_aov", "mitsuba_aov_23", "mitsuba_aov_tensor_23")}
    same_n = kids["local"]["channels"]
    for name in ("mitsuba_aov_23", "mitsuba_aov_tensor_23"):
        if kids[name]["channels"] != same_n or kids[name]["dtypes"] != ["float32"]:
            raise RuntimeError(f"the same-channels comparison is not like for like: local {same_n} channels, "
                               f"{name} {kids[name]['channels']} of {kids[name]['dtypes']}")
    local_mib = kids["local"]["vmhwm_mib"]
    value = local_mib / kids["mitsuba_aov_tensor_23"]["vmhwm_mib"]
    via_frame = local_mib / kids["mitsuba_aov_23"]["vmhwm_mib"]
    depth_only = local_mib / kids["mitsuba_aov"]["vmhwm_mib"]
    planes = {"mib": same_n * w * h * 4 / 2**20, "channels": same_n, "bytes": same_n * w * h * 4,
              "frame_planes_mib": kids["local"]["planes_mib"],
              "local_minus_depth_only_mib": local_mib - kids["mitsuba_aov"]["vmhwm_mib"],
              "what": f"the output itself: {same_n} float32 planes of {w}x{h} (channels x W x H x 4 B), beside the "
                      "local child's VmHWM minus the depth-only child's"}
    # time vs the floor, in this process, at each resolution
    times = {}
    tables = None
    for (rw, rh) in cfg.big_resolutions:
        b = build_scene(triangles=tri, lights=cfg.lights, resolution=(rw, rh), spp=1)
        loaded = load_scene(b.scene, spp=1, check_memory=False)
        if tables is None:
            tables = mesh_tables(loaded)
        local = local_integrator(loaded)
        floor = mi.load_dict({"type": "aov", "aovs": "dd.y:depth"})
        t = interleaved({"local": lambda i=local, l=loaded: i.render_channels(l.scene, l.sensor, seed=0, spp=1),
                         "floor": renderer(loaded, floor)}, cfg.big_reps)
        times[f"{rw}x{rh}"] = {"local": _timing(t["local"]), "floor": _timing(t["floor"]),
                               "ratio": median(t["local"]) / median(t["floor"])}
        local = loaded = b = None
        dr.flush_malloc_cache()
    return entry(value, 1.3, "<=", "ratio", children=kids, time_vs_floor=times, triangles=kids["local"]["triangles"],
                 channels=same_n, over_mitsuba_via_render_frame=via_frame, over_depth_only=depth_only,
                 output_planes=planes, mesh_tables=tables,
                 resolution=f"{w}x{h}",
                 what=f"VmHWM of a child building the {tri:,}-triangle scene and rendering it at {w}x{h}, 1 spp, into a "
                      f"Frame: render_local (every layer: {same_n} float32 channels) over Mitsuba's aov integrator "
                      f"writing as many float32 channels ({kids['mitsuba_aov_23']['aovs']}) through mi.render alone, "
                      "its tensor copied to the host once (children.mitsuba_aov_tensor_23: Mitsuba's own path, the "
                      "stricter comparison); over_mitsuba_via_render_frame: over the same aov through localshade's "
                      "render_frame into a Frame (children.mitsuba_aov_23, which adds the film-tensor path's "
                      "copies to Mitsuba's side); over_depth_only: over Mitsuba's aov with depth only (1 channel), "
                      "a comparison of 23 outputs with 1 whose difference is the output planes themselves "
                      "(output_planes); "
                      "time_vs_floor: the local render (render_channels) over the aov floor, warm")


# ---- 6. light count and the local kernel's compile time --------------------------------------

def light_compile(cfg, cache: KernelCache) -> dict:
    r = cfg.compile_resolution
    out = {}
    keep = []
    fns = {}
    for n in (4, cfg.compile_lights):
        b = build_scene(triangles=cfg.ref_triangles, lights=n, resolution=(r, r), spp=1)
        keep.append(b)
        loaded = load_scene(b.scene, spp=1)
        local = local_integrator(loaded)
        fns[str(n)] = (lambda l=loaded, i=local: i.render_channels(l.scene, l.sensor, seed=0, spp=1))
    cold = cold_interleaved(fns, cfg.scale_cold_reps, cache)
    warm = interleaved(fns, cfg.warm_reps_slow)
    a, b = str(cfg.compile_lights), "4"
    comp = {k: _compile_ms(v["kernels"]) for k, v in cold.items()}
    value = comp[a] / comp[b]
    out = entry(value, 1.5, "<=", "ratio",
                cold={"ratio": cold[a]["median_s"] / cold[b]["median_s"], "kind": cache.kind,
                      "ms": {k: _ms(v["median_s"]) for k, v in cold.items()},
                      "kernels": {k: v["kernels"] for k, v in cold.items()}},
                compile_ms=comp,
                warm={"ratio": median(warm[a]) / median(warm[b]), **{k: _timing(v) for k, v in warm.items()}},
                path="integrator (its direct stage: localshade.local.light_loop, one symbolic loop over the light arrays)",
                resolution=f"{r}x{r}",
                what=f"compile time (LLVM backend + codegen, from dr.kernel_history, kernels compiled from "
                     f"scratch) of the local render with {cfg.compile_lights} point lights over 4; cold.ratio: the "
                     "whole cold render (compile + execution); target proposed here (a symbolic light loop "
                     "makes the kernel independent of the light count)")
    out["light_loop"] = _light_loop_compile(cfg, cache, keep)
    return out


def _stage(loaded, lights, use_loop: bool):
    """The direct-light stage alone on the scene's primary hits (Phong shading, physical preset):
    ``light_loop`` or the unrolled ``light_terms`` + visibility + Kd/Ks, as ``local_phong`` has it."""
    from localshade.local.light_loop import light_loop, pack_lights
    from localshade.local.shading import EvalPoint, light_terms
    sensor = loaded.sensor
    w, h = (int(x) for x in sensor.film().crop_size())
    idx = dr.arange(mi.UInt32, w * h)
    pos = mi.Point2f(mi.Float(idx % w) + 0.5, mi.Float(idx // w) + 0.5) / mi.ScalarPoint2f(w, h)
    ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
    si = loaded.scene.ray_intersect(ray)
    lit = si.is_valid()
    pts = [EvalPoint(mi.Float(1.0), si.p, si.sh_frame.n, -ray.d)]
    kd, ks, n_exp = mi.Color3f(0.5, 0.3, 0.2), mi.Color3f(0.04), mi.Float(48.0)
    dr.eval(si, lit, ray)
    packed = pack_lights(lights) if use_loop else None

    class _Desc:
        pass
    desc = _Desc()
    desc.lights = lights

    def run():
        if use_loop:
            r = light_loop(pts, MODEL, packed, n_exp, kd=kd, ks=ks, lit=lit)
            d, s = r.diffuse, r.specular
        else:
            d, s = mi.Color3f(0.0), mi.Color3f(0.0)
            for dl, sl in light_terms(pts, desc, n_exp, MODEL):
                d += dr.select(lit, (1.0 / np.pi) * kd * dl, 0.0)
                s += dr.select(lit, (1.0 / np.pi) * ks * sl, 0.0)
        dr.eval(d, s)
        return d, s
    return run


def _light_loop_compile(cfg, cache, benches) -> dict:
    """Cold and warm time of the direct-light stage alone, 4 vs many lights, loop vs unrolled."""
    from localshade.local.scene_import import import_scene
    fns = {}
    for b in benches:
        loaded = load_scene(b.scene, spp=1)
        lights = import_scene(loaded, MODEL).lights
        for path in ("loop", "unrolled"):
            fns[f"{path}_{len(lights)}"] = _stage(loaded, lights, path == "loop")
    cold = cold_interleaved(fns, cfg.scale_cold_reps, cache)
    warm = interleaved(fns, cfg.warm_reps_slow)
    a, b = cfg.compile_lights, 4
    comp = {k: _compile_ms(v["kernels"]) for k, v in cold.items()}
    value = comp[f"loop_{a}"] / comp[f"loop_{b}"]
    return entry(value, 1.5, "<=", "ratio",
                 compile_ms=comp,
                 unrolled_compile_ratio=comp[f"unrolled_{a}"] / comp[f"unrolled_{b}"],
                 cold_wall_ratio=cold[f"loop_{a}"]["median_s"] / cold[f"loop_{b}"]["median_s"],
                 cold_ms={k: _ms(v["median_s"]) for k, v in cold.items()},
                 compiled={k: v["kernels"]["compiled"] for k, v in cold.items()},
                 backend_ms={k: v["kernels"]["backend_ms"] for k, v in cold.items()},
                 warm_ms={k: _timing(v) for k, v in warm.items()},
                 unrolled_cold_wall_ratio=cold[f"unrolled_{a}"]["median_s"] / cold[f"unrolled_{b}"]["median_s"],
                 what=f"the direct-light stage alone on the primary hits (Phong, physical preset, no shadows): "
                      f"compile time with {a} lights over {b}, localshade.local.light_loop (value) and the unrolled "
                      "light_terms (unrolled_compile_ratio); cold_wall_ratio adds the execution, which grows "
                      "with the light count by nature")


def _compile_ms(k: dict) -> float:
    """LLVM backend + codegen time of the kernels a cold call compiled (ms)."""
    return float((k.get("backend_ms") or 0.0) + (k.get("codegen_ms") or 0.0))


# ---- 7. Dask: a study on 1 and 2 workers -------------------------------------------------------

STUDY_TOML = """# benchmark study: 2 presets x 4 roughnesses of the tiny test sphere (4 references, 8 cells)
[study]
name = "bench-dask"
scenes = ["{scene}"]
spp = {spp}
seed = 0
resolution = "{res}x{res}"
reference = "direct"
metrics = ["relmse"]

[grid]
model = ["textbook", "physical"]
"param.alpha" = [0.05, 0.1, 0.2, 0.4]
"""


def dask_workers(cfg) -> dict:
    try:
        import distributed
    except ImportError:
        return {"skipped": "dask.distributed is not installed (pip install 'localshade[dask]')"}
    from localshade.study.grid import load_study
    from localshade.study.runner import run_study
    tmp = Path(tempfile.mkdtemp(prefix="localshade-bench-dask-"))
    scene = REPO / "tests" / "data" / "study" / "tiny_sphere.xml"
    toml = tmp / "study.toml"
    toml.write_text(STUDY_TOML.format(scene=scene, spp=cfg.dask_spp, res=cfg.dask_resolution))
    study = load_study(toml)
    times = {}
    for workers in (1, 2):
        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None) as cluster, \
                distributed.Client(cluster) as client:
            client.run(lambda: __import__("localshade").init())     # workers start their runtime first
            if workers == 1:     # untimed: compiles the kernels into the shared disk cache for both runs
                run_study(study, tmp / "warmup", scheduler=client, report=False)
            t0 = time.perf_counter()
            run_study(study, tmp / f"out{workers}", scheduler=client, report=False)
            times[workers] = time.perf_counter() - t0
    shutil.rmtree(tmp, ignore_errors=True)
    value = times[2] / times[1]
    return entry(value, None, "<=", "ratio", seconds={str(k): round(v, 3) for k, v in times.items()},
                 cells=8, references=4, resolution=f"{cfg.dask_resolution}x{cfg.dask_resolution}", spp=cfg.dask_spp,
                 cores=len(os.sched_getaffinity(0)),
                 what="wall time of one study (8 cells, 4 references) on a Dask LocalCluster with 2 worker "
                      "processes over 1 (1 thread each; workers already started and initialised; kernels compiled "
                      "beforehand by an untimed run, so neither timed run compiles)")
