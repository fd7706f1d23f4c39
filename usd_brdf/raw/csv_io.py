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
import warnings
from pathlib import Path

import numpy as np

from ..atomic import write_bytes_atomic
from ..color.names import LINEAR_REC709
from ..frames import wrap_angle
from ..readers import read_regular_text
from .samples import ALL_FLAGS, ANGLES, MAX_SAMPLES, RawError, RawSamples

SPECTRAL = "spectral"
OPTIONAL = ("id", "flags")
#: The largest CSV read, in bytes (256 MiB); ``max_bytes`` raises it.
MAX_CSV_BYTES = 1 << 28
#: The most rows read (the RawSamples limit); ``max_rows`` raises it.
MAX_ROWS = MAX_SAMPLES
#: ids must be integers a float64 cell holds exactly.
MAX_EXACT_ID = 1 << 53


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
                 material: str | None = None, max_bytes: int = MAX_CSV_BYTES,
                 max_rows: int = MAX_SAMPLES) -> RawSamples:
    """Read a CSV of raw samples; see the module docstring for the layout.

    Only a regular file of at most ``max_bytes`` is read, with at most ``max_rows``
    samples. A header without rows is an error; repeated angle rows and negative values
    are kept with a warning.
    """
    path = Path(path)
    text = read_regular_text(path, "raw samples (CSV)", RawError, max_bytes, encoding="utf-8-sig")
    rows = csv.reader(io.StringIO(text))
    try:
        header, channels = _columns(path, next(rows))
    except StopIteration:
        raise RawError(f"{path}: empty file") from None
    except csv.Error as e:
        raise RawError(f"{path}:1: not CSV ({e})") from None
    data, lines = _rows(path, rows, header, radians, max_rows)
    if not lines:
        raise RawError(f"{path}: a header and no samples")
    col = {h: k for k, h in enumerate(header)}
    _warn_duplicates(path, data, lines)
    _warn_negative(path, data, channels, lines)
    to_rad = (lambda v: np.asarray(v)) if radians else (lambda v: np.radians(v))
    spectral = _is_wavelength(channels[0])
    if spectral and color_space not in (None, SPECTRAL):
        raise RawError(f"{path}: spectral channels keep their wavelengths; convert with --to-rgb, "
                       f"not --colorspace {color_space!r}")
    sigma = np.column_stack([data[f"sigma_{c}"] for c in channels]) if f"sigma_{channels[0]}" in col else None
    prov = {"source": "csv", "file": path.name, "angles_in_file": "radians" if radians else "degrees"}
    if material:
        prov["material"] = material
    try:
        return RawSamples(
            *(wrap_angle(to_rad(data[a])) if a.startswith("phi") else to_rad(data[a]) for a in ANGLES),
            values=np.column_stack([data[c] for c in channels]), channels=tuple(channels),
            color_space=SPECTRAL if spectral else (color_space or LINEAR_REC709), sigma=sigma,
            ids=np.asarray(data["id"], dtype=np.int64) if "id" in col else None,
            flags=np.asarray(data["flags"], dtype=np.uint32) if "flags" in col else None, provenance=prov,
        )
    except RawError as e:
        raise RawError(f"{path}: {e}") from None


def _rows(path: Path, rows, header: list[str], radians: bool, max_rows: int) -> tuple[dict, list[int]]:
    """Every non-blank row parsed and checked: columns of floats, and the file line of each."""
    data: dict[str, list[float]] = {h: [] for h in header}
    lines: list[int] = []
    try:
        for row in rows:
            if not row or all(not c.strip() for c in row):
                continue
            line_no = rows.line_num
            if len(row) != len(header):
                raise RawError(f"{path}:{line_no}: {len(row)} cells, the header has {len(header)}")
            if len(lines) >= max_rows:
                raise RawError(f"{path}: more than {max_rows} rows (raise the limit with max_rows)")
            for h, cell in zip(header, row):
                data[h].append(_cell(path, line_no, h, cell.strip()))
            _check_angles(path, line_no, {a: data[a][-1] for a in ANGLES}, radians)
            lines.append(line_no)
    except csv.Error as e:
        raise RawError(f"{path}:{rows.line_num}: not CSV ({e})") from None
    return data, lines


def _cell(path: Path, line_no: int, column: str, cell: str) -> float:
    try:
        v = float(cell)
    except ValueError:
        raise RawError(f"{path}:{line_no}: {column} = {cell[:40]!r} is not a number") from None
    if column == "flags" and not (math.isfinite(v) and v == int(v) and 0 <= v <= ALL_FLAGS):
        raise RawError(f"{path}:{line_no}: flags = {cell[:40]!r} is not an integer of the defined bits "
                       f"1, 2, 4, 8 (0..{ALL_FLAGS})")
    if column == "id" and not (math.isfinite(v) and v == int(v) and abs(v) <= MAX_EXACT_ID):
        raise RawError(f"{path}:{line_no}: id = {cell[:40]!r} is not an integer within +-2^53")
    return v


def _warn_duplicates(path: Path, data: dict, lines: list[int]) -> None:
    angles = np.column_stack([data[a] for a in ANGLES])
    _, first, counts = np.unique(angles, axis=0, return_index=True, return_counts=True)
    repeats = int((counts - 1).sum())
    if repeats:
        seen = np.zeros(len(angles), dtype=bool)
        seen[first] = True
        k = int(np.argmax(~seen))
        warnings.warn(f"{path}: {repeats} rows repeat the angles of an earlier row (first at line {lines[k]}); "
                      f"all are kept", stacklevel=3)


def _warn_negative(path: Path, data: dict, channels: list[str], lines: list[int]) -> None:
    values = np.column_stack([data[c] for c in channels])
    neg = np.any(values < 0, axis=1)
    if np.any(neg):
        k = int(np.argmax(neg))
        warnings.warn(f"{path}: {int(neg.sum())} rows hold negative values (first at line {lines[k]}, "
                      f"min {float(np.nanmin(values)):.4g}); kept as measured", stacklevel=3)


def _check_angles(path: Path, line_no: int, angles: dict[str, float], radians: bool) -> None:
    unit = "rad" if radians else "deg"
    theta_max = math.pi / 2 if radians else 90.0
    phi_max = 2 * math.pi if radians else 360.0
    for a, v in angles.items():
        if not math.isfinite(v):
            raise RawError(f"{path}:{line_no}: {a} = {v} is not finite")
        if a.startswith("theta") and not 0.0 <= v <= theta_max:
            raise RawError(f"{path}:{line_no}: {a} = {v} {unit} outside [0, {theta_max:g}]")
        if a.startswith("phi") and not -phi_max <= v <= phi_max:
            raise RawError(f"{path}:{line_no}: {a} = {v} {unit} outside [{-phi_max:g}, {phi_max:g}]")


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
