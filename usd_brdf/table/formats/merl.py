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
from ..brdf_table import Axis, BrdfTable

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


def read_table_merl(path: str | os.PathLike) -> BrdfTable:
    """Read a MERL ``.binary`` file; the header is checked against the file size first."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(_HEADER)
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
        raw = np.fromfile(f, dtype="<f8", count=3 * n)
    planes = raw.reshape(3, *dims)
    if not np.all(np.isfinite(planes)):
        raise TableFormatError(f"{path}: {int((~np.isfinite(planes)).sum())} non-finite values")
    valid = np.all(planes >= 0.0, axis=0)
    values = np.where(valid, planes, 0.0) * SCALE[:, None, None, None]
    values = np.moveaxis(values, 0, -1).astype(np.float32)
    n_invalid = int((~valid).sum())
    return BrdfTable(
        PARAMETERIZATION, merl_axes(dims), values, ("R", "G", "B"), LINEAR_REC709,
        confidence=valid.astype(np.float32) if n_invalid else None,
        provenance={"source": "merl", "file": path.name, "import": {"invalid_samples": n_invalid}},
    )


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
