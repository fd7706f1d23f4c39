"""NVIDIA MDL measured BSDF ``.mbsdf`` files (MDL SDK, "NVIDIA ARC MBSDF V1").

Layout: the line ``NVIDIA ARC MBSDF V1``, optional ``key="value"`` lines, a line
``MBSDF_DATA=`` (or ``MBSDF_DATA_REFLECTION=`` / ``MBSDF_DATA_TRANSMISSION=``), then
per block little-endian ``u32 type`` (0 scalar, 1 RGB), ``u32 res_theta``,
``u32 res_phi`` and float32 values indexed
``(i_theta_in * res_theta + i_theta_out) * res_phi + i_phi`` (RGB interleaved).
theta covers [0, pi/2], delta-phi is folded to [0, pi]; bin k covers
``[k, k + 1] * range / res`` and the MDL runtime reads values at texel centres, so
the table's nodes are the bin centres ``(k + 0.5) * range / res``.

The parameterization is ``incidentOutgoingIsotropic``; the specular peak of a real
file sits at ``theta_i == theta_o``, ``delta_phi == pi``. Real measurements hold
negative values: the reader clamps them to 0 and records how many there were (and
the most negative one) under ``provenance["import"]``; it also records the
reciprocity error of the node grid. A transmission block is not a BRDF and is
skipped, which is recorded too.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from ...atomic import write_bytes_atomic
from ...color.names import LINEAR_REC709
from ...errors import TableFormatError
from ...readers import read_regular_bytes
from ..brdf_table import MAX_VALUE, Axis, BrdfTable
from .exr import MAX_READ_VALUES

MAGIC = b"NVIDIA ARC MBSDF V1"
PARAMETERIZATION = "incidentOutgoingIsotropic"
_MAX_HEADER = 1 << 16
#: The largest file read (it is read whole): two float32 blocks of MAX_READ_VALUES plus the header.
MAX_FILE_BYTES = 2 * 4 * MAX_READ_VALUES + (1 << 16)
_MAX_RES = 4096
_BLOCKS = (b"MBSDF_DATA", b"MBSDF_DATA_REFLECTION", b"MBSDF_DATA_TRANSMISSION")


def mbsdf_axes(res_theta: int, res_phi: int) -> tuple[Axis, ...]:
    """Bin-centre node coordinates of an mbsdf block (theta_i, theta_o, delta_phi)."""
    theta = (np.arange(res_theta) + 0.5) * ((np.pi / 2) / res_theta)
    return (
        Axis("theta_i", theta),
        Axis("theta_o", theta.copy()),
        Axis("delta_phi", (np.arange(res_phi) + 0.5) * (np.pi / res_phi)),
    )


def _parse_header(path: Path, data: bytes) -> tuple[dict[str, str], int]:
    """``key="value"`` pairs and the offset just past the first data-block line."""
    if not data.startswith(MAGIC + b"\n"):
        raise TableFormatError(f"{path}: not an mbsdf file (first line must be {MAGIC.decode()!r})")
    keys: dict[str, str] = {}
    pos = len(MAGIC) + 1
    while True:
        end = data.find(b"\n", pos, pos + _MAX_HEADER)
        if end < 0 or end > _MAX_HEADER:
            raise TableFormatError(f"{path}: no MBSDF_DATA line within the first {_MAX_HEADER} bytes")
        line = data[pos:end]
        if line.endswith(b"=") and line[:-1] in _BLOCKS:
            return keys, pos
        key, sep, value = line.partition(b"=")
        if not sep:
            raise TableFormatError(f"{path}: header line {line[:60]!r} is not key=\"value\"")
        keys[key.decode("ascii", "replace")] = value.decode("ascii", "replace").strip('"')
        pos = end + 1


def _read_block(path: Path, data: bytes, pos: int, max_values: int = MAX_READ_VALUES) -> tuple[str, np.ndarray, int]:
    """One data block at ``pos``: its name, values ``(rt, rt, rp, C)`` and the next offset."""
    end = data.find(b"\n", pos, pos + 64)
    if end < 0 or data[pos:end].rstrip(b"=") not in _BLOCKS or not data[pos:end].endswith(b"="):
        raise TableFormatError(f"{path}: byte {pos}: expected an MBSDF_DATA...= line, found {data[pos:pos + 30]!r}")
    name = data[pos : end - 1].decode("ascii")
    head = end + 1
    if len(data) < head + 12:
        raise TableFormatError(f"{path}: {name}: truncated before the 12-byte block header")
    kind, res_theta, res_phi = (int(v) for v in np.frombuffer(data, "<u4", 3, head))
    if kind not in (0, 1):
        raise TableFormatError(f"{path}: {name}: type expected 0 (scalar) or 1 (RGB), found {kind}")
    if not (1 <= res_theta <= _MAX_RES and 1 <= res_phi <= _MAX_RES):
        raise TableFormatError(f"{path}: {name}: resolution {res_theta}x{res_phi} outside [1, {_MAX_RES}]")
    nc = 3 if kind == 1 else 1
    count = res_theta * res_theta * res_phi * nc
    start = head + 12
    if len(data) < start + 4 * count:
        raise TableFormatError(
            f"{path}: {name}: header says {res_theta}x{res_theta}x{res_phi}x{nc} values "
            f"({4 * count} bytes), the file holds {len(data) - start} bytes after it"
        )
    if count > max_values:
        raise TableFormatError(f"{path}: {name}: header says {res_theta}x{res_theta}x{res_phi}x{nc} values, more "
                               f"than the limit of {max_values} (raise it with max_values)")
    values = np.frombuffer(data, "<f4", count, start).reshape(res_theta, res_theta, res_phi, nc)
    return name, values, start + 4 * count


def read_table_mbsdf(path: str | os.PathLike, max_values: int = MAX_READ_VALUES) -> BrdfTable:
    """Read the reflection block of an ``.mbsdf`` file as an ``incidentOutgoingIsotropic`` table.

    Non-finite values and values above :data:`MAX_VALUE` (1/sr) are refused; negative
    values are clamped to 0, counted and warned about."""
    path = Path(path)
    data = read_regular_bytes(path, "mbsdf table", TableFormatError, MAX_FILE_BYTES)
    keys, pos = _parse_header(path, data)
    blocks: dict[str, np.ndarray] = {}
    while pos < len(data):
        name, values, pos = _read_block(path, data, pos, max_values)
        blocks[name] = values
    reflection = blocks.get("MBSDF_DATA_REFLECTION", blocks.get("MBSDF_DATA"))
    if reflection is None:
        raise TableFormatError(f"{path}: no reflection block (found {', '.join(blocks) or 'none'})")
    _check_block(path, reflection)
    n_neg = int((reflection < 0).sum())
    res_theta, _, res_phi, nc = reflection.shape
    report = {
        "negative_values": n_neg,
        "min_value": float(reflection.min()),
        "negative_handling": "clamped to 0",
        "node_reciprocity_error": node_reciprocity_error(reflection),
        "repeated_theta_i_rows": repeated_trailing_rows(reflection),
        "skipped_blocks": [b for b in blocks if b == "MBSDF_DATA_TRANSMISSION"],
    }
    if n_neg:
        warnings.warn(
            f"{path}: {n_neg} negative values (min {report['min_value']:.4g} 1/sr) clamped to 0", stacklevel=2
        )
    return BrdfTable(
        PARAMETERIZATION, mbsdf_axes(res_theta, res_phi), np.maximum(reflection, 0.0),
        ("R", "G", "B") if nc == 3 else ("Y",), LINEAR_REC709,
        provenance={"source": "mbsdf", "file": path.name, "header": keys, "import": report},
    )


def _check_block(path: Path, values: np.ndarray) -> None:
    """Non-finite values, and values too large to be a BRDF (a flipped high exponent bit), name the first one."""
    bad = ~np.isfinite(values) | (values > MAX_VALUE)
    if np.any(bad):
        idx = np.unravel_index(int(np.argmax(bad)), values.shape)
        raise TableFormatError(f"{path}: {int(bad.sum())} values non-finite or above {MAX_VALUE:g} 1/sr, first "
                               f"{float(values[idx])!r} at (theta_in, theta_out, phi, channel) index "
                               f"{tuple(int(i) for i in idx)}")


def node_reciprocity_error(values: np.ndarray) -> float:
    """Relative RMS of ``f(theta_i, theta_o) - f(theta_o, theta_i)`` on an mbsdf node grid."""
    v = values.astype(np.float64)
    vt = v.transpose(1, 0, 2, 3)
    scale = np.sqrt(np.mean(((v + vt) / 2) ** 2))
    return float(np.sqrt(np.mean((v - vt) ** 2)) / scale) if scale > 0 else 0.0


def repeated_trailing_rows(values: np.ndarray) -> int:
    """How many trailing theta_i rows equal the row before them (extrapolated, not measured)."""
    n = 0
    for i in range(values.shape[0] - 1, 0, -1):
        if not np.array_equal(values[i], values[i - 1]):
            break
        n += 1
    return n


def write_table_mbsdf(table: BrdfTable, path: str | os.PathLike, res: tuple[int, int] = (45, 90)) -> None:
    """Write ``table`` as an ``.mbsdf`` reflection block, atomically.

    A table not already on an mbsdf grid is resampled onto ``res`` = (res_theta, res_phi).
    """
    path = Path(path)
    if len(table.channels) not in (1, 3):
        raise TableFormatError(f"{path}: mbsdf stores 1 or 3 channels; table has {len(table.channels)}")
    source = table.parameterization
    if not _is_mbsdf_grid(table):
        table = table.resampled(PARAMETERIZATION, mbsdf_axes(*res))
    if table.confidence is not None:
        warnings.warn(f"{path}: mbsdf ({PARAMETERIZATION}) has no confidence channel; the confidence of the "
                      f"{source} table dropped", stacklevel=2)
    res_theta, _, res_phi = table.shape
    kind = 1 if len(table.channels) == 3 else 0
    block = np.array([kind, res_theta, res_phi], dtype="<u4").tobytes()
    payload = np.ascontiguousarray(table.values, dtype="<f4").tobytes()
    write_bytes_atomic(path, MAGIC + b"\nMBSDF_DATA_REFLECTION=\n" + block + payload)


def _is_mbsdf_grid(table: BrdfTable) -> bool:
    if table.parameterization != PARAMETERIZATION:
        return False
    rt, rt2, rp = table.shape
    return rt == rt2 and all(a == b for a, b in zip(table.axes, mbsdf_axes(rt, rp)))
