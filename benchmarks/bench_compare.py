"""Benchmark: one full approval comparison of two 2048 x 1080 EXRs.

The "photo" is a real probe (courtyard.exr) tiled to 2048 x 1080; the "render" is it
5% brighter with noise. ``usd_brdf.compare.compare`` runs end to end: both reads,
OCIO conversion and display view (two threads), FLIP, CIEDE2000,
luminance, a region, the verdict, and the report folder (JSON, 4 PNGs, HTML with the
images embedded). The alternative a user would pick is running flip-evaluator and
colour-science by hand: their single-threaded time on the same pair is measured too.
Target: the whole comparison in <= 10 s on this machine. One JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
PROBE = REPO / "assets" / "hdri" / "courtyard.exr"     # the shipped CC0 probe
W, H = 2048, 1080


def _write(path: Path, pixels: np.ndarray) -> None:
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.FLOAT)
    spec.attribute("compression", "zip")
    spec.attribute("usdBrdf:colorSpace", "Linear Rec.709 (sRGB)")
    buf = oiio.ImageBuf(spec)
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, np.float32))
    buf.write(str(path))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", nargs=2, type=int, default=(W, H), metavar=("W", "H"),
                    help=f"the frame (default {W} {H}; the target applies to the default only)")
    w, h = ap.parse_args().size
    from usd_brdf.compare.compare import compare
    from usd_brdf.render.scene import read_latlong

    probe = read_latlong(str(PROBE))
    reps = (-(-h // probe.shape[0]), -(-w // probe.shape[1]), 1)
    tiled = np.tile(probe, reps)[:h, :w] * 0.5
    rng = np.random.default_rng(0)
    render = np.maximum(tiled * 1.05 + 0.01 * rng.standard_normal(tiled.shape), 0.0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _write(tmp / "photo.exr", tiled)
        _write(tmp / "cg.exr", render)
        start = time.perf_counter()
        report = compare(tmp / "cg.exr", tmp / "photo.exr", tmp / "report", rois=[f"centre={w // 4},{h // 4},{w // 2},{h // 2}"])
        total = time.perf_counter() - start
        size = sum(p.stat().st_size for p in (tmp / "report").iterdir())
        # The by-hand alternative: the two libraries, single pass, on the same display images.
        import colour
        import flip_evaluator

        from usd_brdf.color.ocio import display_to_xyz, display_view

        a = display_view(tiled, "Linear Rec.709 (sRGB)")
        b = display_view(render, "Linear Rec.709 (sRGB)")
        start = time.perf_counter()
        flip_evaluator.evaluate(a, b, "LDR", inputsRGB=True, applyMagma=False)
        lab = [colour.XYZ_to_Lab(display_to_xyz(x, "sRGB - Display")) for x in (a, b)]
        colour.difference.delta_E_CIE2000(*lab)
        by_hand = time.perf_counter() - start
    target = 10.0 if (w, h) == (W, H) else None
    print(json.dumps({"width": w, "height": h, "compare_s": round(total, 2), "target_s": target,
                      "within_target": None if target is None else total <= target, "timings_s": report.timings_s,
                      "libraries_by_hand_metrics_only_s": round(by_hand, 2),
                      "ratio_by_hand_to_ours": round(by_hand / total, 2), "report_bytes": size,
                      "verdict": report.verdict,
                      "flip_mean": round(report.frame.metrics.flip_mean, 4)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
