"""``usd-brdf plot|view``: figures and interactive views of raw samples and tables."""

from __future__ import annotations

import argparse
from pathlib import Path

from .codes import ExitCode
from .common import angle_pair, samples_limit, values_limit


def load_source(path: str, args: argparse.Namespace):
    """RawSamples for .npz, a BrdfTable for table formats (within the command's limits)."""
    if str(path).lower().endswith(".npz"):
        from ..raw import read_raw_npz

        return read_raw_npz(path, max_samples=args.max_samples)
    from ..table.formats import read_table

    return read_table(path, max_values=args.max_values)


def cmd_plot(args: argparse.Namespace) -> int:
    from ..viz.plots import plot

    table = load_source(args.table, args) if args.table else None
    plot(args.kind, load_source(args.file, args), args.out, incident=args.incident, log=not args.linear,
         channel=args.channel, table=table)
    print(f"wrote {args.out}")
    return ExitCode.OK


def cmd_view(args: argparse.Namespace) -> int:
    from ..viz.view import write_view

    write_view(load_source(args.file, args), args.out, name=Path(args.file).stem)
    print(f"wrote {args.out}")
    return ExitCode.OK


def add(sub) -> None:
    from ..viz import PLOT_KINDS

    p = sub.add_parser("plot", help="PNG figures of raw samples or tables")
    p.add_argument("file", help="raw samples (.npz) or a table (.exr, .binary, .mbsdf)")
    p.add_argument("--kind", required=True, choices=PLOT_KINDS)
    p.add_argument("--incident", type=angle_pair, default=(0.0, 0.0), metavar="THETA,PHI",
                   help="incident direction, degrees (default 0,0); raw data uses the nearest measured one "
                        "within 3 deg (else an error lists the measured ones)")
    p.add_argument("--out", required=True, metavar="FIG.png")
    p.add_argument("--table", help="a table to draw under raw samples (--kind compare/runs)")
    p.add_argument("--channel", help="one channel (default: the mean of all)")
    p.add_argument("--linear", action="store_true", help="linear value axis (default: log)")
    samples_limit(p)
    values_limit(p)
    p.set_defaults(func=cmd_plot)

    v = sub.add_parser("view", help="a self-contained interactive HTML view (and outlier editor for raw data)")
    v.add_argument("file", help="raw samples (.npz) or a table (.exr, .binary, .mbsdf)")
    v.add_argument("--out", required=True, metavar="VIEW.html")
    samples_limit(v)
    values_limit(v)
    v.set_defaults(func=cmd_view)
