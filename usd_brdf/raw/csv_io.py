"""CSV import and export of raw samples, for hand-made and third-party data.

Header: ``theta_i, phi_i, theta_o, phi_o`` (degrees unless ``radians=True``; any
column order), then one column per channel: ``R, G, B`` (with a colour space) or
spectral bands named by wavelength (``400nm, 410nm, ...``). Optional columns:
``sigma_<channel>`` (one standard deviation, 1/sr), ``id`` and ``flags``.
Values are f in 1/sr, without the cosine. Every bad cell is reported as
``FILE:LINE: column = value problem``.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

import numpy as np

from ..atomic import write_bytes_atomic
from ..color.names import LINEAR_REC709
from .samples import ANGLES, RawError, RawSamples

SPECTRAL = "spectral"
OPTIONAL = ("id", "flags")
MAX_ROWS = 1 << 24


def _is_wavelength(name: str) -> bool:
    if not name.endswith("nm"):
        return False
    try:
        return float(name[:-2]) > 0
    except ValueError:
        return False


def _columns(path: Path, header: list[str]) -> tuple[list[str], list[str]]:
    header = [h.strip() for h in header]
    missing = [a for a in ANGLES if a not in header]
    if missing:
        raise RawError(f"{path}:1: header lacks {', '.join(missing)} (found {', '.join(header)})")
    if len(set(header)) != len(header):
        raise RawError(f"{path}:1: repeated column names in {header}")
    channels = [h for h in header if h not in ANGLES and h not in OPTIONAL and not h.startswith("sigma_")]
    if not channels:
        raise RawError(f"{path}:1: no channel columns after {', '.join(ANGLES)}")
    rgb, spectral = channels == ["R", "G", "B"], all(_is_wavelength(c) for c in channels)
    if not (rgb or spectral):
        raise RawError(f"{path}:1: channels must be R, G, B or wavelengths like 550nm, found {', '.join(channels)}")
    if spectral:
        lam = [float(c[:-2]) for c in channels]
        if any(b <= a for a, b in zip(lam, lam[1:])):
            raise RawError(f"{path}:1: wavelength columns must increase, found {', '.join(channels)}")
    sigmas = [h for h in header if h.startswith("sigma_")]
    bad = [s for s in sigmas if s[6:] not in channels]
    if bad or (sigmas and len(sigmas) != len(channels)):
        raise RawError(f"{path}:1: sigma columns {sigmas} must match the channels {channels} one to one")
    return header, channels


def read_raw_csv(path: str | os.PathLike, radians: bool = False, color_space: str | None = None,
                 material: str | None = None) -> RawSamples:
    """Read a CSV of raw samples; see the module docstring for the layout."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise RawError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise RawError(f"{path}: cannot read: {e}") from None
    rows = csv.reader(io.StringIO(text))
    try:
        header, channels = _columns(path, next(rows))
    except StopIteration:
        raise RawError(f"{path}: empty file") from None
    col = {h: k for k, h in enumerate(header)}
    data = {h: [] for h in header}
    for line_no, row in enumerate(rows, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise RawError(f"{path}:{line_no}: {len(row)} cells, the header has {len(header)}")
        if line_no > MAX_ROWS:
            raise RawError(f"{path}: more than {MAX_ROWS} rows")
        for h in header:
            cell = row[col[h]].strip()
            try:
                data[h].append(float(cell))
            except ValueError:
                raise RawError(f"{path}:{line_no}: {h} = {cell!r} is not a number") from None
        _check_angles(path, line_no, {a: data[a][-1] for a in ANGLES}, radians)
    to_rad = (lambda v: np.asarray(v)) if radians else (lambda v: np.radians(v))
    spectral = _is_wavelength(channels[0])
    if spectral and color_space not in (None, SPECTRAL):
        raise RawError(f"{path}: spectral channels keep their wavelengths; convert with --to-rgb, "
                       f"not --colorspace {color_space!r}")
    sigma = np.column_stack([data[f"sigma_{c}"] for c in channels]) if f"sigma_{channels[0]}" in col else None
    prov = {"source": "csv", "file": path.name, "angles_in_file": "radians" if radians else "degrees"}
    if material:
        prov["material"] = material
    return RawSamples(
        *(np.mod(to_rad(data[a]), 2 * np.pi) if a.startswith("phi") else to_rad(data[a]) for a in ANGLES),
        values=np.column_stack([data[c] for c in channels]), channels=tuple(channels),
        color_space=SPECTRAL if spectral else (color_space or LINEAR_REC709), sigma=sigma,
        ids=np.asarray(data["id"], dtype=np.int64) if "id" in col else None,
        flags=np.asarray(data["flags"], dtype=np.uint32) if "flags" in col else None, provenance=prov,
    )


def _check_angles(path: Path, line_no: int, angles: dict[str, float], radians: bool) -> None:
    unit = "rad" if radians else "deg"
    theta_max = math.pi / 2 if radians else 90.0
    for a, v in angles.items():
        if not math.isfinite(v):
            raise RawError(f"{path}:{line_no}: {a} = {v} is not finite")
        if a.startswith("theta") and not 0.0 <= v <= theta_max:
            raise RawError(f"{path}:{line_no}: {a} = {v} {unit} outside [0, {theta_max:g}]")


def write_raw_csv(samples: RawSamples, path: str | os.PathLike, radians: bool = False) -> None:
    """Write samples as CSV (degrees unless ``radians``), with sigma, id and flags; atomic."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    sig = [f"sigma_{c}" for c in samples.channels] if samples.sigma is not None else []
    w.writerow([*ANGLES, *samples.channels, *sig, "id", "flags"])
    conv = (lambda v: v) if radians else np.degrees
    angles = np.column_stack([conv(getattr(samples, a)) for a in ANGLES])
    for k in range(len(samples)):
        row = [repr(float(x)) for x in angles[k]] + [repr(float(x)) for x in samples.values[k]]
        if samples.sigma is not None:
            row += [repr(float(x)) for x in samples.sigma[k]]
        w.writerow(row + [int(samples.ids[k]), int(samples.flags[k])])
    write_bytes_atomic(path, out.getvalue().encode("utf-8"))
