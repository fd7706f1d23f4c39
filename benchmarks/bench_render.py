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
threaded render. Run: ``python benchmarks/bench_render.py --workers 2 [--res 128] [--spp 512]``.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
import tempfile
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


def profile_shares(tracer: Tracer, settings: RenderSettings, top: int = 8) -> dict:
    small = RenderSettings(settings.width // 2, settings.height // 2, 8, settings.seed, settings.max_depth, 1)
    prof = cProfile.Profile()
    prof.enable()
    tracer.render_samples(small, 0, small.spp)
    prof.disable()
    stats = pstats.Stats(prof)
    total = max(stats.total_tt, 1e-9)
    rows = sorted(((v[2], f"{Path(k[0]).name}:{k[2]}") for k, v in stats.stats.items()), reverse=True)[:top]
    return {name: round(tt / total, 3) for tt, name in rows}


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
    identical = bool(np.array_equal(one.pop("image"), threaded) and np.array_equal(many.pop("image"), threaded))
    return {"mode": "scale-out", "res": res, "spp": spp, "max_depth": DEPTH, "one_worker": one,
            f"{workers}_workers": many, "speedup_warm": round(one["render_s"] / max(many["render_s"], 1e-9), 2),
            "speedup_cold": round((one["startup_s"] + one["render_s"]) /
                                  max(many["startup_s"] + many["render_s"], 1e-9), 2),
            "bit_identical_to_threads": identical}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--res", type=int, default=256)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--workers", type=int, help="measure scale-out: 1 single-thread Dask worker against N")
    args = parser.parse_args(argv)
    if args.workers:
        report = scale_out(args.workers, args.res, args.spp)
        print(json.dumps(report))
        if args.markdown:
            many = report[f"{args.workers}_workers"]
            print("\n| workers | start-up (s) | render (s) |\n|---|---|---|")
            for run in (report["one_worker"], many):
                print(f"| {run['workers']} | {run['startup_s']:.2f} | {run['render_s']:.2f} |")
            print(f"\nspeedup {report['speedup_warm']}x warm, {report['speedup_cold']}x with start-up")
        return 0
    threads = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        plain = crossval.plain_probe(PROBE, Path(tmp) / "city.exr")
        scene_path = crossval.write_usd(Path(tmp) / "xval.usda", plain)
        start = time.perf_counter()
        tracer = Tracer(load_scene(scene_path, overrides=crossval.models(), working_space="Linear Rec.709 (sRGB)"))
        t_load = time.perf_counter() - start
        settings = RenderSettings(args.res, args.res, args.spp, 0, DEPTH, threads)
        render_scene(tracer, RenderSettings(32, 32, 4, 0, DEPTH, threads))         # compile the kernels
        tracer.stats.update(rays=0, shadow_rays=0, paths=0)
        start = time.perf_counter()
        ours = render_scene(tracer, settings).astype(np.float64)
        t_ours = time.perf_counter() - start
        stats = dict(tracer.stats)
        theirs = mitsuba_times(plain, args.res, args.spp)
        raw = raw_embree_rays_per_s(tracer, threads)
        shares = profile_shares(tracer, settings)
    samples = args.res * args.res * args.spp
    vertices = stats["rays"]
    result = {
        "res": args.res, "spp": args.spp, "max_depth": DEPTH, "threads": threads,
        "usd_brdf_load_s": round(t_load, 2), "usd_brdf_render_s": round(t_ours, 2),
        "usd_brdf_samples_per_s": round(samples / t_ours),
        "path_vertices_per_s": round(vertices / t_ours), "shadow_rays_per_s": round(stats["shadow_rays"] / t_ours),
        "raw_embree_rays_per_s": round(raw),
        "vertex_share_of_raw_embree": round(vertices / t_ours / raw, 3),
        "rays_per_path": round((stats["rays"] + stats["shadow_rays"]) / max(stats["paths"], 1), 2),
        "profile_share": shares,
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
