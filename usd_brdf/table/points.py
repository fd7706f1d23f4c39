"""Direction pairs from a text file, for evaluating a table at many points (``table eval --points``).

One pair per line: ``theta_i, phi_i, theta_o, phi_o`` in degrees, separated by commas
or spaces; a first line that is not numeric is a header, ``#`` starts a comment.
theta must lie in [0, 90] and phi be finite. Regular files only, bounded in bytes and
pairs (:mod:`usd_brdf.readers`).
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import TableError
from ..readers import read_regular_text

MAX_POINTS_BYTES = 64 << 20
MAX_PAIRS = 1 << 22


def _row(text: str, where: str) -> list[float] | None:
    fields = [f for f in text.replace(",", " ").split() if f]
    try:
        values = [float(f) for f in fields]
    except ValueError:
        return None
    if len(values) != 4:
        raise TableError(f"{where}: expected theta_i, phi_i, theta_o, phi_o (4 numbers), found {len(values)}")
    return values


def read_pairs(path: str | os.PathLike, max_pairs: int = MAX_PAIRS) -> np.ndarray:
    """``(N, 4)`` angles in degrees: theta_i, phi_i, theta_o, phi_o (see the module docstring)."""
    text = read_regular_text(path, "points file", TableError, MAX_POINTS_BYTES)
    rows, header_seen = [], False
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        values = _row(line, f"{path}:{number}")
        if values is None:
            if rows or header_seen:
                raise TableError(f"{path}:{number}: not numbers: {line[:80]!r}")
            header_seen = True                         # the header
            continue
        if len(rows) >= max_pairs:
            raise TableError(f"{path}: more than {max_pairs} pairs")
        rows.append(values)
    if not rows:
        raise TableError(f"{path}: no direction pairs")
    angles = np.array(rows)
    bad = ~np.isfinite(angles).all(axis=1) | (angles[:, [0, 2]] < 0).any(axis=1) | (angles[:, [0, 2]] > 90).any(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise TableError(f"{path}: pair {k + 1}: theta must lie in [0, 90] deg and phi be finite, found "
                         f"{angles[k].tolist()}")
    return angles
