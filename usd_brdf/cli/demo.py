"""``usd-brdf demo``: the whole pipeline end to end on the shipped defaults."""

from __future__ import annotations

import argparse

from .codes import ExitCode


def cmd_demo(args: argparse.Namespace) -> int:
    from ..demo import run_demo

    result = run_demo(args.out_dir, quick=args.quick, assets=args.assets)
    for line in result.lines():
        print(line)
    return ExitCode.OK if result.holds else ExitCode.FAIL


def add(sub) -> None:
    d = sub.add_parser("demo", help="the whole pipeline end to end on the shipped defaults: measure, clean, "
                                    "resample, publish, bind, light, render, approve (exit 0 when the measured "
                                    "material passes and beats its fallback 2x, 11 when not, 3 bad input)")
    d.add_argument("out_dir", metavar="OUT_DIR", help="the result folder (replaced whole); open its index.html")
    d.add_argument("--quick", action="store_true", help="a smaller scan and frame (about 5 minutes on 2 cores)")
    d.add_argument("--assets", help="the shipped assets folder (default: ./assets, else the source tree's)")
    d.set_defaults(func=cmd_demo)
