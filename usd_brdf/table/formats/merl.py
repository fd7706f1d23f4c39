"""MERL BRDF database ``.binary`` files (Matusik et al., "A Data-Driven Reflectance
Model", SIGGRAPH 2003).

Layout: three little-endian int32 dimensions ``(n_theta_h, n_theta_d, n_phi_d)``
(90, 90, 180 in the database), then three channel planes (R, G, B) of
``n_theta_h * n_theta_d * n_phi_d`` float64 values, ``phi_d`` fastest. Values times
the channel scale (1/1500, 1.15/1500, 1.66/1500) are the BRDF in 1/sr; negative
values mark invalid (unmeasured) samples.

Node coordinates follow MERL's own index functions (which floor, so a stored value
belongs to the node at its cell's lower edge): ``theta_h = (k / n)^2 * pi/2``
(square-root warped), ``theta_d = k * (pi/2) / n``, ``phi_d = k * pi / n`` with
period pi (reciprocity folds ``phi_d`` and ``phi_d + pi`` together).

On read, invalid samples become value 0 with ``confidence`` 0 (the table has a
confidence channel only if the file had invalid samples). On write, nodes with
confidence 0 are written as -1.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from ...atomic import write_bytes_atomic
from ...color.names import LINEAR_REC709
from ...errors import TableFormatError
from ...readers import open_regular
from ..brdf_table import MAX_VALUE, Axis, BrdfTable
from .exr import MAX_READ_VALUES

SCALE = np.array([1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0])
MERL_DIMS = (90, 90, 180)
PARAMETERIZATION = "halfDifferenceIsotropic"
_MAX_DIM = 4096
_HEADER = 12


def merl_axes(dims: tuple[int, int, int] = MERL_DIMS) -> tuple[Axis, ...]:
    """The node coordinates of a MERL table with ``dims`` (theta_h, theta_d, phi_d)."""
    nh, nd, npd = dims
    return (
        Axis("theta_h", (np.arange(nh) / nh) ** 2 * (np.pi / 2)),
        Axis("theta_d", np.arange(nd) * ((np.pi / 2) / nd)),
        Axis("phi_d", np.arange(npd) * (np.pi / npd), np.pi),
    )


def read_table_merl(path: str | os.PathLike, max_values: int = MAX_READ_VALUES) -> BrdfTable:
    """Read a MERL ``.binary`` file; the header is checked against the file size first.

    Non-finite values and values above :data:`MAX_VALUE` (1/sr) are refused; negative
    values are MERL's invalid samples, and those other than its -1 marker are counted
    (``provenance["import"]["unusual_negative"]``) with a warning."""
    path = Path(path)
    with open_regular(path, "MERL table", TableFormatError) as f:
        size = os.fstat(f.fileno()).st_size
        dims = _dims(path, f.read(_HEADER), size, max_values)
        raw = np.fromfile(f, dtype="<f8", count=3 * int(np.prod(dims)))
    planes = raw.reshape(3, *dims)
    _check_planes(path, planes)
    valid = np.all(planes >= 0.0, axis=0)
    values = np.where(valid, planes, 0.0) * SCALE[:, None, None, None]
    values = np.moveaxis(values, 0, -1).astype(np.float32)
    n_invalid = int((~valid).sum())
    unusual = int(((planes < 0.0) & (planes != -1.0)).sum())
    if unusual:
        warnings.warn(f"{path}: {unusual} negative values other than MERL's -1 invalid marker read as invalid "
                      f"(a flipped sign bit reads the same way)", stacklevel=2)
    return BrdfTable(
        PARAMETERIZATION, merl_axes(dims), values, ("R", "G", "B"), LINEAR_REC709,
        confidence=valid.astype(np.float32) if n_invalid else None,
        provenance={"source": "merl", "file": path.name,
                    "import": {"invalid_samples": n_invalid, "unusual_negative": unusual}},
    )


def _dims(path: Path, head: bytes, size: int, max_values: int) -> tuple[int, int, int]:
    """The header's dims, checked against ``max_values`` and the exact file size, before any allocation."""
    if len(head) < _HEADER:
        raise TableFormatError(f"{path}: {size} bytes is too short for the 12-byte MERL header")
    dims = tuple(int(d) for d in np.frombuffer(head, "<i4"))
    if not all(1 <= d <= _MAX_DIM for d in dims):
        raise TableFormatError(f"{path}: header dimensions {dims} outside [1, {_MAX_DIM}]")
    n = dims[0] * dims[1] * dims[2]
    expected = _HEADER + 3 * n * 8
    if size != expected:
        raise TableFormatError(
            f"{path}: header says {'x'.join(map(str, dims))} samples ({expected} bytes), file has {size} bytes"
        )
    if 3 * n > max_values:
        raise TableFormatError(f"{path}: header says {'x'.join(map(str, dims))}x3 values, more than the limit of "
                               f"{max_values} (raise it with max_values)")
    return dims


def _check_planes(path: Path, planes: np.ndarray) -> None:
    """Non-finite values, and values too large to be a BRDF (a flipped high exponent bit), name the first one."""
    bad = ~np.isfinite(planes) | (planes * SCALE[:, None, None, None] > MAX_VALUE)
    if np.any(bad):
        c, *idx = np.unravel_index(int(np.argmax(bad)), planes.shape)
        raise TableFormatError(f"{path}: {int(bad.sum())} values non-finite or above {MAX_VALUE:g} 1/sr, first "
                               f"{planes[(c, *idx)]!r} in channel {'RGB'[c]} at index {tuple(int(i) for i in idx)}")


def write_table_merl(table: BrdfTable, path: str | os.PathLike) -> None:
    """Write ``table`` as MERL ``.binary``, atomically; other grids are resampled to MERL's."""
    path = Path(path)
    if tuple(table.channels) != ("R", "G", "B"):
        raise TableFormatError(f"{path}: MERL stores R, G, B; table has channels {list(table.channels)}")
    source = table.parameterization
    if not _is_merl_grid(table):
        table = table.resampled(PARAMETERIZATION, merl_axes())
    values = table.values.astype(np.float64) / SCALE
    if table.confidence is not None:
        conf = table.confidence
        if np.any((conf > 0.0) & (conf < 1.0)):
            warnings.warn(f"{path}: MERL ({PARAMETERIZATION}) has no confidence channel; the fractional confidence "
                          f"of the {source} table dropped (confidence 0 is written as -1)", stacklevel=2)
        values[conf == 0.0] = -1.0
    dims = np.array(table.shape, dtype="<i4")
    planes = np.ascontiguousarray(np.moveaxis(values, -1, 0), dtype="<f8")
    write_bytes_atomic(path, dims.tobytes() + planes.tobytes())


def _is_merl_grid(table: BrdfTable) -> bool:
    if table.parameterization != PARAMETERIZATION:
        return False
    return all(a == b for a, b in zip(table.axes, merl_axes(table.shape)))
