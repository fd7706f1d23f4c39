"""``usd-brdf probe merge|unwrap`` and ``usd-brdf plate calibrate``: the set's light and plates."""

from __future__ import annotations

import argparse

from ..color.names import LINEAR_REC709
from .codes import ExitCode
from .common import floats, pixels_limit, report


def cmd_merge(args: argparse.Namespace) -> int:
    from ..lighting.files import merge_bracket_file

    report(merge_bracket_file(args.bracket, args.out, times=args.times, color_space=args.colorspace,
                              figures=args.figures, max_pixels=args.max_pixels))
    return ExitCode.OK


def _view(path, center, radius, view_dir):
    from ..lighting.files import BallView

    return BallView(path, floats(center, 2, "--center") if center else None, radius,
                    floats(view_dir, 3, "--view-dir"))


def cmd_unwrap(args: argparse.Namespace) -> int:
    from ..lighting.files import unwrap_probe_file

    views = [_view(args.ball, args.center, args.radius, args.view_dir)]
    if args.second:
        views.append(_view(args.second, args.second_center, args.second_radius, args.second_view_dir))
    report(unwrap_probe_file(views, args.out, width=args.width, reflectance=args.reflectance,
                             color_space=args.colorspace, mask_out=args.mask_out, figure=args.figure,
                             max_pixels=args.max_pixels))
    return ExitCode.OK


def cmd_calibrate(args: argparse.Namespace) -> int:
    from ..compare.plate_file import calibrate_plate_file

    report(calibrate_plate_file(args.plate, args.out, grey=floats(args.grey, 4, "--grey") if args.grey else None,
                                chart=floats(args.chart, 4, "--chart") if args.chart else None,
                                chart_name=args.chart_name, plate_colorspace=args.plate_colorspace, ocio=args.ocio,
                                max_pixels=args.max_pixels))
    return ExitCode.OK


def add(sub) -> None:
    from ..lighting.plate import CHART

    p = sub.add_parser("probe", help="HDR light probes from bracketed mirror-ball photographs")
    ps = p.add_subparsers(dest="probe_cmd", required=True)
    m = ps.add_parser("merge", help="merge a bracket (8/16-bit sRGB-encoded or linear EXR) into a linear HDR")
    m.add_argument("bracket", nargs="+", help="the exposures")
    m.add_argument("--times", help="exposure times: 'file seconds' or 'seconds' per line (default: EXIF)")
    m.add_argument("--out", required=True, help="the HDR EXR")
    m.add_argument("--colorspace", default=LINEAR_REC709, help="OCIO colour space of the result's primaries")
    m.add_argument("--figures", help="also write response.png and exposures.png into this folder")
    pixels_limit(m)
    m.set_defaults(func=cmd_merge)
    u = ps.add_parser("unwrap", help="unwrap a mirror-ball HDR into a UsdLux lat-long probe")
    u.add_argument("ball", help="the mirror-ball HDR image (linear)")
    u.add_argument("--out", required=True, help="the lat-long EXR (DomeLight orientation)")
    u.add_argument("--center", help="X,Y of the ball's centre in pixels (default: detected)")
    u.add_argument("--radius", type=float, help="the ball's radius in pixels (default: detected)")
    u.add_argument("--view-dir", default="0,0,-1", help="world direction the camera looked along (default 0,0,-1)")
    u.add_argument("--second", help="a second ball image, shot from another direction, to fill the blind spot")
    u.add_argument("--second-center")
    u.add_argument("--second-radius", type=float)
    u.add_argument("--second-view-dir", default="1,0,0")
    u.add_argument("--width", type=int, default=1024, help="lat-long width (height is half)")
    u.add_argument("--reflectance", type=float, default=1.0, help="the ball's reflectance (chrome: ~0.6-0.8)")
    u.add_argument("--colorspace", default=LINEAR_REC709, help="OCIO colour space of the probe")
    u.add_argument("--mask-out", help="also write the mask of directions seen (PNG, white = seen)")
    u.add_argument("--figure", help="also write a PNG of the probe with the filled directions outlined")
    pixels_limit(u)
    u.set_defaults(func=cmd_unwrap)

    p = sub.add_parser("plate", help="bring a photograph (plate) to scene-linear colour")
    ps = p.add_subparsers(dest="plate_cmd", required=True)
    c = ps.add_parser("calibrate", help="exposure and white balance from a grey card, or a 3x3 matrix from a "
                                        "ColorChecker, into the working space")
    c.add_argument("plate", help="the photograph (8/16-bit sRGB-encoded, or linear EXR)")
    which = c.add_mutually_exclusive_group(required=True)
    which.add_argument("--grey", metavar="X,Y,W,H", help="the grey card's rectangle (pixels)")
    which.add_argument("--chart", metavar="X,Y,W,H", help="the ColorChecker's 4x6 patch area, dark skin top left")
    c.add_argument("--chart-name", default=CHART, help=f"colour-science reference chart (default {CHART!r})")
    c.add_argument("--plate-colorspace", help="OCIO colour space of the plate (default: sRGB-encoded for "
                                              "8/16-bit files, else its metadata)")
    c.add_argument("--ocio", help="OCIO config URI or path")
    c.add_argument("--out", required=True, help="the calibrated plate (linear EXR, working space)")
    pixels_limit(c)
    c.set_defaults(func=cmd_calibrate)
