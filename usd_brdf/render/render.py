"""Rendering a USD stage to an image: samples in fixed chunks, merged in a fixed order.

The chunking and the merge are :mod:`.chunks`'s: the chunks do not depend on who
renders them, threads here or Dask workers (:mod:`.distributed`), so a seed gives
one image, bit for bit, whatever the number of workers. Images are (H, W, 3)
float32 radiance, W/(m^2 sr), in the scene's working colour space.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import SceneError
from . import rng
from .digest import scene_digest
from .distributed import render_distributed
from .progressive import Accumulation
from .tracer import RenderSettings, Tracer
from .tracers import tracer_for


@dataclass
class RenderResult:
    image: np.ndarray                    # (H, W, 3) float32 radiance in ``working_space``
    settings: RenderSettings
    seconds: float
    working_space: str
    scene_digest: str
    aovs: dict = field(default_factory=dict)
    paths: int = 0                       # paths traced by this call (a resumed render: the rest only)
    render_context: str = "usdBrdf"
    accumulation: Accumulation | None = None

    @property
    def complete(self) -> bool:
        return self.accumulation is None or self.accumulation.complete


def render_scene(tracer: Tracer, settings: RenderSettings, progress=None) -> np.ndarray:
    """All chunks on this machine's threads, merged in order."""
    acc = Accumulation(settings.spp)
    render_chunks(tracer, settings, acc, progress)
    return acc.image()


def _primary_rays(tracer: Tracer, settings: RenderSettings, samples: int, stream: int):
    """``samples`` jittered camera rays per pixel (pixel-major), their sample ids, and origins/directions."""
    w, h = settings.width, settings.height
    pixels = np.repeat(np.arange(w * h), samples)
    ids = pixels.astype(np.uint64) * np.uint64(samples) + np.tile(np.arange(samples), w * h).astype(np.uint64)
    px = pixels % w + rng.uniform(settings.seed ^ stream, ids, 0)
    py = pixels // w + rng.uniform(settings.seed ^ stream, ids, 1)
    o, d, _ = tracer.scene.camera.rays(px, py, w, h)
    return ids, o, d


def aov_pass(tracer: Tracer, settings: RenderSettings, names: list[str], samples: int = 4) -> dict:
    """First-hit AOVs averaged over ``samples`` jittered rays per pixel: ``albedo`` (the
    BSDF's directional albedo estimated from one sample each, working space),
    ``normal`` (world shading normal), ``depth`` (distance along the ray; 0 on a miss)."""
    w, h = settings.width, settings.height
    ids, o, d = _primary_rays(tracer, settings, samples, 0xA0F)
    t, prim, bu, bv = tracer._intersect(o, d)
    hit = prim >= 0
    out = {}
    albedo = np.zeros((len(o), 3))
    normal = np.zeros((len(o), 3))
    if np.any(hit):
        p, frame, ng, wo, mats, uv = tracer._shading(prim[hit], bu[hit], bv[hit], d[hit])
        normal[hit] = frame[:, 2]
        if "albedo" in names:
            u = [rng.uniform(settings.seed ^ 0xA0F, ids[hit], 2 + k) for k in range(3)]
            values = np.zeros((int(hit.sum()), 3))
            for m in np.unique(mats):
                sel = mats == m
                bsdf = tracer.scene.materials[m].bsdf_at(uv[sel])
                wi, pdf, ok = bsdf.sample(wo[sel], u[0][sel], u[1][sel], u[2][sel])
                f = bsdf.eval(wi, wo[sel])
                values[sel] = np.where(ok[:, None], f * wi[:, 2:3] / np.maximum(pdf, 1e-300)[:, None], 0.0)
            albedo[hit] = values
    if "albedo" in names:
        out["albedo"] = albedo.reshape(h, w, samples, 3).mean(axis=2)
    if "normal" in names:
        out["normal"] = normal.reshape(h, w, samples, 3).mean(axis=2)
    if "depth" in names:
        out["depth"] = np.where(hit, t, 0.0).reshape(h, w, samples).mean(axis=2)
    return out


def coverage(tracer: Tracer, settings: RenderSettings, materials: list[str], samples: int = 16) -> np.ndarray:
    """The fraction of each pixel's area (``samples`` jittered primary rays) whose first hit
    is bound to one of ``materials`` (Material prim paths): an (H, W) matte in [0, 1]."""
    unknown = sorted(set(materials) - {m.path for m in tracer.scene.materials})
    if unknown:
        raise SceneError(f"{tracer.scene.source}: no geometry bound to {', '.join(unknown)}")
    wanted = np.array([m.path in materials for m in tracer.scene.materials])
    _, o, d = _primary_rays(tracer, settings, samples, 0xC0F)
    _, prim, _, _ = tracer._intersect(o, d)
    inside = np.zeros(len(o), bool)
    hit = prim >= 0
    inside[hit] = wanted[tracer.scene.material_ids[prim[hit]]]
    return inside.reshape(settings.height, settings.width, samples).mean(axis=2)


def render_chunks(tracer: Tracer, settings: RenderSettings, acc: Accumulation, progress=None, stop=None,
                  on_chunk=None) -> None:
    """Render ``acc``'s missing chunks in order on this machine's threads, adding each to
    ``acc`` (then calling ``on_chunk(acc)``); returns early once ``stop`` (a
    ``threading.Event``) is set, dropping the chunk under way."""
    n_pix = settings.width * settings.height
    for k in acc.missing():
        lo, hi = acc.ranges[k]
        done = [0]

        def count(paths, done=done):
            done[0] += paths
            if progress is not None:
                progress(paths)

        part = tracer.render_samples(settings, lo, hi, count, stop=stop)
        if done[0] < n_pix * (hi - lo):         # stopped: batches were skipped
            return
        acc.add(k, part)
        if on_chunk is not None:
            on_chunk(acc)
        if stop is not None and stop.is_set():
            return


def render_file(scene_path: str | os.PathLike, settings: RenderSettings, camera: str | None = None,
                overrides: dict | None = None, aovs: list[str] | None = None, ocio: str | None = None,
                progress_factory=None, scheduler: str | None = None, workers: int | None = None,
                working_space: str | None = None, render_context: str = "usdBrdf",
                accumulation: Accumulation | None = None, stop=None, digest: str | None = None,
                max_triangles: int | None = None, worker_threads: int = 1, on_chunk=None) -> RenderResult:
    """Load, render (threads, or Dask when ``scheduler``/``workers`` asks for it) and return the image.

    ``render_context`` is ``usdBrdf`` (measured shaders first) or ``universal`` (every
    Material by its UsdPreviewSurface, as a renderer without usd_brdf sees it).
    ``accumulation`` continues a partial render (:mod:`.progressive`); once ``stop`` is
    set the render ends early and the result holds the samples done (``complete`` false,
    no AOVs); ``on_chunk(acc)`` is called after every chunk added (checkpoints). The
    scene is loaded once per process (:mod:`.tracers`).
    """
    from .scene_meshes import TRIANGLE_LIMIT

    start = time.perf_counter()
    digest = digest or scene_digest(scene_path)
    limit = TRIANGLE_LIMIT.get() if max_triangles is None else max_triangles
    tracer = tracer_for(scene_path, digest, camera, overrides, ocio, working_space, render_context, limit)
    scene = tracer.scene
    acc = accumulation if accumulation is not None else Accumulation(settings.spp)
    n_pix = settings.width * settings.height
    total_paths = n_pix * settings.spp
    done_before = n_pix * acc.spp_done
    bar = None
    if progress_factory:
        bar = progress_factory(total_paths, initial=done_before) if done_before else progress_factory(total_paths)
    try:
        if scheduler is not None or (workers is not None and workers > 1):
            render_distributed(scene_path, settings, camera, overrides, ocio, scheduler, workers,
                               bar.update if bar else None, working_space, render_context, accumulation=acc, stop=stop, digest=digest,
                               max_triangles=limit, worker_threads=worker_threads, on_chunk=on_chunk)
        else:
            render_chunks(tracer, settings, acc, bar.update if bar else None, stop, on_chunk)
    finally:
        if bar:
            bar.close()
    extra = aov_pass(tracer, settings, aovs) if aovs and acc.complete else {}
    image = acc.image() if (acc.total is not None or acc.pending) else np.zeros((settings.height, settings.width, 3),
                                                                              np.float32)
    seconds = time.perf_counter() - start
    return RenderResult(image, settings, seconds, scene.working_space, digest, extra, n_pix * acc.spp_done - done_before,
                        render_context, acc)


def metadata(result: RenderResult, scene_path, ocio: str | None) -> dict:
    from ..color.ocio import config_uri

    return {
        "oiio:ColorSpace": result.working_space,
        "usdBrdf:colorSpace": result.working_space,
        "usdBrdf:ocioConfig": config_uri(ocio),
        "usdBrdf:spp": int(result.settings.spp),
        "usdBrdf:seed": int(result.settings.seed),
        "usdBrdf:renderTime": f"{result.seconds:.3f}",
        "usdBrdf:sceneDigest": result.scene_digest,
        "usdBrdf:scene": str(scene_path),
        "usdBrdf:renderContext": result.render_context,
        "usdBrdf:render": asdict(result.settings),
    }
