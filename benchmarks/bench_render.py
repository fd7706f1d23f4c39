"""Benchmark: the reference path tracer against Mitsuba 3 on the cross-validation scene.

The scene of :mod:`usd_brdf.render.crossval` (rough gold sphere, Lambertian ground,
the city probe with its sun) at 256 x 256 and 64 spp, path depth 6, rendered by
usd_brdf (threads on every core) and by Mitsuba 3 ``scalar_rgb`` and ``llvm_ad_rgb``
(each renders once to warm up, JIT included, then is timed) in the same run. Reports
render times, samples/s, the ratios to each Mitsuba variant, our path vertices per
second against raw embreex intersection throughput (incoherent rays on the same BVH,
same threads), the mean relative difference of the images, and where our time goes
(cProfile shares of a smaller render). One JSON line; ``--markdown`` adds a table.
Run: ``python benchmarks/bench_render.py [--res 256] [--spp 64]``.

``--workers N`` measures scale-out instead: the same render on a LocalCluster of one
single-thread Dask worker, then of N, each cluster started, every worker warmed
(:func:`usd_brdf.render.distributed.warm_worker`: scene load and first render, timed
per worker), then the render timed. Reports each worker's start-up (cluster start,
scene load, first render), the warm render times, the speedup of N workers over one
(warm, and cold: start-up included), and that the images are bit-identical to the
threaded render. It also measures the machine's own ceiling (``process_ceiling``): N plain
processes (no Dask, one thread each, warmed first) rendering the whole frame at once against
one alone; Dask's speedup over that ceiling is what the chunking and transfers cost.
Run: ``python benchmarks/bench_render.py --workers 2 [--res 128] [--spp 512]``.

Time to equal error (issue 20, item 7), in the same run: a Mitsuba 3 ``llvm_ad_rgb``
reference of the same scene at ``--ref-spp`` (4096) is rendered once and cached under the
system temp folder (``usd_brdf_bench_ref/``, keyed by the probe's bytes, resolution, spp
and depth). Each renderer (ours, ``scalar_rgb``, ``llvm_ad_rgb``) renders at ``spp / 4``
and ``spp``; its RMSE against the reference is taken over the pixels that see geometry
(the sky excluded, as :mod:`bench_variance`), with the reference's own variance
(``c_llvm / ref_spp``) subtracted from the MSE. Under the 1/spp law ``MSE = c / spp``
each renderer's ``c`` is the mean of ``MSE * spp`` over its two renders (both are
reported, so the law can be checked) and its time per sample per pixel is taken from the
``spp`` render; the time to reach our MSE at ``spp`` is then ``(c / MSE_ours) * t_per_spp``
(interpolated or extrapolated by that law), and the ratios are ours over theirs.
Our renders (equal spp and both levels) are timed before the process first imports Mitsuba.
``--kernel numpy`` times the numpy reference path instead of the compiled wavefront.

``--cold-compile`` also times a first render (the bench scene at 32 x 32, 4 spp) in a fresh
process whose numba cache is an empty temporary folder: the compilation every first render
after an install pays (``cold_first_render_s``, with the process's CPU seconds).
``--thread-scaling`` also renders the timed frame on one thread and reports the speedup of
all threads over one (``thread_speedup``): how much of a vertex's work runs outside the GIL.

``--breakdown`` (issue 20, the feasibility of the throughput bars): the frame again on
ONE thread, every Embree call timed (closest hit and occlusion apart), and Mitsuba 3
``llvm_ad_rgb`` on one thread too (``drjit.set_thread_count(1)``), so the seconds add up
to one core's wall time. It reports the time inside Embree, the rays per path, the rest
(shading, sampling, bookkeeping, Python) per path vertex, and what that rest would have to
be per vertex to meet each bar: vertex share >= 50% of raw Embree (raw: incoherent
closest-hit rays, one thread) and equal-spp time <= 1.5x ``llvm_ad_rgb``; next to
``llvm_ad_rgb``'s whole time per vertex (its vertices taken as ours: same scene, depth
and camera; its Russian roulette starts two bounces later, so it traces at least as many).
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import hashlib
import json
import os
import pstats
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from usd_brdf.render import crossval
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer

REPO = Path(__file__).resolve().parents[1]
PROBE = REPO / "tests" / "data" / "hdri" / "city.exr"     # CC0, tests/data/README.md
DEPTH = 6
REF_SPP = 4096
CANDIDATES = RenderSettings().dome_candidates      # our dome estimator's candidates (--dome-candidates)
REF_SEED = 7919            # the reference's seed: independent of the measured renders (seed 0)


def raw_embree_rays_per_s(tracer: Tracer, threads: int, n: int = 1_000_000) -> float:
    """Incoherent rays (random origins in the scene's box, random directions), closest hit."""
    rng = np.random.default_rng(0)
    lo, hi = tracer.scene.bounds()
    o = (lo + rng.random((n, 3)) * (hi - lo)).astype(np.float32)
    d = rng.normal(size=(n, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    parts = np.array_split(np.arange(n), threads * 8)
    start = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(lambda idx: tracer.embree.run(o[idx], d[idx], output=1), parts))
    return n / (time.perf_counter() - start)


class TimedEmbree:
    """An Embree scene whose ``run`` calls are timed: seconds inside closest-hit and occlusion calls."""

    def __init__(self, inner):
        self.inner = inner
        self.seconds = {"closest": 0.0, "occluded": 0.0}
        self._lock = threading.Lock()

    def run(self, *args, **kwargs):
        kind = "occluded" if kwargs.get("query") == "OCCLUDED" else "closest"
        start = time.perf_counter()
        out = self.inner.run(*args, **kwargs)
        with self._lock:
            self.seconds[kind] += time.perf_counter() - start
        return out


def _mitsuba_one_thread(plain: Path, res: int, spp: int) -> float | None:
    """``llvm_ad_rgb``'s render time of the bench frame on one thread (JIT warmed first), or None."""
    try:
        import drjit as dr
        import mitsuba as mi

        mi.set_variant("llvm_ad_rgb")
    except (ImportError, AttributeError):
        return None
    scene = crossval.mitsuba_scene(plain, res, res, spp, DEPTH)    # loaded on all threads (load_dict hangs on 1)
    threads = dr.thread_count()
    dr.set_thread_count(1)
    try:
        np.array(mi.render(scene, spp=4))
        start = time.perf_counter()
        np.array(mi.render(scene, spp=spp, seed=0))
        return time.perf_counter() - start
    finally:
        dr.set_thread_count(threads)


def breakdown(tracer: Tracer, plain: Path, res: int, spp: int, kernel: str) -> dict:
    """One-thread time budget of the bench frame (module docstring, ``--breakdown``): times in
    seconds, per-vertex costs in nanoseconds."""
    timed = TimedEmbree(tracer.embree)
    tracer.embree = timed
    tracer.stats.update(rays=0, shadow_rays=0, paths=0)
    try:
        start = time.perf_counter()
        render_scene(tracer, RenderSettings(res, res, spp, 0, DEPTH, 1, kernel=kernel, dome_candidates=CANDIDATES))
        total = time.perf_counter() - start
    finally:
        tracer.embree = timed.inner
    stats = dict(tracer.stats)
    raw = raw_embree_rays_per_s(tracer, 1)
    v = max(stats["rays"], 1)
    embree = timed.seconds["closest"] + timed.seconds["occluded"]
    rest = total - embree
    ns = 1e9 / v
    out = {"threads": 1, "res": res, "spp": spp, "render_s": round(total, 3),
           "embree_closest_s": round(timed.seconds["closest"], 3),
           "embree_occluded_s": round(timed.seconds["occluded"], 3),
           "embree_share": round(embree / total, 3),
           "paths": stats["paths"], "path_vertices": stats["rays"], "shadow_rays": stats["shadow_rays"],
           "rays_per_path": round((stats["rays"] + stats["shadow_rays"]) / max(stats["paths"], 1), 3),
           "vertices_per_path": round(stats["rays"] / max(stats["paths"], 1), 3),
           "raw_embree_rays_per_s_1thread": round(raw),
           "vertex_share_of_raw_embree": round(v / total / raw, 3),
           "ns_per_vertex": {"total": round(total * ns, 1), "embree": round(embree * ns, 1),
                             "rest": round(rest * ns, 1), "raw_embree_ray": round(1e9 / raw, 1)}}
    rays = stats["rays"] + stats["shadow_rays"]
    out["embree_ns_per_ray_in_render"] = round(embree * 1e9 / max(rays, 1), 1)
    # vertex share >= 50%: V / t >= raw / 2, i.e. t <= 2 V / raw, so the rest may take 2 / raw - embree / V
    out["rest_ns_for_vertex_share_50"] = round(2e9 / raw - embree * ns, 1)
    # the same bar if the render's rays (closest + shadow) ran at the raw rate
    out["rest_ns_for_vertex_share_50_at_raw_ray_cost"] = round((2.0 - rays / v) * 1e9 / raw, 1)
    llvm = _mitsuba_one_thread(plain, res, spp)
    if llvm is not None:
        out["llvm_ad_rgb_1thread_s"] = round(llvm, 3)
        out["ratio_to_llvm_1thread"] = round(total / llvm, 2)
        out["llvm_ns_per_vertex_total"] = round(llvm * ns, 1)
        out["rest_ns_for_equal_spp_1p5x_llvm"] = round((1.5 * llvm - embree) * ns, 1)
        out["rest_ns_for_equal_spp_1x_llvm"] = round((llvm - embree) * ns, 1)
    out["rest_cut_needed"] = {k: round(rest * ns / out[k], 2) if out.get(k, 0) > 0 else "infeasible (Embree alone)"
                              for k in ("rest_ns_for_vertex_share_50", "rest_ns_for_equal_spp_1p5x_llvm")
                              if k in out}
    return out


_COLD = """
import os, sys, time
start = time.perf_counter()
from pathlib import Path
from usd_brdf.render import crossval
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
tmp = Path(sys.argv[1])
plain = crossval.plain_probe(Path(sys.argv[2]), tmp / "city.exr")
tracer = Tracer(load_scene(crossval.write_usd(tmp / "xval.usda", plain), overrides=crossval.models(),
                           working_space="Linear Rec.709 (sRGB)"))
render_scene(tracer, RenderSettings(32, 32, 4, 0, int(sys.argv[3]), 1, kernel=sys.argv[4]))
print(time.perf_counter() - start, time.process_time())
"""


def cold_first_render(kernel: str) -> dict:
    """Wall and CPU seconds of a fresh process's first render with an empty numba cache."""
    import subprocess

    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        out = subprocess.run([sys.executable, "-c", _COLD, tmp, str(PROBE), str(DEPTH), kernel], env=env,
                             capture_output=True, text=True, check=True)
    wall, cpu = (float(x) for x in out.stdout.split()[-2:])
    return {"cold_first_render_s": round(wall, 1), "cold_first_render_cpu_s": round(cpu, 1),
            "load_during_cold": os.getloadavg()[0]}


def profile_shares(tracer: Tracer, settings: RenderSettings, top: int = 8) -> dict:
    small = RenderSettings(settings.width // 2, settings.height // 2, 8, settings.seed, settings.max_depth, 1,
                           kernel=settings.kernel, dome_candidates=settings.dome_candidates)
    prof = cProfile.Profile()
    prof.enable()
    tracer.render_samples(small, 0, small.spp)
    prof.disable()
    stats = pstats.Stats(prof)
    total = max(stats.total_tt, 1e-9)
    rows = sorted(((v[2], f"{Path(k[0]).name}:{k[2]}") for k, v in stats.stats.items()), reverse=True)[:top]
    return {name: round(tt / total, 3) for tt, name in rows}


def reference(plain: Path, res: int, ref_spp: int):
    """The ``llvm_ad_rgb`` reference ``(res, res, 3)`` at ``ref_spp`` (cached in the temp folder), or None."""
    key = hashlib.sha256(plain.read_bytes() + f"{res} {ref_spp} {DEPTH} {REF_SEED}".encode()).hexdigest()[:20]
    cache = Path(tempfile.gettempdir()) / "usd_brdf_bench_ref" / f"xval-{key}.npy"
    if cache.exists():
        return np.load(cache), 0.0
    try:
        import mitsuba as mi

        mi.set_variant("llvm_ad_rgb")
    except (ImportError, AttributeError) as exc:
        print(f"bench_render: no llvm_ad_rgb reference: {exc}", file=sys.stderr)
        return None, 0.0
    start = time.perf_counter()
    image = np.array(mi.render(crossval.mitsuba_scene(plain, res, res, ref_spp, DEPTH), spp=ref_spp, seed=REF_SEED),
                     dtype=np.float64)[..., :3]
    seconds = time.perf_counter() - start
    cache.parent.mkdir(parents=True, exist_ok=True)
    partial = cache.with_suffix(f".{os.getpid()}.npy")
    np.save(partial, image)
    os.replace(partial, cache)
    return image, seconds


def geometry_mask(tracer: Tracer, res: int) -> np.ndarray:
    """``(H, W)`` True where the ray through the pixel centre hits geometry."""
    pix = np.arange(res * res)
    o, d, _ = tracer.scene.camera.rays(pix % res + 0.5, pix // res + 0.5, res, res)
    return (tracer._intersect(o, d)[1] >= 0).reshape(res, res)


def timed_renders(render, levels) -> list[dict]:
    """``render(spp) -> image`` timed at each spp of ``levels``."""
    out = []
    for spp in levels:
        start = time.perf_counter()
        image = render(spp)
        out.append({"spp": spp, "seconds": time.perf_counter() - start, "image": image})
    return out


def error_curve(renders: list[dict], ref: np.ndarray, mask: np.ndarray) -> list[dict]:
    """The :func:`timed_renders` with their MSE against ``ref`` over ``mask`` (RGB mean)."""
    return [{"spp": r["spp"], "seconds": r["seconds"],
             "mse": float(np.mean(((r["image"][..., :3] - ref) ** 2).mean(axis=-1)[mask]))} for r in renders]


def error_levels(spp: int) -> list[int]:
    return sorted({max(spp // 4, 1), spp})


def equal_error(curves: dict, ref_spp: int) -> dict:
    """Time to equal error under the 1/spp law (module docstring), from ``curves`` by renderer."""
    llvm = curves.get("llvm_ad_rgb")
    ref_var = (float(np.mean([c["mse"] / (1.0 / c["spp"] + 1.0 / ref_spp) for c in llvm])) / ref_spp
               if llvm else 0.0)
    fits = {}
    for name, curve in curves.items():
        consts = [max(c["mse"] - ref_var, 1e-300) * c["spp"] for c in curve]
        top = curve[-1]
        fits[name] = {"c_per_level": [round(k, 6) for k in consts], "c": float(np.mean(consts)),
                      "s_per_spp": top["seconds"] / top["spp"],
                      "rmse_per_level": [round(float(np.sqrt(max(c["mse"] - ref_var, 0.0))), 6) for c in curve],
                      "seconds_per_level": [round(c["seconds"], 3) for c in curve]}
    ours = curves["ours"][-1]
    target = max(ours["mse"] - ref_var, 1e-300)
    out = {"law": "MSE = c / spp (c: mean of MSE*spp over spp/4 and spp; reference variance subtracted)",
           "target_rmse": round(float(np.sqrt(target)), 6), "reference_variance": ref_var}
    for name, fit in fits.items():
        spp_needed = fit["c"] / target
        fit["spp_to_target"] = round(spp_needed, 1)
        fit["seconds_to_target"] = round(spp_needed * fit["s_per_spp"], 3)
        fit["s_per_spp"] = round(fit["s_per_spp"], 5)
        fit["c"] = round(fit["c"], 6)
        out[name] = fit
    for name in fits:
        if name != "ours":
            out[f"ratio_to_{name}"] = round(fits["ours"]["seconds_to_target"] / fits[name]["seconds_to_target"], 2)
    return out


def our_error_renders(tracer: Tracer, res: int, spp: int, kernel: str) -> list[dict]:
    """Our renders of the equal-error curve, timed before this process first imports Mitsuba
    (so that no renderer is timed with another one loaded beside it)."""
    threads = os.cpu_count() or 1
    return timed_renders(lambda n: render_scene(tracer, RenderSettings(
        res, res, n, 0, DEPTH, threads, kernel=kernel, dome_candidates=CANDIDATES)), error_levels(spp))


def time_to_equal_error(tracer: Tracer, plain: Path, res: int, spp: int, ref_spp: int, ours: list[dict]) -> dict:
    """``ours`` (:func:`our_error_renders`) and renders of both Mitsuba variants at spp / 4 and
    spp against the cached reference."""
    ref, ref_seconds = reference(plain, res, ref_spp)
    if ref is None:
        return {}
    mask = geometry_mask(tracer, res)
    curves = {"ours": error_curve(ours, ref, mask)}
    import mitsuba as mi

    for variant in ("scalar_rgb", "llvm_ad_rgb"):
        try:
            mi.set_variant(variant)
            scene = crossval.mitsuba_scene(plain, res, res, spp, DEPTH)
            np.array(mi.render(scene, spp=4))                        # warm-up (the LLVM JIT compiles here)
            renders = timed_renders(lambda n: np.array(mi.render(scene, spp=n, seed=0), dtype=np.float64),
                                    error_levels(spp))
            curves[variant] = error_curve(renders, ref, mask)
        except Exception as exc:                                     # a variant that cannot run here
            print(f"bench_render: mitsuba {variant} unavailable: {exc}", file=sys.stderr)
    out = equal_error(curves, ref_spp)
    out.update(reference_spp=ref_spp, reference_render_s=round(ref_seconds, 1), geometry_pixels=int(mask.sum()))
    return out


def mitsuba_times(plain: Path, res: int, spp: int) -> dict:
    try:
        import mitsuba as mi
    except ImportError:
        return {}
    out = {}
    for variant in ("scalar_rgb", "llvm_ad_rgb"):
        try:
            mi.set_variant(variant)
            scene = crossval.mitsuba_scene(plain, res, res, spp, DEPTH)
            np.array(mi.render(scene, spp=4))                        # warm-up (the LLVM JIT compiles here)
            start = time.perf_counter()
            image = np.array(mi.render(scene, spp=spp, seed=0), dtype=np.float64)
            out[variant] = (time.perf_counter() - start, image)
        except Exception as exc:                                     # a variant that cannot run here
            print(f"bench_render: mitsuba {variant} unavailable: {exc}", file=sys.stderr)
    return out


def _cluster_run(scene_path: Path, settings: RenderSettings, workers: int) -> dict:
    """One LocalCluster of ``workers`` single-thread workers: start-up per worker, then the render."""
    from usd_brdf.render.distributed import dask_client, render_distributed, warm_worker, worker_stats
    from usd_brdf.render.render import scene_digest

    digest = scene_digest(scene_path)
    space = "Linear Rec.709 (sRGB)"
    start = time.perf_counter()
    with dask_client(workers=workers) as client:
        client.wait_for_workers(workers)
        t_cluster = time.perf_counter() - start
        warm = client.run(warm_worker, str(scene_path), digest, None, crossval.models(), None, space)
        t_warm = time.perf_counter() - start
        begin = time.perf_counter()
        image = render_distributed(scene_path, settings, overrides=crossval.models(), working_space=space,
                                   digest=digest, client=client)
        t_render = time.perf_counter() - begin
        loads = {w["pid"]: w["loads"] for w in client.run(worker_stats).values()}
    return {"workers": workers, "cluster_start_s": round(t_cluster, 2), "startup_s": round(t_warm, 2),
            "per_worker": [{"pid": w["pid"], "load_s": round(w["load_s"], 2),
                            "first_render_s": round(w["first_render_s"], 2), "scene_loads": loads.get(w["pid"])}
                           for w in warm.values()],
            "render_s": round(t_render, 2), "image": image}


_CEILING = """
import sys, time
from usd_brdf.render import crossval
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
res, spp, depth = (int(x) for x in sys.argv[2:5])
tracer = Tracer(load_scene(sys.argv[1], overrides=crossval.models(), working_space="Linear Rec.709 (sRGB)"))
render_scene(tracer, RenderSettings(32, 32, 4, 0, depth, 1))
print("ready", flush=True)
sys.stdin.readline()
start = time.perf_counter()
render_scene(tracer, RenderSettings(res, res, spp, 0, depth, 1))
print(time.perf_counter() - start, flush=True)
"""


def _concurrent_renders(scene_path: Path, res: int, spp: int, n: int) -> list[float]:
    """``n`` plain processes (no Dask), each one thread of everything, each rendering the whole
    frame: loaded and warmed first, then started together; their render seconds."""
    import subprocess

    from usd_brdf.render.distributed import worker_env

    env = {**os.environ, **worker_env(1)}
    procs = [subprocess.Popen([sys.executable, "-c", _CEILING, str(scene_path), str(res), str(spp), str(DEPTH)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env) for _ in range(n)]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    seconds = [float(p.stdout.readline()) for p in procs]
    for p in procs:
        p.wait()
    return seconds


def process_ceiling(scene_path: Path, res: int, spp: int, n: int) -> dict:
    """The scale-out this machine allows with no Dask at all: one single-thread process rendering
    the frame alone, against ``n`` of them rendering it at once (shared caches, memory bandwidth,
    and vCPUs that may be hyperthreads of one core). ``ceiling_speedup`` is ``n t_one /
    t_slowest``: the speedup of ``n`` perfectly balanced workers with no overhead."""
    one = _concurrent_renders(scene_path, res, spp, 1)[0]
    many = _concurrent_renders(scene_path, res, spp, n)
    return {"one_process_s": round(one, 2), f"{n}_processes_s": [round(t, 2) for t in many],
            "ceiling_speedup": round(n * one / max(many), 2)}


def scale_out(workers: int, res: int, spp: int) -> dict:
    """The --workers report: one single-thread worker against ``workers`` of them."""
    with tempfile.TemporaryDirectory() as tmp:
        plain = crossval.plain_probe(PROBE, Path(tmp) / "city.exr")
        scene_path = crossval.write_usd(Path(tmp) / "xval.usda", plain)
        settings = RenderSettings(res, res, spp, 0, DEPTH, 1)
        one = _cluster_run(scene_path, settings, 1)
        many = _cluster_run(scene_path, settings, workers)
        tracer = Tracer(load_scene(scene_path, overrides=crossval.models(), working_space="Linear Rec.709 (sRGB)"))
        threaded = render_scene(tracer, RenderSettings(res, res, spp, 0, DEPTH, os.cpu_count() or 1))
        ceiling = process_ceiling(scene_path, res, spp, workers)
    identical = bool(np.array_equal(one.pop("image"), threaded) and np.array_equal(many.pop("image"), threaded))
    return {"mode": "scale-out", "res": res, "spp": spp, "max_depth": DEPTH, "one_worker": one,
            f"{workers}_workers": many, "speedup_warm": round(one["render_s"] / max(many["render_s"], 1e-9), 2),
            "speedup_cold": round((one["startup_s"] + one["render_s"]) /
                                  max(many["startup_s"] + many["render_s"], 1e-9), 2),
            "bit_identical_to_threads": identical, "process_ceiling": ceiling,
            "speedup_over_ceiling": round(one["render_s"] / max(many["render_s"], 1e-9) / ceiling["ceiling_speedup"], 3)}


def main(argv: list[str] | None = None) -> int:
    global CANDIDATES
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--res", type=int, default=256)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--ref-spp", type=int, default=REF_SPP, help="spp of the llvm_ad_rgb reference (cached)")
    parser.add_argument("--kernel", default="numba", choices=("numba", "numpy"), help="our per-vertex code")
    parser.add_argument("--no-equal-error", action="store_true", help="skip the time-to-equal-error renders")
    parser.add_argument("--workers", type=int, help="measure scale-out: 1 single-thread Dask worker against N")
    parser.add_argument("--cold-compile", action="store_true", help="time a first render with an empty numba cache")
    parser.add_argument("--thread-scaling", action="store_true", help="time the render on one thread too")
    parser.add_argument("--breakdown", action="store_true",
                        help="one-thread budget: time inside Embree, rest per vertex, what each throughput bar needs")
    parser.add_argument("--dome-candidates", type=int, help="our resampled dome estimator's candidates per strategy "
                        f"(default {CANDIDATES}; 0: plain NEE)")
    args = parser.parse_args(argv)
    if args.dome_candidates is not None:
        CANDIDATES = args.dome_candidates
    if args.workers:
        report = scale_out(args.workers, args.res, args.spp)
        print(json.dumps(report))
        if args.markdown:
            many = report[f"{args.workers}_workers"]
            print("\n| workers | start-up (s) | render (s) |\n|---|---|---|")
            for run in (report["one_worker"], many):
                print(f"| {run['workers']} | {run['startup_s']:.2f} | {run['render_s']:.2f} |")
            print(f"\nspeedup {report['speedup_warm']}x warm, {report['speedup_cold']}x with start-up; "
                  f"{args.workers} plain processes at once: {report['process_ceiling']['ceiling_speedup']}x")
        return 0
    threads = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        plain = crossval.plain_probe(PROBE, Path(tmp) / "city.exr")
        scene_path = crossval.write_usd(Path(tmp) / "xval.usda", plain)
        start = time.perf_counter()
        tracer = Tracer(load_scene(scene_path, overrides=crossval.models(), working_space="Linear Rec.709 (sRGB)"))
        t_load = time.perf_counter() - start
        settings = RenderSettings(args.res, args.res, args.spp, 0, DEPTH, threads, kernel=args.kernel,
                                  dome_candidates=CANDIDATES)
        start = time.perf_counter()
        render_scene(tracer, RenderSettings(32, 32, 4, 0, DEPTH, threads, kernel=args.kernel))   # compile the kernels
        t_first = time.perf_counter() - start
        tracer.stats.update(rays=0, shadow_rays=0, paths=0)
        start = time.perf_counter()
        ours = render_scene(tracer, settings).astype(np.float64)
        t_ours = time.perf_counter() - start
        stats = dict(tracer.stats)
        scaling = {}
        if args.thread_scaling:
            start = time.perf_counter()
            render_scene(tracer, dataclasses.replace(settings, threads=1))
            t_one = time.perf_counter() - start
            scaling = {"one_thread_render_s": round(t_one, 2), "thread_speedup": round(t_one / t_ours, 2)}
        raw = raw_embree_rays_per_s(tracer, threads)
        shares = profile_shares(tracer, settings)
        error_renders = None if args.no_equal_error else our_error_renders(tracer, args.res, args.spp, args.kernel)
        theirs = mitsuba_times(plain, args.res, args.spp)               # Mitsuba is imported from here on
        budget = breakdown(tracer, plain, args.res, args.spp, args.kernel) if args.breakdown else {}
        equal = {} if error_renders is None else time_to_equal_error(tracer, plain, args.res, args.spp,
                                                                     args.ref_spp, error_renders)
    samples = args.res * args.res * args.spp
    vertices = stats["rays"]
    result = {
        "res": args.res, "spp": args.spp, "max_depth": DEPTH, "threads": threads, "kernel": tracer.kernel_for(settings),
        "dome_candidates": CANDIDATES,
        "first_render_s": round(t_first, 2), "load": os.getloadavg()[0],
        "usd_brdf_load_s": round(t_load, 2), "usd_brdf_render_s": round(t_ours, 2),
        "usd_brdf_samples_per_s": round(samples / t_ours),
        "path_vertices_per_s": round(vertices / t_ours), "shadow_rays_per_s": round(stats["shadow_rays"] / t_ours),
        "raw_embree_rays_per_s": round(raw),
        "vertex_share_of_raw_embree": round(vertices / t_ours / raw, 3),
        "rays_per_path": round((stats["rays"] + stats["shadow_rays"]) / max(stats["paths"], 1), 2),
        "profile_share": shares,
        "equal_error": equal,
        **scaling,
        **({"breakdown": budget} if budget else {}),
        **(cold_first_render(args.kernel) if args.cold_compile else {}),
    }
    for variant, (seconds, image) in theirs.items():
        result[f"mitsuba_{variant}_s"] = round(seconds, 2)
        result[f"mitsuba_{variant}_samples_per_s"] = round(samples / seconds)
        result[f"ratio_to_{variant}"] = round(t_ours / seconds, 2)
        result[f"mean_rel_diff_{variant}"] = round(float(abs(ours.mean() - image.mean()) / image.mean()), 4)
    print(json.dumps(result))
    if args.markdown:
        print("\n| renderer | time (s) | samples/s | ratio (ours / it) |\n|---|---|---|---|")
        print(f"| usd_brdf ({threads} threads) | {t_ours:.2f} | {samples / t_ours:,.0f} | 1 |")
        for variant, (seconds, _) in theirs.items():
            print(f"| Mitsuba 3 {variant} | {seconds:.2f} | {samples / seconds:,.0f} | {t_ours / seconds:.2f} |")
        if equal:
            print(f"\ntime to RMSE {equal['target_rmse']} (1/spp law)\n\n| renderer | RMSE at spp/4, spp | "
                  "MSE*spp | s to target | ours / it |\n|---|---|---|---|---|")
            for name in ("ours", "scalar_rgb", "llvm_ad_rgb"):
                if name in equal:
                    e = equal[name]
                    print(f"| {name} | {e['rmse_per_level']} | {e['c_per_level']} | {e['seconds_to_target']} | "
                          f"{equal.get(f'ratio_to_{name}', 1)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
