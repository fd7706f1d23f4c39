"""Benchmark: per-sample variance of the path tracer's samplers, against Mitsuba 3.

Variance, not time: ``N`` renders with independent seeds at a low spp give every pixel's
variance of the pixel estimate; times spp it is the per-sample variance (for a
low-discrepancy sampler, the variance per sample *at that spp*: it falls faster than
1/spp). Figures are means over pixels of the RGB mean, on the pixels that see geometry
(the sky seen directly only varies with the pixel jitter).

* the bench scene (:mod:`usd_brdf.render.crossval`, as ``bench_render.py``): ours with
  each sampler and Mitsuba 3 (``independent`` sampler) at the same spp and depth;
  ratios ours / Mitsuba, and the relative difference of the means (bias check);
* ``--demo DIR`` (a demo output folder: ``shot/``, ``set/``, ``renders/``): the silk
  shot; per-sample variance inside the cloth mask for each sampler (with its CPU seconds
  per render and variance x CPU time against the first config), and FLIP between
  two independent-seed renders at ``--demo-spp`` (the noise part of the demo's FLIP)
  and against the demo's plate (the demo's measured FLIP), through the demo's compare.

``--regions`` (bench scene) also says where the variance is: the share of the summed
per-sample variance over the geometry pixels that falls on the gold sphere and on the
ground (by the material the pixel centre's ray hits), for each config and Mitsuba, and
each config's CPU seconds per render (``time.process_time``, all threads) with its
variance x CPU time relative to the first config: the time-to-equal-error figure of merit
(lower is better), independent of the machine's load.

One JSON line. Run: ``python benchmarks/bench_variance.py [--res 64] [--spp 16] [--seeds 8]
[--demo /path/to/demo --demo-spp 512]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from usd_brdf.render import crossval
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer

REPO = Path(__file__).resolve().parents[1]
PROBE = REPO / "tests" / "data" / "hdri" / "city.exr"     # CC0, tests/data/README.md
DEPTH = 6
WORKING = "Linear Rec.709 (sRGB)"


CONFIGS = ("independent:0", "zsobol:0", "independent:2", "zsobol:2")   # sampler:dome_candidates; the first is
                                                                          # the previous renderer


def _settings(config: str, res: int, spp: int, seed: int, depth: int) -> RenderSettings:
    sampler, candidates = config.split(":")
    return RenderSettings(res, res, spp, int(seed), depth, os.cpu_count() or 1, sampler=sampler,
                          dome_candidates=int(candidates))


def ours(tracer: Tracer, res: int, spp: int, seeds, config: str, depth: int = DEPTH) -> np.ndarray:
    """``(N, H, W, 3)`` float64 renders, one per seed, with ``config`` (sampler:dome_candidates)."""
    return np.stack([render_scene(tracer, _settings(config, res, spp, s, depth)) for s in seeds]).astype(np.float64)


def mitsuba(probe: Path, res: int, spp: int, seeds, depth: int = DEPTH, variant: str = "scalar_rgb"):
    """``(N, H, W, 3)`` Mitsuba 3 renders of the same scene (None without mitsuba)."""
    try:
        import mitsuba as mi
    except ImportError:
        return None
    mi.set_variant(variant)
    scene = crossval.mitsuba_scene(probe, res, res, spp, depth)
    return np.stack([np.array(mi.render(scene, spp=spp, seed=int(s)), dtype=np.float64)[..., :3] for s in seeds])


def per_sample_variance(stack: np.ndarray, spp: int) -> np.ndarray:
    """``(H, W)``: the variance over the seeds of each pixel (RGB mean), times spp."""
    return stack.var(axis=0, ddof=1).mean(axis=-1) * spp


def material_map(tracer: Tracer, res: int) -> np.ndarray:
    """``(H, W)`` the material index the ray through each pixel centre hits (-1: sky)."""
    pix = np.arange(res * res)
    o, d, _ = tracer.scene.camera.rays(pix % res + 0.5, pix // res + 0.5, res, res)
    _, prim, _, _ = tracer._intersect(o, d)
    mats = np.where(prim >= 0, tracer.scene.material_ids[np.maximum(prim, 0)], -1)
    return mats.reshape(res, res)


def region_shares(var: np.ndarray, regions: dict) -> dict:
    """Share of the summed variance ``var`` over all ``regions`` (boolean masks) in each of them."""
    total = sum(float(var[m].sum()) for m in regions.values())
    return {name: round(float(var[m].sum()) / max(total, 1e-300), 3) for name, m in regions.items()}


def geometry_mask(tracer: Tracer, res: int) -> np.ndarray:
    """``(H, W)`` True where the ray through the pixel centre hits geometry."""
    pix = np.arange(res * res)
    o, d, _ = tracer.scene.camera.rays(pix % res + 0.5, pix // res + 0.5, res, res)
    _, prim, _, _ = tracer._intersect(o, d)
    return (prim >= 0).reshape(res, res)


def _summary(var: np.ndarray, mask: np.ndarray) -> dict:
    return {"mean": float(var[mask].mean()), "median": float(np.median(var[mask]))}


def bench_scene(res: int, spp: int, n_seeds: int, variant: str, configs=CONFIGS, regions: bool = False) -> dict:
    seeds = range(1, n_seeds + 1)
    with tempfile.TemporaryDirectory() as tmp:
        plain = crossval.plain_probe(PROBE, Path(tmp) / "city.exr")
        tracer = Tracer(load_scene(crossval.write_usd(Path(tmp) / "xval.usda", plain), overrides=crossval.models(),
                                   working_space=WORKING))
        mask = geometry_mask(tracer, res)
        mats = material_map(tracer, res)
        ours(tracer, 16, 1, [0], configs[0])                      # compile (or load) the kernels before timing
        stacks, cpu = {}, {}
        for c in configs:
            start = time.process_time()
            stacks[c] = ours(tracer, res, spp, seeds, c)
            cpu[c] = (time.process_time() - start) / n_seeds
        theirs = mitsuba(plain, res, spp, seeds, variant=variant)
    out: dict = {"scene": "bench (crossval)", "res": res, "spp": spp, "seeds": n_seeds, "max_depth": DEPTH,
                 "geometry_pixels": int(mask.sum())}
    var = {s: per_sample_variance(v, spp) for s, v in stacks.items()}
    if theirs is not None:
        var[f"mitsuba_{variant}"] = per_sample_variance(theirs, spp)
    ref = next(reversed(var))
    for name, v in var.items():
        out[f"{name}_per_sample_variance"] = _summary(v, mask)
        out[f"{name}_variance_ratio_to_{ref}"] = round(float(v[mask].mean() / var[ref][mask].mean()), 3)
    if theirs is not None:
        m_theirs = theirs.mean(axis=0)
        for s, stack in stacks.items():
            rel = abs(stack.mean() - m_theirs.mean()) / m_theirs.mean()
            out[f"{s}_mean_rel_diff_to_mitsuba"] = round(float(rel), 4)
    if regions:
        sphere = [i for i, m in enumerate(tracer.scene.materials) if m.path == crossval.SPHERE_MATERIAL]
        masks = {"sphere": np.isin(mats, sphere) & mask, "ground": ~np.isin(mats, sphere) & mask}
        out["region_pixels"] = {k: int(m.sum()) for k, m in masks.items()}
        out["region_variance_share"] = {name: region_shares(v, masks) for name, v in var.items()}
        out["region_per_sample_variance"] = {name: {k: round(float(v[m].mean()), 6) for k, m in masks.items()}
                                             for name, v in var.items()}
        out["cpu_s_per_render"] = {c: round(t, 3) for c, t in cpu.items()}
        merit = {c: float(var[c][mask].mean()) * cpu[c] for c in configs}
        out[f"variance_x_cpu_relative_to_{configs[0]}"] = {c: round(merit[c] / merit[configs[0]], 3) for c in configs}
    base = configs[0]
    for c in configs[1:]:
        out[f"{c}_over_{base}_per_pixel_ratio_median"] = round(float(
            np.median(var[c][mask] / np.maximum(var[base][mask], 1e-30))), 3)
    return out


def _write_exr(path: Path, image: np.ndarray) -> Path:
    import OpenImageIO as oiio

    from usd_brdf.imageio import write_image

    write_image(path, np.ascontiguousarray(image, np.float32), oiio.FLOAT)
    return path


def demo_shot(demo: Path, res: int, spp: int, n_seeds: int, flip_spp: int, configs=CONFIGS) -> dict:
    """The silk shot of a demo folder: variance in the cloth mask, noise FLIP and measured FLIP."""
    from usd_brdf.compare.compare import compare
    from usd_brdf.demo.photography import PLATE_COLORSPACE
    from usd_brdf.imageio import read_rgb

    scene = demo / "shot" / "shot_silk_set_probe.usda"
    plate, mask_png = demo / "renders" / "plate.png", demo / "renders" / "cloth_mask.png"
    loaded = load_scene(scene)
    tracer = Tracer(loaded)
    mask_img, _ = read_rgb(mask_png, "mask", ValueError)
    full = mask_img[..., 0] > 0.5
    frame = full.shape[0]
    out: dict = {"scene": str(scene), "working_space": loaded.working_space, "variance_res": res, "variance_spp": spp,
                 "seeds": n_seeds, "flip_res": frame, "flip_spp": flip_spp}
    small = full[::frame // res, ::frame // res] if frame % res == 0 and frame >= res else np.ones((res, res), bool)
    var = {}
    ours(tracer, 16, 1, [0], configs[0], depth=8)                  # compile (or load) the kernels before timing
    for s in configs:
        start = time.process_time()
        stack = ours(tracer, res, spp, range(1, n_seeds + 1), s, depth=8)
        out[f"{s}_cpu_s_per_render"] = round((time.process_time() - start) / n_seeds, 3)
        var[s] = per_sample_variance(stack, spp)
        out[f"{s}_cloth_per_sample_variance"] = _summary(var[s], small)
        out[f"{s}_cloth_relative_sd"] = round(float(np.sqrt(var[s][small] / np.maximum(
            stack.mean(axis=0).mean(axis=-1)[small] ** 2, 1e-30)).mean()), 3)
    for c in configs[1:]:
        out[f"cloth_variance_ratio_{c}_to_{configs[0]}"] = round(
            float(var[c][small].mean() / var[configs[0]][small].mean()), 3)
        out[f"cloth_variance_x_cpu_ratio_{c}_to_{configs[0]}"] = round(
            float(var[c][small].mean() * out[f"{c}_cpu_s_per_render"] /
                  (var[configs[0]][small].mean() * out[f"{configs[0]}_cpu_s_per_render"])), 3)
    if flip_spp:
        with tempfile.TemporaryDirectory() as tmp:
            space = loaded.working_space
            for s in configs:
                tag = s.replace(":", "_")
                exrs = []
                for seed in (1, 101):
                    image = render_scene(tracer, _settings(s, frame, flip_spp, seed, 8))
                    exrs.append(_write_exr(Path(tmp) / f"{tag}_{seed}.exr", image))
                noise = compare(exrs[0], exrs[1], Path(tmp) / f"noise_{tag}", cg_colorspace=space,
                                photo_colorspace=space, mask=str(mask_png), exposure_match="frame")
                measured = compare(exrs[0], plate, Path(tmp) / f"measured_{tag}", cg_colorspace=space,
                                   photo_colorspace=PLATE_COLORSPACE, mask=str(mask_png), exposure_match="frame")
                out[f"{s}_noise_flip_mean"] = round(noise.frame.metrics.flip_mean, 4)
                out[f"{s}_measured_flip_mean"] = round(measured.frame.metrics.flip_mean, 4)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--res", type=int, default=64)
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--seeds", type=int, default=8, help="independent renders per sampler (>= 2)")
    parser.add_argument("--variant", default="scalar_rgb", help="Mitsuba 3 variant (its sampler is independent)")
    parser.add_argument("--demo", type=Path, help="a demo output folder: measure its silk shot instead")
    parser.add_argument("--demo-spp", type=int, default=0, help="spp of the two FLIP renders (0: skip FLIP)")
    parser.add_argument("--configs", default=",".join(CONFIGS),
                        help="comma-separated sampler:dome_candidates; the first is the baseline of the ratios")
    parser.add_argument("--regions", action="store_true",
                        help="bench scene: variance shares of sphere and ground, CPU time per config")
    args = parser.parse_args(argv)
    if args.seeds < 2:
        parser.error("--seeds: at least 2")
    if args.demo:
        result = demo_shot(args.demo, args.res, args.spp, args.seeds, args.demo_spp, tuple(args.configs.split(",")))
    else:
        result = bench_scene(args.res, args.spp, args.seeds, args.variant, tuple(args.configs.split(",")),
                             args.regions)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
