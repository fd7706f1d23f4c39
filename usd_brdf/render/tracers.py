"""Loaded scenes kept per process: a scene is composed, converted and its BVH built once,
then reused by every chunk and every render of the same scene in this process.

The key is the scene's content digest (:func:`usd_brdf.render.render.scene_digest`:
the flattened stage and every file it uses) with everything else that changes the
loaded scene: camera, model overrides, OCIO config, working space, render context and
the triangle limit. A Dask worker (:mod:`.distributed`) thus loads a scene once for all
the chunks it renders and for every ``approve`` entry of that scene; numba kernels are
compiled once per process anyway (and cached on disk). At most :data:`KEEP` scenes are
kept, the least recently used dropped first.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict

from ..errors import SceneError

KEEP = 4

_lock = threading.Lock()
_tracers: OrderedDict = OrderedDict()
#: Seconds this process spent loading scenes and building BVHs (for the scale-out benchmark).
stats = {"loads": 0, "load_s": 0.0, "hits": 0}


def overrides_key(overrides: dict | None) -> tuple:
    """A hashable, content-based form of Material-path -> model overrides."""
    return tuple(sorted((str(k), repr(v)) for k, v in (overrides or {}).items()))


def tracer_for(scene_path, digest: str, camera=None, overrides=None, ocio=None, working_space=None,
               render_context: str = "usdBrdf", max_triangles: int | None = None):
    """The :class:`~.tracer.Tracer` of the scene, loaded on first use in this process."""
    from ..color.ocio import config_uri
    from .scene import load_scene
    from .tracer import Tracer

    from .scene_meshes import TRIANGLE_LIMIT

    if max_triangles is None:
        max_triangles = TRIANGLE_LIMIT.get()
    key = (digest, camera, overrides_key(overrides), config_uri(ocio), working_space, render_context, max_triangles)
    with _lock:
        if key in _tracers:
            _tracers.move_to_end(key)
            stats["hits"] += 1
            return _tracers[key]
    start = time.perf_counter()
    scene = load_scene(scene_path, camera=camera, overrides=overrides, ocio=ocio, working_space=working_space,
                       render_context=render_context, max_triangles=max_triangles)
    if scene.camera is None:
        raise SceneError(f"{scene_path}: no UsdGeom.Camera to render from")
    tracer = Tracer(scene)
    with _lock:
        stats["loads"] += 1
        stats["load_s"] += time.perf_counter() - start
        _tracers[key] = tracer
        _tracers.move_to_end(key)
        while len(_tracers) > KEEP:
            _tracers.popitem(last=False)
    return tracer


def clear() -> None:
    with _lock:
        _tracers.clear()
