"""Render a scene with a Mitsuba integrator into a :class:`~localshade.io.frame.Frame`.

:func:`render_local` runs the ``local_phong`` integrator; :mod:`localshade.reference.direct` uses
:func:`render_frame` with Mitsuba's own integrators.  Both go through the same sensor
(:func:`localshade.scene.loading.load_scene`) and the same pass schedule, so equal ``spp`` and
``seed`` give images registered sample for sample.

Long renders are split into passes of at most :data:`SAMPLES_PER_PASS` samples (a progress bar
counts them); pass ``i`` uses seed ``(seed + i·PASS_SEED_STRIDE) mod 2³²``, and pixels average
the passes (equal sample counts, box filter).  A single-pass render equals ``mi.render(seed=seed)``.

**Bit-for-bit repeatable.**  The film adds a pixel's samples with atomic scatter-adds, whose
order is fixed only inside one block of work of Dr.Jit's LLVM backend (:data:`LLVM_BLOCK` lanes,
one worker thread each); a pixel whose samples straddle two blocks gets its float32 sum in
whatever order the threads ran (1-ulp differences between runs).  The samples of a pixel are
adjacent in the wavefront, so :func:`pass_schedule` picks a per-pass sample count that divides
:data:`LLVM_BLOCK` (or a pass small enough to be one block); each pass is developed, and the
passes are summed in pass order in float64.  Same inputs → the same bits, across processes and
runs (tested in ``tests/test_faults.py``).  (A CUDA device orders its atomics freely: there the
guarantee does not hold.)

A pass's pixels that are not finite (inf/NaN radiance: an overflowing setting) are an error,
never a silent output (:func:`check_finite`).
"""
from __future__ import annotations

import contextlib
import json
import math
import re
import signal
import threading
import time

import numpy as np

from localshade._version import __version__
from localshade.errors import InputError, UnsupportedError
from localshade.local.config import LocalModel
from localshade.io.frame import Frame
from localshade.scene.loading import SAMPLES_PER_PASS, LoadedScene, load_scene, tessellated

PASS_SEED_STRIDE = 1_000_003
#: lanes per block of work in Dr.Jit's LLVM backend (a block runs on one thread, in order)
LLVM_BLOCK = 16384


@contextlib.contextmanager
def _interrupts():
    """Record Ctrl-C during a render pass.

    Mitsuba's own SIGINT handler (installed around every ``Integrator.render`` call) cancels
    the render and returns a *partial* image, then passes the signal on — except when the
    calls nest (a Python ``render`` override calling ``super().render``), where the signal is
    lost and only ``integrator.should_stop()`` tells.  A KeyboardInterrupt raised inside its
    custom op would surface as some other error.  So the signal is recorded here, both are
    checked once the pass has returned, and the partial image is never used.
    """
    flag: list = []
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    prev = signal.signal(signal.SIGINT, lambda *_: flag.append(True))
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, prev)


def pass_schedule(resolution, spp: int, *, sampler: str = "IndependentSampler") -> list[int]:
    """Samples per pixel of each pass (they sum to ``spp``).

    Each pass holds at most :data:`SAMPLES_PER_PASS` samples, and its count either divides
    :data:`LLVM_BLOCK` or the pass fits one block, so that every pixel's samples are summed in a
    fixed order (see the module docstring); each count is one that ``sampler`` (a Mitsuba
    sampler class name) takes as is (a stratified sampler rounds up to a square).  Equal passes
    of such a size are used (as before) unless splitting ``spp`` into powers of two (of four for
    a sampler that takes only squares: ``8281 = 2·4096 + 64 + 16 + 2·4 + 1``) gives fewer passes.
    """
    w, h = resolution
    px = max(1, w * h)
    per = max(1, SAMPLES_PER_PASS // px)
    n = -(-spp // per)
    while spp % n:
        n += 1
    s = spp // n
    equal = [s] * n
    if n == 1 and (px * s <= LLVM_BLOCK or LLVM_BLOCK % s == 0):
        return equal
    base = 2 if _sampler_takes(sampler, 2) else 4    # squares only: powers of four
    cap = 1
    while cap * base <= min(per, LLVM_BLOCK) and _sampler_takes(sampler, cap * base):
        cap *= base
    out = [cap] * (spp // cap)
    rest = spp % cap
    piece = cap
    while rest:
        piece //= base
        while piece and rest >= piece and _sampler_takes(sampler, piece):
            out.append(piece)
            rest -= piece
        if piece <= 1:
            out += [1] * rest
            break
    if (px * s <= LLVM_BLOCK or LLVM_BLOCK % s == 0) and _sampler_takes(sampler, s) and n <= len(out):
        return equal             # equal passes, as before, where they are as few
    return out


def _sampler_takes(sampler: str, n: int) -> bool:
    """Whether a Mitsuba sampler keeps a sample count of ``n`` (rather than rounding it)."""
    if sampler == "StratifiedSampler":
        return math.isqrt(n) ** 2 == n
    if sampler == "LowDiscrepancySampler":
        return n & (n - 1) == 0
    if sampler == "OrthogonalSampler":
        return n in (1, 4)
    return True


def pass_seed(seed: int, i: int) -> int:
    """Seed of pass ``i``: ``(seed + i·PASS_SEED_STRIDE) mod 2³²`` — inside Mitsuba's 32-bit seed
    for every pass, distinct for the passes of one render (the stride is odd)."""
    return (int(seed) + i * PASS_SEED_STRIDE) % (1 << 32)


def flush_denormals(planes: np.ndarray) -> np.ndarray:
    """Set float32 denormals (|x| < 2⁻¹²⁶) to 0 in place and return ``planes``.

    Whether a denormal survives a kernel depends on the flush-to-zero mode of the thread that ran
    it, and Dr.Jit's thread count differs between a process-pool worker and the main process: a
    study cell rendered with ``--jobs 2`` differed from ``--jobs 1`` in a few specular values of
    ~1e-43.  Radiance that small is zero for every purpose, so both renderers write it as 0 and
    the output is the same bit for bit whatever ran it.  (The 1-spp film bypass does the same on
    the device: :data:`localshade.local.film_bypass.MIN_NORMAL`.)
    """
    bits = planes.view(np.uint32)
    planes[(bits & np.uint32(0x7F800000)) == 0] = 0.0
    return planes


#: the end of the message that refuses a non-finite render
OVERFLOW = (": a setting overflows float32 (e.g. a tiny attenuation with attenuation_clamp=false); "
            "nothing was written")


def check_finite(frame: Frame, label: str) -> None:
    """Raise :class:`InputError` if a radiance channel (beauty or a colour layer) holds inf/NaN.

    Overflow (e.g. ``--set attenuation=1e-50,0,0 --set attenuation_clamp=false``) would
    otherwise write inf pixels that every later step treats as data.  The colour layers sum to
    the beauty (non-negative terms), so a non-finite layer shows in ``R, G, B``: only then are
    the layers scanned, to name them.
    """
    beauty = [frame.channels[c] for c in "RGB" if c in frame.channels]
    if all(np.isfinite(a).all() for a in beauty) and len(beauty) == 3:
        return
    bad = {}
    with np.errstate(all="ignore"):
        for name, a in frame.channels.items():
            if name in ("R", "G", "B", "A") or name.rpartition(".")[2] in ("R", "G", "B"):
                n = int(a.size - np.count_nonzero(np.isfinite(a)))
                if n:
                    bad[name] = n
    if bad:
        layers = sorted({k.rpartition(".")[0] or "beauty" for k in bad})
        pixels = max(bad.values())
        raise InputError(label, f"the render has non-finite (inf/NaN) values in {pixels} pixel(s) of "
                                f"{', '.join(layers)}{OVERFLOW}")


@contextlib.contextmanager
def _mitsuba_errors(loaded: LoadedScene):
    """Turn Mitsuba's "not implemented" render errors into an :class:`UnsupportedError` naming the
    scene objects that need it (e.g. a bump map's ``eval_1_grad`` in the ``direct`` integrator)."""
    try:
        yield
    except RuntimeError as exc:
        msgs = []
        e = exc
        while e is not None and len(msgs) < 8:
            msgs.append(str(e))
            e = e.__cause__ or e.__context__
        text = " ".join(msgs)
        m = re.search(r"(\w+)::(\w+)\(\): not implemented", text)
        if m is None:
            raise
        kinds = {"eval_1_grad": ("BumpMap",), "eval_3": ("NormalMap",)}.get(m.group(2), ())
        names = []
        for shape in loaded.scene.shapes():
            b = shape.bsdf()
            if b is not None and b.class_name() in kinds:
                names.append(f"bsdf '{b.id()}' ({b.class_name()}) of shape '{shape.id()}'")
        who = "; ".join(names[:4]) if names else "a texture in this scene"
        raise UnsupportedError(loaded.label, f"Mitsuba cannot render {who}: {m.group(1)}::{m.group(2)}() is not "
                                             "implemented for its texture (e.g. a bump map over a procedural "
                                             "texture such as checkerboard); use a bitmap texture") from None


def versions() -> dict:
    import drjit as dr
    import mitsuba as mi
    return {"localshade": __version__, "mitsuba": mi.__version__, "drjit": dr.__version__,
            "variant": mi.variant()}


@contextlib.contextmanager
def _elapsed(desc: str, enabled: bool, *, after: float = 2.0, every: float = 1.0):
    """On a terminal, a one-line ``desc: rendering … N s`` on stderr once the block has run for
    ``after`` seconds, redrawn every ``every`` seconds and cleared at the end: a long single-pass
    render is never silent (multi-pass renders have their pass bar)."""
    import sys
    if not enabled or not sys.stderr.isatty():
        yield
        return
    stop, shown = threading.Event(), []
    t0 = time.monotonic()

    def tick():
        if stop.wait(after):
            return
        while True:
            sys.stderr.write(f"\r{desc}: rendering … {time.monotonic() - t0:.0f} s\033[K")
            sys.stderr.flush()
            shown.append(True)
            if stop.wait(every):
                return
    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        if shown:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()


def render_frame(loaded: LoadedScene, integrator, *, seed: int = 0, progress: bool = False,
                 channel_names: list[str] | None = None, desc: str = "render", planar=None,
                 drop_if_zero: tuple = ()) -> Frame:
    """Render ``loaded`` with ``integrator`` over the pass schedule; return the developed Frame.

    Channels: the film's ``R,G,B,A`` then the integrator's AOVs, in the film's order, less each
    group of channel names in ``drop_if_zero`` whose channels are all zero.  ``planar``, when
    given, is applied on the 1-spp planar path only (:func:`_render_planar`: an integrator with
    ``render_channels``) to the developed channels, a dict name → ``mi.Float``, inside the
    render kernel; the Frame holds the dict it returns (its ``Z`` tells a caller it ran).
    """
    import drjit as dr
    import mitsuba as mi
    schedule = pass_schedule(loaded.resolution, loaded.spp, sampler=loaded.sensor.sampler().class_name())
    if len(schedule) == 1 and channel_names is not None:
        with _interrupts() as interrupted, _mitsuba_errors(loaded), _elapsed(desc, progress):
            frame = _render_planar(loaded, integrator, spp=schedule[0], seed=pass_seed(seed, 0),
                                   channel_names=channel_names, planar=planar, drop_if_zero=drop_if_zero)
        if interrupted or integrator.should_stop():
            raise KeyboardInterrupt
        if frame is not None:
            return frame
    # Passes accumulate on the device, in float64 when there are several (the same float32 ->
    # float64 conversions, sums in pass order, division and rounding to float32 as NumPy did on
    # the host): no per-pass host copy of the whole film.  Unequal passes are weighted by their
    # sample counts.
    multi = len(schedule) > 1
    equal = len(set(schedule)) == 1
    acc = None
    shape = None
    bar = None
    with contextlib.ExitStack() as stack:
        if progress and multi:
            from tqdm import tqdm
            bar = stack.enter_context(tqdm(total=len(schedule), desc=desc, unit="pass", leave=False))
        else:                                 # one pass: say it is still running after 2 s
            stack.enter_context(_elapsed(desc, progress))
        for i, spp in enumerate(schedule):
            with _interrupts() as interrupted, _mitsuba_errors(loaded):
                img = mi.render(loaded.scene, sensor=loaded.sensor, integrator=integrator, spp=spp,
                                seed=pass_seed(seed, i))
                shape = tuple(img.shape)
                a = mi.Float64(img.array) if multi else mi.Float(img.array)
                if not equal:
                    a = a * spp
                acc = a if acc is None else acc + a
                dr.eval(acc)                      # the pass renders here
            # Mitsuba's own handler may have taken the signal: it cancels the integrator
            if interrupted or integrator.should_stop():
                raise KeyboardInterrupt
            if bar is not None:
                bar.update(1)
    if multi:
        acc = mi.Float(acc / (len(schedule) if equal else sum(schedule)))
    dr.sync_thread()
    take = getattr(integrator, "take_nonfinite_count", None)
    bad = take() if take is not None else 0
    if bad:           # the film dropped these samples: their pixels would look plausible
        raise InputError(loaded.label, f"the render has non-finite (inf/NaN) values in {bad} sample(s){OVERFLOW}")
    if channel_names is None:
        bmp = loaded.sensor.film().bitmap()
        st = bmp.struct_()
        channel_names = [st[i].name for i in range(len(st))]
    if len(channel_names) != shape[2]:
        raise RuntimeError(f"film has {shape[2]} channels but {len(channel_names)} names")
    planes = flush_denormals(_planes(acc, shape))
    frame = Frame({name: planes[i] for i, name in enumerate(channel_names)})
    check_finite(frame, loaded.label)
    _drop_empty(frame, drop_if_zero, [not any(np.any(frame.channels[c]) for c in g) for g in drop_if_zero])
    return frame


def _drop_empty(frame: Frame, groups, empty) -> None:
    """Remove the channels of each group in ``groups`` whose ``empty`` flag is set."""
    for group, gone in zip(groups, empty):
        if gone:
            for c in group:
                del frame.channels[c]


def _planes(values, shape):
    """An interleaved H×W×C Dr.Jit array → a C×H×W NumPy array (transposed on the device,
    one contiguous array per channel; NumPy's strided copies of each channel cost more)."""
    import drjit as dr
    import mitsuba as mi
    h, w, c = shape
    n = h * w
    idx = dr.arange(mi.UInt32, n * c)
    channel = idx // n
    planar = dr.gather(mi.Float, values, (idx - channel * n) * c + channel)
    return np.array(planar, dtype=np.float32).reshape(c, h, w)


def _render_planar(loaded: LoadedScene, integrator, *, spp: int, seed: int, channel_names: list[str],
                   planar=None, drop_if_zero: tuple = ()):
    """One pass through ``integrator.render_channels`` (one array per channel), or None.

    Integrators that can deliver planar channels (the local integrator at 1 spp) skip the
    interleaved film tensor and its transposition into a Frame's per-channel arrays, which at
    1024² with ~27 channels cost several times the render itself.  Same values, bit for bit.

    The checks :func:`render_frame` makes on a Frame (:func:`check_finite`, ``drop_if_zero``)
    are made here in the render kernel, as one bit each of a per-pixel word OR-reduced into a
    single value by atomics (:func:`drjit.reduce`, symbolic mode; integer OR is exact in any
    order): no pass over the channels afterwards.  Only a non-finite beauty runs the full
    :func:`check_finite`, which names the layers.  (Symbolic on purpose: Dr.Jit 1.5's *evaluated*
    OR reduction of a ``UInt32`` array aborts the process on the LLVM backend, "unknown variable".)
    """
    import drjit as dr
    import mitsuba as mi
    render_channels = getattr(integrator, "render_channels", None)
    if render_channels is None:
        return None

    def post(channels):
        if len(channel_names) != len(channels):
            raise RuntimeError(f"film has {len(channels)} channels but {len(channel_names)} names")
        named = dict(zip(channel_names, channels))
        beauty = [named[c] for c in "RGB" if c in named]
        if planar is not None:
            named = planar(named)
        word = mi.UInt32(0)
        if len(beauty) == 3:        # bit 0: a non-finite beauty value
            finite = dr.isfinite(beauty[0]) & dr.isfinite(beauty[1]) & dr.isfinite(beauty[2])
            word = dr.select(finite, word, 1)
        for i, group in enumerate(drop_if_zero):      # bit i + 1: something non-zero in the group
            nonzero = mi.Bool(False)
            for c in group:
                nonzero |= named[c] != 0.0
            word |= dr.select(nonzero, mi.UInt32(2 << i), 0)
        return named, dr.reduce(dr.ReduceOp.Or, word, mode="symbolic")

    out = render_channels(loaded.scene, loaded.sensor, seed=seed, spp=spp, post=post)
    if out is None:
        return None
    named, word = out
    word = int(word[0])
    w, h = (int(x) for x in loaded.sensor.film().crop_size())
    # zero-copy views of the evaluated device arrays on the LLVM backend (numpy keeps them alive)
    frame = Frame({name: np.asarray(p, dtype=np.float32).reshape(h, w) for name, p in named.items()})
    if word & 1 or not all(c in frame.channels for c in "RGB"):
        check_finite(frame, loaded.label)
    _drop_empty(frame, drop_if_zero, [not word & (2 << i) for i in range(len(drop_if_zero))])
    return frame


def provenance(loaded: LoadedScene, *, seed: int, renderer: str, settings: dict) -> dict:
    return {
        "renderer": renderer,
        "scene": loaded.label,
        "scene_sha256": loaded.sha256,
        "spp": loaded.spp,
        "seed": seed,
        "resolution": f"{loaded.resolution[0]}x{loaded.resolution[1]}",
        "versions": json.dumps(versions(), sort_keys=True),
        "settings": json.dumps(settings, sort_keys=True, default=str),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "units": "radiance W m^-2 sr^-1 per RGB channel (linear Rec.709); Z = camera-space depth in scene units",
    }


def make_local_integrator(model: LocalModel, *, per_light: bool = False, unsupported: str = "error",
                          label: str = "<scene>"):
    """A ``local_phong`` integrator configured with ``model``."""
    from localshade import runtime
    mi = runtime.init()
    # bypass_film: the project reads the returned tensor, never the film (see the integrator)
    integ = mi.load_dict({"type": "local_phong", "bypass_film": True})
    return integ.configure(model, per_light=per_light, unsupported=unsupported, label=label)


def render_local(scene, model: LocalModel, *, spp: int | None = None, seed: int = 0, resolution=None,
                 per_light: bool = False, unsupported: str = "error", progress: bool = False,
                 loaded: LoadedScene | None = None, params: dict | None = None,
                 cryptomatte: bool = False, before_render=None, renderer: str = "local_phong") -> Frame:
    """Render ``scene`` (path, dict or :class:`LoadedScene`) with the local model.

    Returns a Frame with the beauty (``A`` = coverage), the ``ambient/diffuse/specular/emission``
    layers (they sum to the beauty), ``albedo``, ``N`` (unit length), ``P``, ``Z`` (camera-space
    depth), ``mask`` and, with ``per_light``, one ``light_<id>`` layer per light; with
    ``cryptomatte``, ``CryptoObject00…02`` and ``CryptoMaterial00…02`` ID mattes; plus provenance
    and the ``worldToCamera`` / ``worldToNDC`` attributes.  The contract is ``docs/exr-layers.md``.

    ``before_render(integrator)``, when given, runs once the integrator holds the local scene
    description and its per-material tables, before anything renders: :mod:`localshade.fit`
    replaces ``kd_table`` / ``ks_table`` / ``exponent_table`` (or light intensities) there;
    ``renderer`` names the result in the provenance.
    """
    from localshade.local.scene_import import import_scene
    if loaded is None:
        loaded = load_scene(scene, resolution=resolution, spp=spp, params=params, tessellate=model.tessellate)
    elif model.tessellate and loaded.tessellated != model.tessellate:
        loaded = tessellated(loaded, model.tessellate)
    integ = make_local_integrator(model, per_light=per_light, unsupported=unsupported, label=loaded.label)
    desc = integ.desc = import_scene(loaded, model, unsupported=unsupported)
    integ._build_tables()
    integ._prepared_for = loaded.scene
    if before_render is not None:
        before_render(integ)
    names = ["R", "G", "B", "A"] + integ.aov_names()
    from localshade.local import primary
    cam = primary.world_to_camera(loaded.sensor)          # once per render
    # at 1 spp the film holds the sample itself: coverage and Z are made in the render kernel
    planar = (lambda named: primary.one_sample_planes(named, cam)) if loaded.spp == 1 and not cryptomatte else None
    # more than 1 spp, no ids: coverage and nearest Z collected by the render kernel itself
    collect = loaded.spp > 1 and not cryptomatte
    if collect:
        integ.collect_primary(loaded.resolution[0] * loaded.resolution[1], cam[2])
    try:
        frame = render_frame(loaded, integ, seed=seed, progress=progress, channel_names=names, desc="local",
                             planar=planar, drop_if_zero=EMPTY_LAYERS)
    finally:
        collected = integ.take_primary() if collect else None
    frame.attributes.update(provenance(loaded, seed=seed, renderer=renderer,
                                       settings={"model": model.to_dict(), "per_light": per_light,
                                                 "unsupported": unsupported}))
    frame.attributes["layers_sum"] = "R,G,B = ambient + diffuse + specular + emission"
    # how each object is reproduced (docs/design.md §6): read back by compare, ladder, check
    frame.attributes["departures"] = desc.departures.to_json()
    _compositing_layers(frame, loaded, seed=seed, per_light=per_light, cryptomatte=cryptomatte, cam=cam,
                        collected=collected)
    return frame


#: channel groups a local render drops when all zero: ``emission`` is kept only where something
#: emissive is seen, ``mask`` only where an unsupported material is
EMPTY_LAYERS = (("emission.R", "emission.G", "emission.B"), ("mask.Y",))


def _compositing_layers(frame: Frame, loaded: LoadedScene, *, seed: int, per_light: bool,
                        cryptomatte: bool, cam: np.ndarray, collected=None) -> None:
    """Turn the film-averaged data layers into what compositors read (``docs/exr-layers.md``).

    From the render's own camera samples (:func:`localshade.local.primary.primary_samples`,
    registered sample for sample, checked against the integrator's averaged ray length):
    ``A`` = fraction of samples that hit a surface; ``Z`` = nearest camera-space depth
    (:data:`~localshade.local.primary.BACKGROUND_DEPTH` where none hit) replacing ``depth.Z``;
    ``N`` renormalised to unit length; ``P`` the mean over the hitting samples; the camera
    matrices (``cam`` = :func:`~localshade.local.primary.world_to_camera`); and, on request,
    Cryptomatte object and material layers.  At 1 spp on the planar path ``A`` and ``Z`` come
    from the render kernel already (:func:`~localshade.local.primary.one_sample_planes`); above
    1 spp without Cryptomatte from the per-pixel values the render collected (``collected``:
    ``local_phong.take_primary``), still checked against the film's averaged ray length.
    """
    from localshade.io import cryptomatte as crypto
    from localshade.local import primary
    if "Z" in frame.channels and "depth.Z" not in frame.channels:
        ps = None                                                   # made in the render kernel
    elif loaded.spp == 1 and not cryptomatte:
        ps = primary.from_one_sample(frame, loaded.sensor, cam=cam)  # the film holds the sample itself
        frame.channels.pop("depth.Z")                               # (so nothing to check it against)
    else:
        if collected is not None:
            w, h = loaded.resolution
            ps = primary.from_render(*collected, width=w, height=h, spp=loaded.spp)
        else:
            sched = pass_schedule(loaded.resolution, loaded.spp, sampler=loaded.sensor.sampler().class_name())
            ps = primary.primary_samples(loaded, seed=seed, schedule=sched, seed_stride=PASS_SEED_STRIDE,
                                         ids=cryptomatte)
        mismatched = primary.check_registered(ps, frame.channels.pop("depth.Z"), label=loaded.label)
        if mismatched:
            frame.attributes["primary_mismatch_pixels"] = mismatched
    primary.finish_frame(frame, ps, loaded.sensor, cam=cam)
    if per_light and any(name.startswith("light_") for name in frame.channels):
        frame.attributes["layers_sum"] += "; R,G,B = ambient + emission + sum of light_* (diffuse + specular per light)"
    if cryptomatte:
        w, h = loaded.resolution
        for typename, names, (pix, idx, count) in ((crypto.OBJECT, ps.object_names, ps.objects),
                                                   (crypto.MATERIAL, ps.material_names, ps.materials)):
            channels, attrs = crypto.encode(typename, names, pix, idx, count, width=w, height=h,
                                            total_weight=ps.spp)
            frame.channels.update(channels)
            frame.attributes.update(attrs)
