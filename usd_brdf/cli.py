"""The ``usd-brdf`` command: one subcommand per pipeline stage.

Exit codes (the same for every subcommand):

==== =====================================================
0    success
2    usage error (bad or missing arguments)
3    bad input: a file or value that fails its contract
==== =====================================================

An expected error prints one line, ``usd-brdf: error: <message>``, with no
traceback; ``--debug`` shows the traceback. Angles on the command line are degrees.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Sequence

import numpy as np

from . import __version__
from .errors import UsdBrdfError

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_BAD_INPUT = 3


# --- table -------------------------------------------------------------------------


def _angle_pair(text: str) -> tuple[float, float]:
    """``THETA,PHI`` in degrees -> radians; theta must lie in [0, 90]."""
    try:
        theta, phi = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected THETA,PHI in degrees, got {text!r}") from None
    if not 0.0 <= theta <= 90.0:
        raise argparse.ArgumentTypeError(f"theta = {theta} deg outside [0, 90]")
    if not np.isfinite(phi):
        raise argparse.ArgumentTypeError(f"phi = {phi} deg is not finite")
    return np.radians(theta), np.radians(phi)


def cmd_table_info(args: argparse.Namespace) -> int:
    from .table.formats import format_of, read_table
    from .table.summary import format_summary, summarize

    table = read_table(args.file)
    summary = summarize(table, albedo=not args.no_albedo)
    if args.json:
        print(json.dumps({"file": str(args.file), "format": format_of(args.file), **summary}, indent=2))
    else:
        print(format_summary(f"{args.file} ({format_of(args.file)})", summary))
    return EXIT_OK


def cmd_table_convert(args: argparse.Namespace) -> int:
    from .table.formats import format_of, read_table, write_table

    format_of(args.output)  # fail on an unknown extension before reading anything
    table = read_table(args.input)
    if args.reciprocal:
        table = table.reciprocal()
        before = table.provenance.get("reciprocal", {}).get("error_before", 0.0)
        print(f"reciprocal part taken: reciprocity error {before:.4g} -> {table.reciprocity_error():.2g}")
    write_table(table, args.output)
    print(f"wrote {args.output} ({format_of(args.output)}, {table.parameterization})")
    return EXIT_OK


def cmd_table_eval(args: argparse.Namespace) -> int:
    from .frames import spherical_to_direction
    from .table.formats import read_table

    table = read_table(args.file)
    wi = spherical_to_direction(*args.wi)
    wo = spherical_to_direction(*args.wo)
    f = table.eval(wi, wo)[0]
    values = "  ".join(f"{c} {v:.6g}" for c, v in zip(table.channels, f))
    line = f"f = {values} 1/sr (no cosine)"
    if table.confidence is not None:
        line += f"  confidence {float(table.confidence_at(wi, wo)[0]):.3g}"
    print(line)
    return EXIT_OK


def _add_table(sub) -> None:
    table = sub.add_parser("table", help="inspect, convert and evaluate BRDF table files")
    tsub = table.add_subparsers(dest="table_command", required=True, metavar="COMMAND")

    info = tsub.add_parser("info", help="summarise a table file (.exr, .binary, .mbsdf)")
    info.add_argument("file")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.add_argument("--no-albedo", action="store_true", help="skip the directional-albedo integration")
    info.set_defaults(func=cmd_table_info)

    conv = tsub.add_parser("convert", help="convert between .exr, .binary (MERL) and .mbsdf by extension")
    conv.add_argument("input")
    conv.add_argument("output")
    conv.add_argument("--reciprocal", action="store_true",
                      help="store (f(wi,wo) + f(wo,wi))/2 instead of the measured, non-reciprocal values")
    conv.set_defaults(func=cmd_table_convert)

    ev = tsub.add_parser("eval", help="evaluate f(wi, wo) at one pair of directions")
    ev.add_argument("file")
    ev.add_argument("--wi", type=_angle_pair, required=True, metavar="THETA,PHI",
                    help="incident direction (toward the light), degrees")
    ev.add_argument("--wo", type=_angle_pair, required=True, metavar="THETA,PHI",
                    help="outgoing direction (toward the camera), degrees")
    ev.set_defaults(func=cmd_table_eval)


# --- main --------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usd-brdf",
        description="Measured BRDFs: from reflectometer data to colour-managed USD material assets.",
    )
    parser.add_argument("--version", action="version", version=f"usd-brdf {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_table(sub)
    return parser


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    print(f"usd-brdf: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("default")  # a user sees every data warning, once
        warnings.showwarning = _one_line_warnings
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    try:
        return args.func(args)
    except BrokenPipeError:  # output piped into `head` and closed: not an error
        sys.stdout = None
        return EXIT_OK
    except (UsdBrdfError, OSError) as e:
        if args.debug:
            raise
        print(f"usd-brdf: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
