"""Rendering on Dask distributed: one task per sample chunk, merged in chunk order.

Each task renders its chunk's per-pixel sums on a worker and returns them; the client
adds them in chunk order (:class:`.progressive.Accumulation`), so the image for a seed
is identical with one worker or many, and with threads. :func:`dask_client` is the one
way the project gets a Dask client: to a running ``scheduler``, or on a LocalCluster it
starts and closes.

A worker runs one thread of everything unless told otherwise (``worker_threads``):
the LocalCluster's worker processes start with ``NUMBA_NUM_THREADS``,
``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS`` at 1
(:data:`WORKER_ENV`), and every task sets numba's thread count again, for workers
started by hand (``dask worker``, whose nanny already sets the BLAS variables to 1).
Embree traces each batch on the calling thread. A worker loads the scene and builds
its BVH once (:mod:`.tracers`, keyed by the scene digest and the load settings,
``max_triangles`` included) and reuses it for every chunk and every ``approve`` entry
of that scene.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time
from contextlib import contextmanager
from typing import Iterator

from .progressive import Accumulation
from .tracer import RenderSettings

#: The environment of LocalCluster worker processes: one thread of numba and BLAS each.
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def default_workers() -> int:
    """The LocalCluster size when none is asked for: one worker per core (``os.cpu_count()``)."""
    return os.cpu_count() or 1


def worker_env(threads: int = 1) -> dict:
    """:data:`WORKER_ENV` for workers of ``threads`` threads each."""
    return {k: str(threads) for k in WORKER_ENV}


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, tasks: int | None = None,
                worker_threads: int = 1) -> Iterator:
    """A ``dask.distributed.Client``, closed on exit.

    With ``scheduler`` (an address) it connects there. Otherwise it starts a LocalCluster
    of ``workers`` worker processes of one task slot each (default :func:`default_workers`;
    at most ``tasks`` when given, at least 1, no dashboard), their numba and BLAS limited
    to ``worker_threads`` threads (:func:`worker_env`), and closes it on exit.
    """
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or default_workers()
    if tasks is not None:
        n = min(n, tasks)
    # Worker processes ignore SIGINT (inherited at spawn): Ctrl-C in a terminal reaches the
    # whole process group, and only the client should stop (and save a partial render).
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        # The nanny puts its pre-spawn variables into this process's environment too
        # (distributed/nanny.py), so processes started later would inherit the malloc
        # setting undone in the workers by undo_nanny_malloc_trim: leave it out.
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
            cluster = LocalCluster(n_workers=max(1, n), threads_per_worker=1, processes=True,
                                   dashboard_address=None, env=worker_env(worker_threads))
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    with cluster:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()


def limit_threads(threads: int) -> None:
    """numba's parallel kernels on this thread use at most ``threads`` threads."""
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


#: glibc's mallopt parameters (malloc.h) and the values its dynamic rule reaches on 64-bit
#: Linux: the mmap threshold grows up to 32 MiB, the trim threshold to twice that.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD, _TRIM_THRESHOLD = 32 << 20, 64 << 20
_malloc_tuned = False


def undo_nanny_malloc_trim() -> None:
    """Give a Dask worker process glibc's usual large-block reuse back (once per process).

    Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``
    (``distributed.nanny.pre-spawn-environ``). Setting it also freezes glibc's mmap
    threshold at 128 KiB, so each per-bounce array of the renderer is mapped afresh and
    faulted in page by page: a one-thread render of the bench frame took 25.1 s in place
    of 14.3 s (1.6 M page faults, 6.8 s in the kernel). ``mallopt`` sets both thresholds
    to what glibc's own rule would have reached. It does nothing outside glibc, or when the
    variable is not set (a plain process keeps glibc's rule).
    """
    global _malloc_tuned
    if _malloc_tuned or "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        return
    _malloc_tuned = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD)
        libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD)
    except (OSError, AttributeError):
        return                          # not glibc: the nanny's variable means nothing to this malloc


def _render_chunk(scene_path: str, digest: str, camera, overrides, ocio, working_space, render_context,
                  max_triangles, settings: RenderSettings, lo: int, hi: int, threads: int):
    from .tracers import tracer_for

    limit_threads(threads)
    undo_nanny_malloc_trim()
    tracer = tracer_for(scene_path, digest, camera, overrides, ocio, working_space, render_context, max_triangles)
    return tracer.render_samples(dataclasses.replace(settings, threads=threads), lo, hi)


def warm_worker(scene_path: str, digest: str, camera=None, overrides=None, ocio=None, working_space=None,
                render_context: str = "usdBrdf", max_triangles: int | None = None, threads: int = 1) -> dict:
    """Load the scene into this process's cache and run the kernels once (an 8 x 8, 1-spp
    render): run on every worker with ``client.run`` before timing. Returns the pid and
    seconds spent loading (``load_s``) and on the first render (``first_render_s``, numba
    kernels loaded or compiled)."""
    from .tracers import tracer_for

    limit_threads(threads)
    undo_nanny_malloc_trim()
    start = time.perf_counter()
    tracer = tracer_for(scene_path, digest, camera, overrides, ocio, working_space, render_context, max_triangles)
    loaded = time.perf_counter()
    tracer.render_samples(RenderSettings(8, 8, 1, 0, 2, threads=threads), 0, 1)
    return {"pid": os.getpid(), "load_s": loaded - start, "first_render_s": time.perf_counter() - loaded}


def worker_stats() -> dict:
    """This process's scene loads (:data:`.tracers.stats`) and pid: run on every worker with ``client.run``."""
    from .tracers import stats

    return {**stats, "pid": os.getpid()}


def render_distributed(scene_path, settings: RenderSettings, camera=None, overrides=None, ocio=None,
                       scheduler: str | None = None, workers: int | None = None, progress=None,
                       working_space: str | None = None, render_context: str = "usdBrdf",
                       accumulation: Accumulation | None = None, stop=None, digest: str | None = None,
                       max_triangles: int | None = None, worker_threads: int = 1, client=None, on_chunk=None):
    """The image (H, W, 3) float32 radiance in the working space, its chunks rendered as Dask
    tasks (on ``client``, else on ``scheduler``, else a LocalCluster of ``workers``: see
    :func:`dask_client`). ``accumulation`` continues a partial render and receives every
    chunk; once ``stop`` is set, chunks not finished are cancelled and the image holds
    the samples done. ``progress(paths)`` and ``on_chunk(accumulation)`` are called as
    chunks arrive."""
    from .digest import scene_digest
    from .scene_meshes import TRIANGLE_LIMIT

    acc = accumulation if accumulation is not None else Accumulation(settings.spp)
    digest = digest or scene_digest(scene_path)
    limit = TRIANGLE_LIMIT.get() if max_triangles is None else max_triangles
    if client is not None:
        _run_chunks(client, acc, str(scene_path), digest, camera, overrides, ocio, working_space, render_context,
                    limit, settings, worker_threads, progress, stop, on_chunk)
    else:
        with dask_client(scheduler, workers, worker_threads=worker_threads) as c:
            _run_chunks(c, acc, str(scene_path), digest, camera, overrides, ocio, working_space, render_context,
                        limit, settings, worker_threads, progress, stop, on_chunk)
    return acc.image()


def _run_chunks(client, acc: Accumulation, scene_path, digest, camera, overrides, ocio, working_space,
                render_context, limit, settings, threads, progress, stop, on_chunk=None) -> None:
    from dask.distributed import as_completed

    ranges = acc.ranges
    todo = acc.missing()
    futures = [client.submit(_render_chunk, scene_path, digest, camera, overrides, ocio, working_space,
                             render_context, limit, settings, ranges[k][0], ranges[k][1], threads, pure=False)
               for k in todo]
    index = {f.key: k for k, f in zip(todo, futures)}
    n_pix = settings.width * settings.height
    done = as_completed(futures)
    try:
        while not done.is_empty():
            if stop is not None and stop.is_set():
                return
            batch = done.next_batch(block=False)
            if not batch:
                time.sleep(0.05)
                continue
            for future in batch:
                k = index[future.key]
                try:
                    part = future.result()
                except Exception:
                    if stop is not None and stop.is_set():     # Ctrl-C in a terminal reaches the workers too
                        return
                    raise
                acc.add(k, part)
                if on_chunk is not None:
                    on_chunk(acc)
                if progress:
                    progress(n_pix * (ranges[k][1] - ranges[k][0]))
    finally:
        client.cancel([f for f in futures if not f.done()])
