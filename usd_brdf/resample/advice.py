"""Advice on a resampling grid before the work: is it finer than the scan supports, and
how large will the file be?

The outgoing axes need not be finer than about half the scan's own spacing (its
median theta_o step along runs, its median azimuth gap between runs): nodes closer
than that only interpolate the fit, and cost memory, disk and time. The table file
holds float32 pixels (the channels and the confidence), ZIP-compressed; the estimate
here is the uncompressed size, which smooth tables compress to roughly a half.
Angles in radians, sizes in bytes; the messages speak degrees and MB.
"""

from __future__ import annotations

import numpy as np

from .scan import IncidentScan

MAX_FILE_MB = 50.0
FINER_THAN_SCAN = 4.0       # an outgoing step this many times finer than the scan's is "much finer"
SUGGESTED_FRACTION = 0.5    # a suggested step: half the scan's spacing


def table_bytes(shape: tuple[int, ...], channels: int) -> int:
    """Uncompressed size of a table's pixels: float32 values and confidence."""
    return int(np.prod(shape)) * (channels + 1) * 4


def _step(values: np.ndarray) -> float:
    return float(np.median(np.diff(values))) if len(values) > 1 else np.pi


def grid_advice(scans: list[IncidentScan], parameterization: str, axes, channels: int) -> list[str]:
    """Warnings (one line each, with a suggested grid) for a grid much finer than the scans
    support or a file above :data:`MAX_FILE_MB`; empty when the grid fits."""
    theta_step = float(np.median([s.theta_step for s in scans]))
    plane_gap = float(np.median([s.plane_gap for s in scans]))
    names = [a.name for a in axes]
    steps = {a.name: _step(a.values) for a in axes}
    scan = {"theta_o": theta_step, "phi_o": plane_gap, "delta_phi": plane_gap}
    fine = [n for n in names if n in scan and steps[n] * FINER_THAN_SCAN < scan[n]]
    shape = tuple(len(a) for a in axes)
    megabytes = table_bytes(shape, channels) / 1e6
    if not fine and megabytes <= MAX_FILE_MB:
        return []
    suggested = {n: max(steps[n], SUGGESTED_FRACTION * scan[n]) if n in scan else steps[n] for n in names}
    suggestion = ",".join(_spec(a, suggested[a.name]) for a in axes)
    new_shape = tuple(_count(a, suggested[a.name]) for a in axes)
    lines = []
    if fine:
        what = ", ".join(f"{n} every {np.degrees(steps[n]):.3g} deg (the scan: {np.degrees(scan[n]):.3g})"
                         for n in fine)
        lines.append(f"warning: the grid is much finer than the scan supports: {what}")
    if megabytes > MAX_FILE_MB:
        lines.append(f"warning: the table will be about {megabytes:.0f} MB uncompressed "
                     f"({' x '.join(map(str, shape))} x {channels + 1} float32), above {MAX_FILE_MB:.0f} MB")
    lines.append(f"  a grid that fits: --grid {suggestion} (about "
                 f"{table_bytes(new_shape, channels) / 1e6:.0f} MB)")
    return lines


def _spec(axis, step: float) -> str:
    lo, hi = np.degrees(axis.values[0]), np.degrees(axis.values[-1])
    stop = 360.0 if axis.period else hi
    return f"{axis.name}={lo:g}:{stop:g}:{np.degrees(step):.3g}"


def _count(axis, step: float) -> int:
    span = (axis.period or (axis.values[-1] - axis.values[0]))
    return max(2, int(round(span / step)) + (0 if axis.period else 1))
