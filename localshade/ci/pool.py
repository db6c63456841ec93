"""The worker-process pool of ``check`` and ``study``: a :class:`~concurrent.futures.ProcessPoolExecutor`
with the ``spawn`` start method (Dr.Jit and Mitsuba do not survive ``fork``), each worker set up
once by :func:`worker_init` (the Mitsuba variant, the localshade plugins, its share of Dr.Jit
threads), and one shutdown rule: on an exception or Ctrl-C the queued tasks are cancelled and
the pool is left without waiting; otherwise it is joined.
"""
from __future__ import annotations

import contextlib
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Iterator

__all__ = ["worker_init", "process_pool", "map_in_order"]


def worker_init(variant: str | None, threads: int | None = None) -> None:
    """Initializer of a worker: set ``LOCALSHADE_VARIANT``, make the plugins ready, and give
    Dr.Jit ``threads`` threads (None: its default)."""
    if variant:
        os.environ["LOCALSHADE_VARIANT"] = variant
    from localshade import plugins
    plugins.ready()
    if threads:
        import drjit as dr
        dr.set_thread_count(int(threads))


@contextlib.contextmanager
def process_pool(workers: int, variant: str | None, *, threads: int | None = None) -> Iterator:
    """A spawn-context pool of ``workers`` processes (None when ``workers <= 1``: run in process)."""
    if workers <= 1:
        yield None
        return
    import multiprocessing
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_init, initargs=(variant, threads))
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        pool.shutdown(wait=True)


def map_in_order(fn: Callable, arglist: list, pool, on_done: Callable | None = None) -> list:
    """``[fn(*args) for args in arglist]``, through ``pool`` when given; ``on_done(i, result)``
    as each finishes (in completion order with a pool)."""
    if pool is None:
        out = []
        for i, a in enumerate(arglist):
            out.append(fn(*a))
            if on_done:
                on_done(i, out[-1])
        return out
    futures = {pool.submit(fn, *a): i for i, a in enumerate(arglist)}
    out = [None] * len(arglist)
    for fut in as_completed(futures):
        i = futures[fut]
        out[i] = fut.result()
        if on_done:
            on_done(i, out[i])
    return out
