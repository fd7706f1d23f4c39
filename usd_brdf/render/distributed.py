"""Rendering on Dask distributed: one task per sample chunk, merged in chunk order.

Each task loads the scene on its worker (once per worker process: a small cache keyed
by the scene path and its settings), renders its chunk's per-pixel sums and returns
them. The client adds the chunks in chunk order (:func:`.chunks.merge`), so the
image for a seed is identical with one worker or many. :func:`dask_client` is the one
way the project gets a Dask client: to a running ``scheduler``, or on a LocalCluster
it starts and closes.
"""

from __future__ import annotations

import dataclasses
import os
from contextlib import contextmanager
from functools import lru_cache
from typing import Iterator

import numpy as np

from .chunks import chunks, merge
from .scene import load_scene
from .tracer import RenderSettings, Tracer


def default_workers() -> int:
    """The LocalCluster size when none is asked for: one worker per core (``os.cpu_count()``)."""
    return os.cpu_count() or 1


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, tasks: int | None = None) -> Iterator:
    """A ``dask.distributed.Client``, closed on exit.

    With ``scheduler`` (an address) it connects there. Otherwise it starts a LocalCluster
    of ``workers`` single-threaded worker processes (default :func:`default_workers`;
    at most ``tasks`` when given, at least 1, no dashboard) and closes it on exit.
    """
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
    with LocalCluster(n_workers=max(1, n), threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()


@lru_cache(maxsize=2)
def _worker_tracer(scene_path: str, camera, overrides_key, ocio, working_space, render_context):
    overrides = dict(overrides_key) if overrides_key else None
    return Tracer(load_scene(scene_path, camera=camera, overrides=overrides, ocio=ocio, working_space=working_space,
                             render_context=render_context))


def _render_chunk(scene_path: str, camera, overrides_key, ocio, working_space, render_context,
                  settings: RenderSettings, lo: int, hi: int):
    tracer = _worker_tracer(scene_path, camera, overrides_key, ocio, working_space, render_context)
    return tracer.render_samples(settings, lo, hi)


def render_distributed(scene_path, settings: RenderSettings, camera=None, overrides=None, ocio=None,
                       scheduler: str | None = None, workers: int | None = None, progress_factory=None,
                       working_space: str | None = None, render_context: str = "usdBrdf") -> np.ndarray:
    """The image (H, W, 3) float32 radiance in the working space, its chunks rendered as Dask
    tasks (on ``scheduler``, else a LocalCluster of ``workers``: see :func:`dask_client`)."""
    from dask.distributed import as_completed

    overrides_key = tuple(sorted((str(k), v) for k, v in overrides.items())) if overrides else None
    task_settings = dataclasses.replace(settings, threads=1)
    with dask_client(scheduler, workers) as client:
        ranges = chunks(settings.spp)
        futures = [client.submit(_render_chunk, str(scene_path), camera, overrides_key, ocio, working_space,
                                 render_context, task_settings, lo, hi, pure=False) for lo, hi in ranges]
        bar = progress_factory(settings.width * settings.height * settings.spp) if progress_factory else None
        index = {f.key: k for k, f in enumerate(futures)}
        parts: list = [None] * len(futures)
        for future in as_completed(futures):
            k = index[future.key]
            parts[k] = future.result()
            if bar:
                lo, hi = ranges[k]
                bar.update(settings.width * settings.height * (hi - lo))
        if bar:
            bar.close()
        return merge(parts, settings.spp)
