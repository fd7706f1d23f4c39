"""``usd-brdf raw import|export|to-rgb|info`` and ``usd-brdf clean``."""

from __future__ import annotations

import argparse
import json

from ..color.names import LINEAR_REC709
from .codes import ExitCode
from .common import limit_option, report, samples_limit


def cmd_import(args: argparse.Namespace) -> int:
    from ..raw.files import import_csv_file

    report(import_csv_file(args.file, args.out, radians=args.radians, color_space=args.colorspace,
                           material=args.material, to_rgb=args.to_rgb, max_rows=args.max_rows,
                           max_bytes=args.max_bytes))
    return ExitCode.OK


def cmd_export(args: argparse.Namespace) -> int:
    from ..raw.files import export_csv_file

    report(export_csv_file(args.file, args.out, radians=args.radians, max_samples=args.max_samples))
    return ExitCode.OK


def cmd_to_rgb(args: argparse.Namespace) -> int:
    from ..raw.files import to_rgb_file

    report(to_rgb_file(args.file, args.out, args.colorspace, max_samples=args.max_samples))
    return ExitCode.OK


def cmd_info(args: argparse.Namespace) -> int:
    from ..raw import read_raw_npz
    from ..raw.summary import format_raw_summary, summarize_raw

    s = summarize_raw(read_raw_npz(args.file, max_samples=args.max_samples))
    print(json.dumps(s, indent=2) if args.json else format_raw_summary(str(args.file), s))
    return ExitCode.OK


def cmd_clean(args: argparse.Namespace) -> int:
    from ..edit.clean import clean_file

    report(clean_file(args.file, args.out, edits=args.edits, auto=not args.no_auto, author=args.author,
                      max_samples=args.max_samples))
    return ExitCode.OK


def add(sub) -> None:
    raw = sub.add_parser("raw", help="import, export and inspect raw measured samples")
    rsub = raw.add_subparsers(dest="raw_command", required=True, metavar="COMMAND")
    imp = rsub.add_parser("import", help="CSV (theta_i, phi_i, theta_o, phi_o, channels...) to RawSamples .npz")
    imp.add_argument("file")
    imp.add_argument("--out", required=True)
    imp.add_argument("--radians", action="store_true", help="angles in the CSV are radians (default degrees)")
    imp.add_argument("--colorspace", help="OCIO colour space of R, G, B columns (default Linear Rec.709 (sRGB))")
    imp.add_argument("--material", help="the material's name (provenance)")
    imp.add_argument("--to-rgb", metavar="COLORSPACE",
                     help="convert spectral columns to RGB in COLORSPACE (CIE 1931 2 deg, the space's white)")
    from ..raw.csv_io import MAX_CSV_BYTES, MAX_ROWS

    limit_option(imp, "rows", MAX_ROWS, "CSV files with more rows")
    limit_option(imp, "bytes", MAX_CSV_BYTES, "CSV files of more bytes")
    imp.set_defaults(func=cmd_import)
    exp = rsub.add_parser("export", help="RawSamples .npz to CSV (degrees unless --radians)")
    exp.add_argument("file")
    exp.add_argument("--out", required=True)
    exp.add_argument("--radians", action="store_true")
    samples_limit(exp)
    exp.set_defaults(func=cmd_export)
    rgb = rsub.add_parser("to-rgb", help="fold spectral samples (400nm, ... channels) to R, G, B (CIE 1931 2 deg, "
                                         "the colour space's white; sigma propagated)")
    rgb.add_argument("file")
    rgb.add_argument("--out", required=True)
    rgb.add_argument("--colorspace", default=LINEAR_REC709, help=f"target OCIO colour space (default {LINEAR_REC709})")
    samples_limit(rgb)
    rgb.set_defaults(func=cmd_to_rgb)
    info = rsub.add_parser("info", help="incident directions, planes, coverage holes, value ranges, flags")
    info.add_argument("file")
    info.add_argument("--json", action="store_true")
    samples_limit(info)
    info.set_defaults(func=cmd_info)

    clean = sub.add_parser("clean", help="flag outliers (automatic + manual edit list); never deletes samples")
    clean.add_argument("file", help="RawSamples .npz")
    clean.add_argument("--out", required=True, help="cleaned .npz; the edit list used is written beside it")
    clean.add_argument("--edits", help="an edit list JSON (e.g. saved from `usd-brdf view`)")
    clean.add_argument("--no-auto", action="store_true", help="apply only the edit list, no automatic detection")
    clean.add_argument("--author", help="author of the automatic operation (default: the login name)")
    samples_limit(clean)
    clean.set_defaults(func=cmd_clean)
