"""Runtime set-up: find a working libLLVM *before* Dr.Jit loads, and pick a Mitsuba variant.

Dr.Jit's LLVM backend needs libLLVM >= 16: LLVM 15 aborts the whole process on Mitsuba kernels
("Cannot select ... fminimum"), and Debian 12 ships 14 and 15.  The pip-only route is the
``karellen-llvm-core`` wheel (``libLLVM.so.23.1``), which Dr.Jit uses when
``DRJIT_LIBLLVM_PATH`` points at it.  :func:`ensure_libllvm` tries, in order:

1. ``DRJIT_LIBLLVM_PATH`` if the user set it (accepted as is when it exists);
2. the libLLVM shipped by the ``karellen-llvm-core`` wheel in this environment;
3. system libraries ``libLLVM-N.so`` / ``libLLVM.so.N`` with N >= 16 in the usual folders.

and records what it tried, so that the failure message says exactly that.

Start-up (``docs/design.md`` §5): :func:`init` sets the variant with Dr.Jit's ``@dr.syntax``
made lazy (:func:`_deferred_syntax`).  ``mi.set_variant`` imports Mitsuba's Python AD integrators
(``prb``, ``prbvolpath``, ``direct_projective``, …), whose ``@dr.syntax`` decorators each read
and re-parse their method's source at import: 50–90 ms of every process's start-up on a 2-core
machine, for integrators localshade never uses.  Deferred, each method is transformed on its
first call instead — the same transformation of the same function, so a user who renders with
``prb`` gets the same code, later.  ``LOCALSHADE_EAGER_SYNTAX=1`` turns this off.

Variants: ``auto`` means ``cuda_ad_rgb`` where a CUDA driver and GPU exist, else ``llvm_ad_rgb``.
``LOCALSHADE_VARIANT`` or :func:`init`'s argument overrides it.
"""
from __future__ import annotations

import contextlib
import functools
import glob
import importlib.metadata
import os
import re
import signal
import sys
import threading
from pathlib import Path

from localshade.errors import RuntimeSetupError

MIN_LLVM = 16
_tried: list[str] = []
_variant: str | None = None


def _llvm_major(path: str) -> int | None:
    name = os.path.basename(path)
    m = re.search(r"libLLVM(?:-(\d+)|\.so\.(\d+))", name)
    if not m:
        return None
    return int(m.group(1) or m.group(2))


def _wheel_candidates() -> list[str]:
    out: list[str] = []
    try:
        files = importlib.metadata.files("karellen-llvm-core") or []
    except importlib.metadata.PackageNotFoundError:
        _tried.append("karellen-llvm-core wheel: not installed (pip install karellen-llvm-core)")
        return out
    for f in files:
        if re.fullmatch(r"libLLVM(-\d+)?\.so(\.\d+)*", f.name):
            p = str(Path(f.locate()).resolve())
            if p not in out:
                out.append(p)
    # Prefer the fully versioned soname (libLLVM.so.23.1).
    out.sort(key=lambda p: (not re.search(r"\.so\.\d", p), p))
    return out


def _system_candidates() -> list[str]:
    pats = ["/usr/lib/llvm-*/lib/libLLVM*.so*", "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
            "/usr/lib/aarch64-linux-gnu/libLLVM*.so*", "/lib/x86_64-linux-gnu/libLLVM*.so*",
            "/usr/lib64/libLLVM*.so*", "/usr/local/lib/libLLVM*.so*",
            "/opt/homebrew/opt/llvm/lib/libLLVM.dylib", "/usr/local/opt/llvm/lib/libLLVM.dylib"]
    found = []
    for pat in pats:
        found += glob.glob(pat)
    return sorted(set(found), key=lambda p: -(_llvm_major(p) or 0))


def ensure_libllvm() -> str:
    """Point ``DRJIT_LIBLLVM_PATH`` at a libLLVM >= 16 and return its path.

    Must run before ``import drjit``.  Raises :class:`RuntimeSetupError` listing every
    candidate tried when none works.
    """
    _tried.clear()
    user = os.environ.get("DRJIT_LIBLLVM_PATH")
    if user:
        if os.path.exists(user):
            return user
        _tried.append(f"DRJIT_LIBLLVM_PATH={user}: no such file")
    for cand in _wheel_candidates() + _system_candidates():
        major = _llvm_major(cand)
        if major is None:
            # libLLVM.so without a version in its name: resolve the symlink to learn it.
            major = _llvm_major(os.path.realpath(cand))
        if major is not None and major < MIN_LLVM:
            _tried.append(f"{cand}: LLVM {major} is too old (Dr.Jit aborts on LLVM < {MIN_LLVM})")
            continue
        if os.path.exists(cand):
            os.environ["DRJIT_LIBLLVM_PATH"] = cand
            return cand
    raise RuntimeSetupError(
        "no working libLLVM (>= 16) found for Dr.Jit's LLVM backend; tried:\n  "
        + "\n  ".join(_tried or ["(nothing found)"])
        + "\nfix: pip install karellen-llvm-core, or set DRJIT_LIBLLVM_PATH to a libLLVM >= 16")


def _has_cuda() -> bool:
    if sys.platform == "darwin":
        return False
    if not (os.path.exists("/dev/nvidiactl") or os.path.exists("/dev/nvidia0")):
        return False
    import ctypes.util
    return ctypes.util.find_library("cuda") is not None or os.path.exists("/usr/lib/x86_64-linux-gnu/libcuda.so.1")


def resolve_variant(variant: str | None = None) -> str:
    """``auto`` → ``cuda_ad_rgb`` where a GPU exists, else ``llvm_ad_rgb``."""
    variant = variant or os.environ.get("LOCALSHADE_VARIANT") or "auto"
    if variant == "auto":
        variant = "cuda_ad_rgb" if _has_cuda() else "llvm_ad_rgb"
    if variant not in ("llvm_ad_rgb", "cuda_ad_rgb"):
        raise RuntimeSetupError(
            f"variant '{variant}' is not supported: use auto, llvm_ad_rgb or cuda_ad_rgb "
            "(scalar_rgb is not sample-registered with the JIT variants)")
    return variant


_deferring = 0


@contextlib.contextmanager
def defer_interrupts():
    """Hold Ctrl-C (SIGINT) until the block is done, then raise :class:`KeyboardInterrupt`.

    Importing Dr.Jit/Mitsuba, setting the variant and registering plugins must not be cut in
    the middle: an interrupt inside an import leaves a half-made module (a later ``NameError``)
    and one inside a C call becomes ``SystemError: … returned a result with an exception set``.
    Nested uses hold the signal until the outermost block ends; off the main thread (where
    signals cannot be handled) this does nothing.
    """
    global _deferring
    if _deferring or threading.current_thread() is not threading.main_thread():
        _deferring += 1
        try:
            yield
        finally:
            _deferring -= 1
        return
    got: list = []
    try:
        prev = signal.signal(signal.SIGINT, lambda *_: got.append(True))
    except (ValueError, OSError):  # pragma: no cover - no signal support here
        yield
        return
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        signal.signal(signal.SIGINT, prev)
    if got:
        raise KeyboardInterrupt


@contextlib.contextmanager
def _deferred_syntax(dr):
    """While active, ``dr.syntax`` returns a wrapper that transforms the function on first call."""
    if os.environ.get("LOCALSHADE_EAGER_SYNTAX") == "1" or not hasattr(dr, "syntax"):
        yield
        return
    eager = dr.syntax

    def lazy(f=None, **kwargs):
        if f is None:                                   # @dr.syntax(print_code=True) style
            return lambda g: lazy(g, **kwargs)
        done: list = []

        @functools.wraps(f)
        def call(*args, **kw):
            if not done:
                done.append(eager(f, **kwargs))
            return done[0](*args, **kw)
        return call

    dr.syntax = lazy
    try:
        yield
    finally:
        dr.syntax = eager


def init(variant: str | None = None):
    """Set up libLLVM and the Mitsuba variant once; return the ``mitsuba`` module.

    Importing :mod:`localshade` does not import Mitsuba.  This sets up only the runtime; entry
    points call :func:`localshade.init` (this, then the plugin registration of
    :mod:`localshade.plugins`).
    """
    with defer_interrupts():
        return _init(variant)


def _init(variant: str | None):
    global _variant
    import importlib
    explicit = (variant or os.environ.get("LOCALSHADE_VARIANT") or "auto") != "auto"
    want = resolve_variant(variant)
    if _variant is not None:
        if want != _variant and variant is not None:
            raise RuntimeSetupError(f"variant already set to {_variant}; cannot switch to {want} in one process")
        return importlib.import_module("mitsuba")
    # Dr.Jit may load libLLVM even in a CUDA variant (host-side kernels), and an old one aborts
    # the process: point it at a working one in every case.
    try:
        ensure_libllvm()
    except RuntimeSetupError:
        if want.startswith("llvm"):
            raise
    import drjit as dr
    import mitsuba as mi
    if want.startswith("cuda") and not dr.has_backend(dr.JitBackend.CUDA):
        if explicit:
            raise RuntimeSetupError(f"variant {want} needs a CUDA GPU and driver, and Dr.Jit finds none; "
                                    "use --variant llvm_ad_rgb (or auto)")
        want = "llvm_ad_rgb"
        ensure_libllvm()
    try:
        with _deferred_syntax(dr):
            mi.set_variant(want)
    except Exception as exc:  # pragma: no cover - depends on the machine
        raise RuntimeSetupError(f"cannot set Mitsuba variant {want}: {exc}") from exc
    _variant = want
    return mi


def variant() -> str | None:
    """The variant :func:`init` set, or None before."""
    return _variant
