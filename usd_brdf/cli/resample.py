"""``usd-brdf resample``: cleaned raw samples onto a regular table grid."""

from __future__ import annotations

import argparse
import sys

from .codes import ExitCode
from .common import energy_option, samples_limit


def cmd_resample(args: argparse.Namespace) -> int:
    from ..resample.files import resample_file

    result = resample_file(args.file, args.grid, args.out, method=args.method, radius=args.radius,
                           workers=args.workers, isotropic=args.isotropic, energy=args.energy,
                           max_samples=args.max_samples)
    _print(result)
    return ExitCode.OK


def _print(result) -> None:
    """The energy line first, then the summary, then the notes (grid advice, isotropy, fallbacks)."""
    if result.energy is not None:
        print(result.energy.line, file=sys.stderr if result.energy.is_warning else sys.stdout)
    print(result.summary())
    for line in result.notes():
        print(line)


def add(sub) -> None:
    r = sub.add_parser("resample", help="resample cleaned raw samples onto a regular table grid")
    r.add_argument("file", help="RawSamples .npz (cleaned: flagged samples are left out)")
    r.add_argument("--grid", required=True,
                   help="degrees start:stop:step per axis, e.g. theta_i=0:80:5,phi_i=0:360:10,theta_o=0:89:1,"
                        "phi_o=0:360:2 (or theta_i,theta_o,delta_phi for an isotropic table), or a TOML file")
    r.add_argument("--out", required=True, help="table file (.exr; .binary or .mbsdf are resampled again)")
    r.add_argument("--method", choices=("nurbs", "scattered"), default="nurbs",
                   help="NURBS curves and lofted surfaces (default) or the scattered-data RBF baseline")
    r.add_argument("--radius", choices=("log", "linear"), default="log",
                   help="radial coordinate of the lobe surface: log(1 + f/f_s) (default) or f itself")
    r.add_argument("--isotropic", choices=("auto", "yes", "no"), default="auto",
                   help="complete the scan by its mirror image about each plane of incidence: yes, no, or auto "
                        "(default: when the grid is isotropic or every incident direction was measured over one "
                        "half of the outgoing hemisphere)")
    energy_option(r)
    r.add_argument("--workers", type=int, default=None, help="threads (default: all cores)")
    samples_limit(r)
    r.set_defaults(func=cmd_resample)
