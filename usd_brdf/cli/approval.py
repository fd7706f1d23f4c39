"""``usd-brdf compare`` and ``usd-brdf approve``: verdicts against photographs."""

from __future__ import annotations

import argparse
from pathlib import Path

from .codes import FOR_VERDICT
from .common import count as positive_int


def cmd_compare(args: argparse.Namespace) -> int:
    from ..compare.compare import compare

    report = compare(args.cg, args.photo, args.out, cg_colorspace=args.cg_colorspace,
                     photo_colorspace=args.photo_colorspace, mask=args.mask, rois=args.roi or [],
                     exposure_match=args.exposure_match, display=args.display, view=args.view,
                     thresholds=args.thresholds, ocio=args.ocio, spatial=args.de2000 == "scielab")
    for line in report.region_lines():
        print(line)
    print(f"{report.verdict.upper()}: wrote {Path(args.out) / 'report.html'}")
    return FOR_VERDICT[report.verdict]


def cmd_approve(args: argparse.Namespace) -> int:
    from ..compare.approve import approve

    summary = approve(args.manifest, args.out, scheduler=args.scheduler, workers=args.workers, confine=args.confine)
    for row in summary["entries"]:
        why = row.get("error") or "; ".join(row.get("reasons", []))
        print(f"{row['name']}: {row['verdict']} ({row['status']})" + (f": {why}" if why else ""))
    print(f"{summary['verdict'].upper()}: wrote {Path(args.out) / 'index.html'}")
    return FOR_VERDICT[summary["verdict"]]


def add(sub) -> None:
    c = sub.add_parser("compare", help="compare a CG render with a photograph: metrics, verdict, report "
                                       "(exit 0 pass, 10 warn, 11 fail, 3 bad input)")
    c.add_argument("--cg", required=True, help="the render (linear EXR)")
    c.add_argument("--photo", required=True, help="the photograph (8/16-bit sRGB JPEG/PNG/TIFF, or linear EXR)")
    c.add_argument("--cg-colorspace", help="OCIO colour space of the render (default: its metadata, else "
                                           "linear Rec.709)")
    c.add_argument("--photo-colorspace", help="OCIO colour space of the photo (default: sRGB-encoded for "
                                              "8/16-bit files, else its metadata)")
    c.add_argument("--mask", help="PNG: pixels > 0.5 take part in every region")
    c.add_argument("--roi", action="append", metavar="NAME=x,y,w,h", help="a named region in pixels (repeatable)")
    c.add_argument("--exposure-match", default="none", metavar="REGION|none",
                   help="scale the render so its mean luminance in REGION (frame or a --roi) matches the photo's")
    c.add_argument("--display", help="OCIO display (default: the config's)")
    c.add_argument("--view", help="OCIO view (default: the display's)")
    c.add_argument("--de2000", choices=("scielab", "pixel"), default="scielab",
                   help="CIEDE2000 on S-CIELAB filtered images at 67 ppd (default: unresolvable pixel noise does "
                        "not count) or per pixel")
    c.add_argument("--thresholds", help="TOML thresholds (default: the built-in ones, docs/approvals.md)")
    c.add_argument("--ocio", help="OCIO config URI or path (default: $OCIO, else the pinned built-in)")
    c.add_argument("--out", required=True, help="the report folder (report.json, report.html, PNGs)")
    c.set_defaults(func=cmd_compare)

    a = sub.add_parser("approve", help="render and compare every entry of a manifest on Dask "
                                       "(exit 0 all pass, 10 a warning, 11 a failure, 3 bad input or an entry error)")
    a.add_argument("manifest", help="TOML manifest: [defaults] and [[entry]] tables (docs/approvals.md)")
    a.add_argument("--out", required=True, help="the folder for every entry's render and report, and index.html")
    a.add_argument("--confine", action="append", metavar="DIR",
                   help="entries may read only files under DIR (repeatable; default: the manifest's folder)")
    where = a.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="an existing Dask scheduler (default: a LocalCluster)")
    where.add_argument("--workers", type=positive_int, help="LocalCluster worker processes (default: all cores)")
    a.set_defaults(func=cmd_approve)
