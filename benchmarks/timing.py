"""Clocks, the kernel cache, and the machine: how every number in the benchmark is taken.

Rules (``docs/design.md`` §5):

* Dr.Jit launches LLVM kernels asynchronously: every clock stops after ``dr.sync_thread()``.
* Ratios compare functions measured **in one process, interleaved** (A B A B …), so that a
  change in machine load (this machine is shared) hits both sides alike; the reported time is the
  **median** of the repetitions, after one untimed warm-up round.
* **Warm** = the kernel is in Dr.Jit's in-memory cache (the second and later calls).
  **Cold** = compiled from scratch: :meth:`KernelCache.make_cold` flushes the in-memory kernel
  cache (``dr.flush_kernel_cache``), the allocation cache (``dr.flush_malloc_cache``) and — when
  the on-disk cache is a private folder this run created (``benchmarks/run.py`` points
  ``DRJIT_CACHE_DIR`` at a fresh temporary folder before Dr.Jit loads) — the files on disk.
  Elsewhere (e.g. in the test suite) the disk cache is not ours to delete: cold then means
  "loaded from the disk cache" and is labelled so (``cold_kind = "disk"``).
"""
from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

PRIVATE_CACHE_ENV = "LOCALSHADE_BENCH_PRIVATE_CACHE"


def median(values) -> float:
    return float(statistics.median(values))


def sync():
    import drjit as dr
    dr.sync_thread()


def timed(fn: Callable[[], object]) -> float:
    """Seconds for ``fn()``, clock stopped after ``dr.sync_thread()``."""
    t0 = time.perf_counter()
    fn()
    sync()
    return time.perf_counter() - t0


def interleaved(fns: dict[str, Callable[[], object]], reps: int, *, warmup: int = 1) -> dict[str, list[float]]:
    """Times of each function over ``reps`` interleaved rounds (A B A B …), after ``warmup``."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
        sync()
    out: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, reps)):
        for name, fn in fns.items():
            out[name].append(timed(fn))
    return out


def kernel_stats(fn: Callable[[], object]) -> tuple[float, dict]:
    """Run ``fn`` with Dr.Jit's kernel history on: (seconds, summary of its JIT kernels)."""
    import drjit as dr
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
        dr.kernel_history_clear()
        t = timed(fn)
        hist = [k for k in dr.kernel_history() if str(k.get("type", "")).endswith("JIT")]
    compiled = [k for k in hist if not k.get("cache_hit") and not k.get("cache_disk")]
    from_disk = [k for k in hist if not k.get("cache_hit") and k.get("cache_disk")]
    return t, {
        "kernels": len(hist),
        "compiled": len(compiled),
        "loaded_from_disk": len(from_disk),
        "backend_ms": round(sum(k.get("backend_time") or 0.0 for k in hist), 2),
        "codegen_ms": round(sum(k.get("codegen_time") or 0.0 for k in hist), 2),
        "execution_ms": round(sum(k.get("execution_time") or 0.0 for k in hist), 2),
        "largest_kernel_ops": max((k.get("operation_count") or 0 for k in hist), default=0),
    }


class KernelCache:
    """Make the next kernel launch cold (see the module notes)."""

    def __init__(self):
        self.dir = os.environ.get("DRJIT_CACHE_DIR")
        self.private = bool(self.dir) and os.environ.get(PRIVATE_CACHE_ENV) == self.dir and Path(self.dir).is_dir()

    @property
    def kind(self) -> str:
        return "compile" if self.private else "disk"

    def make_cold(self) -> str:
        import drjit as dr
        dr.sync_thread()
        dr.flush_kernel_cache()
        dr.flush_malloc_cache()
        if self.private:
            for f in Path(self.dir).iterdir():
                if f.is_file():
                    f.unlink()
        return self.kind


def cold_interleaved(fns: dict[str, Callable[[], object]], reps: int, cache: KernelCache) -> dict[str, dict]:
    """Cold times (and kernel summaries) of each function, interleaved over ``reps`` rounds."""
    runs: dict[str, list] = {k: [] for k in fns}
    for _ in range(max(1, reps)):
        for name, fn in fns.items():
            cache.make_cold()
            runs[name].append(kernel_stats(fn))
    out = {}
    for name, rs in runs.items():
        times = [t for t, _ in rs]
        out[name] = {"median_s": median(times), "times_s": times, "kind": cache.kind, "kernels": rs[-1][1]}
    return out


# ---- the machine ------------------------------------------------------------------------------

def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _cpu_features() -> list[str]:
    """The SIMD features that decide Dr.Jit's LLVM vector width (of those present)."""
    want = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512vl")
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                have = set(line.split(":", 1)[1].split())
                return [f for f in want if f in have]
    except OSError:
        pass
    return []


def _mem_total_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        return None
    return None


def _git(repo: Path) -> dict:
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo,
                               capture_output=True, text=True, timeout=10)
        return {"commit": rev.stdout.strip() or None, "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def machine_info(repo: Path) -> dict:
    """CPU model, cores, memory, variant, versions, commit: where the numbers came from."""
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    import localshade
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        affinity = os.cpu_count()
    return {
        "cpu_model": _cpu_model(),
        "cpu_features": _cpu_features(),
        "cores_logical": os.cpu_count(),
        "cores_usable": affinity,
        "drjit_threads": int(dr.thread_count()),
        "memory_gib": _mem_total_gib(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "variant": mi.variant(),
        "versions": {"localshade": localshade.__version__, "mitsuba": mi.__version__, "drjit": dr.__version__,
                     "numpy": np.__version__},
        "libllvm": os.environ.get("DRJIT_LIBLLVM_PATH"),
        "kernel_cache": {"dir": os.environ.get("DRJIT_CACHE_DIR"), "private": KernelCache().private},
        "git": _git(repo),
        "load_average_start": load_average(),
        "argv": [Path(sys.argv[0]).name] + sys.argv[1:],
    }
