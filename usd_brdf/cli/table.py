"""``usd-brdf table info|convert|eval``: inspect, convert and evaluate table files."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..errors import UsdBrdfError
from .codes import ExitCode
from .common import angle_pair, energy_option, report, values_limit


def cmd_info(args: argparse.Namespace) -> int:
    from ..table.formats import format_of, read_table
    from ..table.summary import format_summary, summarize

    summary = summarize(read_table(args.file, max_values=args.max_values), albedo=not args.no_albedo)
    if args.json:
        print(json.dumps({"file": str(args.file), "format": format_of(args.file), **summary}, indent=2))
    else:
        print(format_summary(f"{args.file} ({format_of(args.file)})", summary))
    return ExitCode.OK


def cmd_convert(args: argparse.Namespace) -> int:
    from ..table.files import convert_file

    report(convert_file(args.input, args.output, reciprocal=args.reciprocal, isotropize=args.isotropize,
                        energy=args.energy, max_values=args.max_values))
    return ExitCode.OK


def cmd_eval(args: argparse.Namespace) -> int:
    from ..frames import spherical_to_direction
    from ..table.formats import read_table

    if (args.points is None) == (args.wi is None or args.wo is None):
        raise UsdBrdfError("table eval: give --wi and --wo, or --points FILE")
    table = read_table(args.file, max_values=args.max_values)
    if args.points is not None:
        return _eval_points(table, args.points)
    wi, wo = spherical_to_direction(*args.wi), spherical_to_direction(*args.wo)
    f = table.eval(wi, wo)[0]
    line = "f = " + "  ".join(f"{c} {v:.6g}" for c, v in zip(table.channels, f)) + " 1/sr (no cosine)"
    if table.confidence is not None:
        line += f"  confidence {float(table.confidence_at(wi, wo)[0]):.3g}"
    print(line)
    return ExitCode.OK


def _eval_points(table, path: str) -> int:
    """CSV out: the pairs of ``path`` (theta_i, phi_i, theta_o, phi_o in degrees) and f per channel."""
    from ..frames import spherical_to_direction
    from ..table.points import read_pairs

    angles = read_pairs(path)
    rad = np.radians(angles)
    wi, wo = spherical_to_direction(rad[:, 0], rad[:, 1]), spherical_to_direction(rad[:, 2], rad[:, 3])
    f = table.eval(wi, wo)
    conf = table.confidence_at(wi, wo) if table.confidence is not None else None
    print(",".join(["theta_i", "phi_i", "theta_o", "phi_o", *table.channels] + (["confidence"] if conf is not None
                                                                                 else [])))
    for k in range(len(angles)):
        row = [f"{a:g}" for a in angles[k]] + [f"{v:.6g}" for v in f[k]]
        print(",".join(row + ([f"{float(conf[k]):.3g}"] if conf is not None else [])))
    return ExitCode.OK


def add(sub) -> None:
    table = sub.add_parser("table", help="inspect, convert and evaluate BRDF table files")
    tsub = table.add_subparsers(dest="table_command", required=True, metavar="COMMAND")

    info = tsub.add_parser("info", help="summarise a table file (.exr, .binary, .mbsdf)")
    info.add_argument("file")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.add_argument("--no-albedo", action="store_true", help="skip the directional-albedo integration")
    values_limit(info)
    info.set_defaults(func=cmd_info)

    conv = tsub.add_parser("convert", help="convert between .exr, .binary (MERL) and .mbsdf by extension")
    conv.add_argument("input")
    conv.add_argument("output")
    conv.add_argument("--reciprocal", action="store_true",
                      help="store (f(wi,wo) + f(wo,wi))/2 instead of the measured, non-reciprocal values")
    conv.add_argument("--isotropize", action="store_true",
                      help="write an anisotropic table's azimuthal average to an isotropic format (MERL, .mbsdf)")
    energy_option(conv)
    values_limit(conv)
    conv.set_defaults(func=cmd_convert)

    ev = tsub.add_parser("eval", help="evaluate f(wi, wo) at one pair of directions, or at every pair of a file")
    ev.add_argument("file")
    ev.add_argument("--wi", type=angle_pair, metavar="THETA,PHI",
                    help="incident direction (toward the light), degrees")
    ev.add_argument("--wo", type=angle_pair, metavar="THETA,PHI",
                    help="outgoing direction (toward the camera), degrees")
    ev.add_argument("--points", metavar="FILE",
                    help="pairs, one per line: theta_i,phi_i,theta_o,phi_o in degrees (a header line and # comments "
                         "allowed); prints CSV with f per channel (1/sr, no cosine)")
    values_limit(ev)
    ev.set_defaults(func=cmd_eval)
