"""What the command modules share: argument types, progress, and printing a result."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import UsdBrdfError
from ..progress import ProgressLines

MAX_BANDS = 40


def angle_pair(text: str) -> tuple[float, float]:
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


def floats(text: str, n: int, what: str) -> tuple[float, ...]:
    """``n`` comma-separated numbers for option ``what``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        raise UsdBrdfError(f"{what}: expected {n} comma-separated numbers, found {text!r}")
    return values


def host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def bands(text: str) -> tuple[float, ...]:
    """``START:STOP:STEP`` in nm (STOP included) -> the band centres."""
    try:
        start, stop, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:STOP:STEP in nm, got {text!r}") from None
    n = (stop - start) / step if step > 0 else -1
    if not (360 <= start < stop <= 830 and 1 <= n < MAX_BANDS):
        raise argparse.ArgumentTypeError(f"bands {text!r}: need 360 <= START < STOP <= 830 nm, STEP > 0 and "
                                         f"at most {MAX_BANDS} bands (a reply line holds 4096 bytes)")
    return tuple(float(start + k * step) for k in range(int(n + 1e-9) + 1))


def at_least(minimum: int):
    """An argparse type: an integer of at least ``minimum`` (a usage error otherwise)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, found {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, found {value}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


#: A positive integer option (a count, a limit).
count = at_least(1)


def limit_option(parser, name: str, default: int, what: str) -> None:
    """``--max-NAME N``: a reader's size limit, checked before anything is allocated."""
    parser.add_argument(f"--max-{name}", type=count, default=default, metavar="N",
                        help=f"refuse {what} beyond N before reading them (default {default:,})")


def samples_limit(parser) -> None:
    from ..raw.samples import MAX_SAMPLES

    limit_option(parser, "samples", MAX_SAMPLES, "raw files declaring samples")


def values_limit(parser) -> None:
    from ..readers import MAX_READ_VALUES

    limit_option(parser, "values", MAX_READ_VALUES, "table files declaring values")


def pixels_limit(parser) -> None:
    from ..imageio import MAX_PIXELS

    limit_option(parser, "pixels", MAX_PIXELS, "images declaring pixels")


def energy_option(parser) -> None:
    parser.add_argument("--energy", choices=("warn", "clamp"), default="warn",
                        help="a directional albedo above 1.02: warn (default), or clamp the incident rows to 1 "
                             "(recorded in the provenance)")


def report(result, energy=None) -> None:
    """Print a stage result: its notes, an energy line (a warning to stderr), then ``summary()``."""
    note = energy if energy is not None else getattr(result, "energy", None)
    for line in getattr(result, "notes", lambda: [])():
        print(line)
    if note is not None:
        print(note.line, file=sys.stderr if note.is_warning else sys.stdout)
    print(result.summary())


def progress_bar(total: int, desc: str, unit: str, initial: int = 0):
    """tqdm in a terminal, else :class:`ProgressLines`; both have ``update`` and ``close``."""
    if sys.stderr.isatty():
        from tqdm import tqdm

        return tqdm(total=total, initial=initial, unit=unit, unit_scale=unit == "path", desc=desc,
                    dynamic_ncols=True, file=sys.stderr)
    return ProgressLines(total, desc, unit, initial)
