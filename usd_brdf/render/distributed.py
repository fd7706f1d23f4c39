"""Rendering on Dask distributed: one task per sample chunk, merged in chunk order.

Each task loads the scene on its worker (once per worker process: a small cache keyed
by the scene path and its settings), renders its chunk's per-pixel sums and returns
them. The client adds the chunks in chunk order (:func:`.render.merge`), so the
image for a seed is identical with one worker or many. With no ``scheduler`` a
LocalCluster of ``workers`` single-threaded processes is started and closed.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np

from .render import chunks, merge
from .tracer import RenderSettings


@lru_cache(maxsize=2)
def _worker_tracer(scene_path: str, camera, overrides_key, ocio, working_space, render_context):
    from .scene import load_scene
    from .tracer import Tracer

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
    from dask.distributed import Client, LocalCluster, as_completed

    overrides_key = tuple(sorted((str(k), v) for k, v in overrides.items())) if overrides else None
    task_settings = dataclasses.replace(settings, threads=1)
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=max(1, workers or 2), threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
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
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
