"""One CG-versus-photo comparison, from two files to a report folder and a verdict.

Both images are read into the working space (:mod:`.images`); a size mismatch is an
error naming both sizes. Optionally the render's exposure is matched to the photo's
in one region (a photograph's absolute exposure is rarely known). Both go through
the same OCIO display/view; FLIP and CIEDE2000 are computed on what the display
shows, the luminance error on the scene-linear values (:mod:`.metrics`). Each region
is judged against the thresholds (:mod:`.thresholds`). The report folder
(``report.json``, ``report.html``, PNGs) is built beside its final place and renamed
into it, so a reader sees the old report or the new one. ``--out`` must be a new or
empty folder, or an earlier report (:func:`usd_brdf.outputs.replaceable_dir`): it never
replaces a file, a symlink, a folder of someone else's, or one holding an input.
"""

from __future__ import annotations

import datetime
import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..atomic import replace_dir, staging_dir
from ..outputs import replaceable_dir
from . import CompareError
from .images import load_image
from .metrics import delta_e_2000_map, flip_map, relative_luminance_error, stats
from .regions import build_regions, load_mask
from .approval_report import ApprovalReport, Exposure, Metrics, RegionResult
from .report import magma, outline, write_html, write_json, write_png
from .thresholds import judge, limits_for, load_thresholds
from .verdicts import worst
#: What a report folder holds (an older one, without the marker, is recognised by it).
REPORT_FILES = frozenset({"report.json", "report.html", "cg.png", "photo.png", "flip.png", "side_by_side.png"})


def compare(cg: str | os.PathLike, photo: str | os.PathLike, out_dir: str | os.PathLike, *,
            cg_colorspace: str | None = None, photo_colorspace: str | None = None, mask: str | None = None,
            rois: list[str] | None = None, exposure_match: str = "none", display: str | None = None,
            view: str | None = None, thresholds: str | None = None, ocio: str | None = None,
            title: str | None = None, spatial: bool = True) -> ApprovalReport:
    """Compare, write the report folder ``out_dir``, return the report."""
    from .. import __version__
    from ..color.ocio import config_uri, display_to_xyz, display_view, luminance

    replaceable_dir(out_dir, [cg, photo, mask, thresholds, ocio], legacy=REPORT_FILES)
    clock = _Clock()
    limits = load_thresholds(thresholds)
    cg_img = load_image(cg, "CG render", cg_colorspace, ocio)
    photo_img = load_image(photo, "photograph", photo_colorspace, ocio, working=cg_img.working_space)
    if cg_img.size != photo_img.size:
        raise CompareError(f"sizes differ: {cg} is {cg_img.size[0]}x{cg_img.size[1]}, {photo} is "
                           f"{photo_img.size[0]}x{photo_img.size[1]}")
    width, height = cg_img.size
    clock.lap("read")
    mask_pixels = load_mask(mask, width, height) if mask else None
    regions = build_regions(width, height, rois or [], mask_pixels)
    working = cg_img.working_space
    cg_lin, photo_lin = cg_img.pixels, photo_img.pixels
    y_cg, y_photo = luminance(cg_lin, working, ocio), luminance(photo_lin, working, ocio)

    exposure = {"region": exposure_match, "scale": 1.0, "stops": 0.0}
    if exposure_match != "none":
        region = next((r for r in regions if r.name == exposure_match), None)
        if region is None:
            raise CompareError(f"--exposure-match: no region {exposure_match!r} (regions: "
                               f"{', '.join(r.name for r in regions)}, or none)")
        scale = float(y_photo[region.mask].mean() / max(y_cg[region.mask].mean(), 1e-30))
        cg_lin, y_cg = cg_lin * np.float32(scale), y_cg * scale
        exposure.update(scale=scale, stops=float(np.log2(scale)))

    from concurrent.futures import ThreadPoolExecutor

    from ..color.ocio import ColorError, check_display_view

    try:
        display, view = check_display_view(display, view, ocio)
        with ThreadPoolExecutor(2) as threads:          # OCIO's CPU processors release the GIL
            cg_disp, photo_disp = threads.map(lambda im: display_view(im, working, display, view, ocio),
                                              (cg_lin, photo_lin))
            photo_xyz, cg_xyz = threads.map(lambda im: display_to_xyz(im, display, ocio), (photo_disp, cg_disp))
    except ColorError as exc:               # an OCIO display or view this config lacks
        raise CompareError(str(exc)) from None
    clock.lap("display")
    f_map = flip_map(photo_disp, cg_disp)
    clock.lap("flip")
    de_map = delta_e_2000_map(photo_xyz, cg_xyz, spatial, mask=mask_pixels)   # the filter stays inside the mask
    clock.lap("de2000")

    region_reports = {}
    for region in regions:
        flip_s, de_s = stats(f_map, region.mask), stats(de_map, region.mask)
        lum = relative_luminance_error(y_cg, y_photo, region.mask)
        metrics = Metrics(flip_s["mean"], flip_s["p95"], de_s["mean"], de_s["p95"], lum)
        region_verdict, reasons = judge({**metrics.__dict__, "luminance": abs(lum)}, limits_for(limits, region.name))
        region_reports[region.name] = RegionResult(region.pixels, region.rect, region_verdict, tuple(reasons),
                                                   metrics, flip_s, de_s)

    report = ApprovalReport(
        title=title or f"{Path(cg).name} vs {Path(photo).name}",
        verdict=worst(r.verdict for r in region_reports.values()),
        inputs={side: {"path": str(img.path), "sha256": img.sha256, "colorspace": img.source_space,
                       "width": width, "height": height, "format": img.bit_depth}
                for side, img in (("cg", cg_img), ("photo", photo_img))},
        working_space=working, ocio_config=config_uri(ocio), display=display, view=view,
        exposure_match=Exposure(**exposure), mask=str(mask) if mask else None,
        regions=region_reports, thresholds=limits,
        metric_notes={"flip": "flip-evaluator LDR, 67 ppd, on display-referred images; reference = photo",
                      "de2000": "colour-science CIEDE2000 on display-referred CIE L*a*b* (D65)"
                                + (", S-CIELAB filtered at 67 ppd (within the mask)" if spatial else ", per pixel"),
                      "luminance": "(mean Y_cg - mean Y_photo) / mean Y_photo, scene-linear"},
        usd_brdf_version=__version__,
        timings_s=clock.laps,
        created=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    )
    report = _write_folder(Path(out_dir), report, cg_disp, photo_disp, f_map, regions)
    clock.lap("report")
    return report


class _Clock:
    def __init__(self):
        import time

        self._time = time.perf_counter
        self._last = self._time()
        self.laps: dict[str, float] = {}

    def lap(self, name: str) -> None:
        now = self._time()
        self.laps[name] = round(now - self._last, 3)
        self._last = now


def _write_folder(out: Path, report: ApprovalReport, cg_disp, photo_disp, f_map, regions) -> ApprovalReport:
    staging = staging_dir(out)
    try:
        images = {"cg": staging / "cg.png", "photo": staging / "photo.png", "flip": staging / "flip.png",
                  "side_by_side": staging / "side_by_side.png"}
        write_png(images["cg"], cg_disp)
        write_png(images["photo"], photo_disp)
        heat = magma(f_map)
        for region in regions:                     # the judged region (frame, within the mask) and every ROI
            if region.rect is not None or not region.mask.all():
                heat = outline(heat, region.mask)
        write_png(images["flip"], heat)
        gap = np.full((cg_disp.shape[0], 8, 3), 0.1, np.float32)
        write_png(images["side_by_side"], np.concatenate([cg_disp, gap, photo_disp], axis=1))
        report = replace(report, images={k: v.name for k, v in images.items()})
        write_json(staging / "report.json", report.to_json())
        write_html(staging / "report.html", report, images)
        replace_dir(staging, out)
        return report
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
