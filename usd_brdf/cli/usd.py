"""``usd-brdf publish|bind|validate|env``: the USD material assets."""

from __future__ import annotations

import argparse
import json
import sys

from .codes import FOR_VERDICT, ExitCode


def cmd_publish(args: argparse.Namespace) -> int:
    from ..usd.publish import publish

    result = publish(args.table, args.name, args.out, version=args.version, usdz=args.usdz, force=args.force)
    for line in result.warnings(str(args.table)):
        print(line, file=sys.stderr)
    print(result.summary())
    return ExitCode.OK


def cmd_bind(args: argparse.Namespace) -> int:
    from ..usd.bind import bind_file

    print(bind_file(args.shot, args.material, args.prim, args.out, strength=args.strength,
                    purpose=args.purpose, tint=args.tint, scale=args.scale).summary())
    return ExitCode.OK


def cmd_validate(args: argparse.Namespace) -> int:
    from ..usd.validate import validate_file

    result = validate_file(args.file)
    for line in result.lines():
        print(line)
    print(result.summary(), file=sys.stderr)
    return FOR_VERDICT[result.verdict]


def cmd_env(args: argparse.Namespace) -> int:
    from ..usd import environment, shell_exports

    print(json.dumps(environment(), indent=2) if args.json else shell_exports())
    return ExitCode.OK


def _rgb(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected R,G,B (three numbers), found {text!r}")
    return values


def add(sub) -> None:
    from ..usd.bind import PURPOSES, STRENGTHS

    p = sub.add_parser("publish", help="publish a table as a versioned USD material asset")
    p.add_argument("table", help="the table file (.exr, .binary, .mbsdf)")
    p.add_argument("--name", required=True, help="the asset (and Material prim) name, a USD identifier")
    p.add_argument("--out", required=True, help="the folder the asset folder NAME/ is created in")
    p.add_argument("--version", type=int, help="version number (default: the next one)")
    p.add_argument("--usdz", action="store_true",
                   help="also package the asset (the root layer, every version, each table once) as NAME/NAME.usdz")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --version; publish input identical to the newest version anyway")
    p.set_defaults(func=cmd_publish)

    b = sub.add_parser("bind", help="bind a published material to shot prims in a new override layer")
    b.add_argument("--shot", required=True, help="the shot's root layer (never modified)")
    b.add_argument("--material", required=True, help="the material asset's root layer (from publish)")
    b.add_argument("--prim", required=True, action="append", help="a prim path to bind (repeatable)")
    b.add_argument("--out", required=True, help="the override layer to write (.usda)")
    b.add_argument("--strength", choices=STRENGTHS, default="weakerThanDescendants")
    b.add_argument("--purpose", choices=PURPOSES, default=None,
                   help="bind for this purpose only: full (final renders) or preview (default: all purposes)")
    b.add_argument("--tint", type=_rgb, metavar="R,G,B",
                   help="override the Material's tint (each >= 0): the measured shader, the OpenPBR graph and the "
                        "UsdPreviewSurface fallback (recomputed) all follow it")
    b.add_argument("--scale", type=float, help="override the Material's scale (>= 0), in every render context")
    b.set_defaults(func=cmd_bind)

    v = sub.add_parser("validate", help="UsdValidation plus the measured-material rules; exit 0 clean (notes: checks "
                                        "this USD build cannot make), 10 warnings, 11 errors, 3 unreadable")
    v.add_argument("file", help="a USD layer: a material asset, a shot, an override")
    v.set_defaults(func=cmd_validate)

    e = sub.add_parser("env", help="environment variables that let usdview and other USD tools see the "
                                   "usdBrdf schema and shader: eval \"$(usd-brdf env)\"")
    e.add_argument("--json", action="store_true", help="print the variables as JSON instead of export lines")
    e.set_defaults(func=cmd_env)
