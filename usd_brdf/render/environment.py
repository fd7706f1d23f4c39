"""The lat-long environment of a DomeLight: lookup and importance sampling.

Orientation, pixel layout and bilinear lookup are :mod:`usd_brdf.latlong`'s (UsdLux's
convention, the OpenEXR lat-long map, with Mitsuba 3's sampling of it: first and last
rows at the poles, columns at texel centres); ``to_world`` turns the dome's frame into
world space. Radiance is bilinear between the pixels, so the sphere is cut into the
``W x (H - 1)`` cells between four neighbouring pixels (``u`` from ``(x + 0.5) / W`` to
``(x + 1.5) / W``, wrapping; ``v`` from ``y / (H - 1)`` to ``(y + 1) / (H - 1)``), inside
which radiance mixes only those four. Sampling draws a cell with probability
proportional to its solid angle times the largest Rec.709 luminance of its four
corners, by inverting the rows' marginal CDF and then the row's conditional CDF (two
guided searches; monotone in each of ``u1, u2``, so a stratified sampler's strata map to
strata of the map and a small bright sun is hit by its share of a pixel's samples, not
by chance as through an alias table), then a point uniform in ``(u, v)`` in it; the density per steradian (no cosine) is
``p_cell W (H - 1) / (2 pi^2 sin(theta))``, and :meth:`Environment.pdf` finds the same
cell for a direction. Radiance over density stays within twice the cell's mean
(the pole cells) of its bound, so a one-pixel sun in the probe makes no fireflies.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..color.luminance import LUMA_REC709
from ..latlong import bilinear, direction_to_uv, uv_to_direction
from .prefetch import prefetch

#: How dome samples are drawn, recorded in resume states (:func:`.progressive.identity`):
#: a partial render whose samples came from another dome sampler (Walker's alias table,
#: before issue 20's inversion) is not continued with this one.
DOME_SAMPLING = "cdf-inversion"


@dataclass(frozen=True)
class Environment:
    """``radiance`` (H, W, 3) in W/(m^2 sr) (scene-linear RGB) and the dome-to-world rotation."""

    radiance: np.ndarray
    to_world: np.ndarray = field(default_factory=lambda: np.eye(3))    # rows: the dome's axes in world space

    def __post_init__(self):
        rad = np.ascontiguousarray(self.radiance, dtype=np.float32)
        if rad.ndim != 3 or rad.shape[2] != 3 or rad.shape[0] < 1 or rad.shape[1] < 1:
            raise ValueError(f"environment: expected (H, W, 3) radiance, got {rad.shape}")
        object.__setattr__(self, "radiance", rad)
        object.__setattr__(self, "to_world", np.ascontiguousarray(self.to_world, dtype=np.float64))
        h, w, _ = rad.shape
        rows = max(h - 1, 1)                                      # rows of cells
        theta = np.pi * np.arange(rows + 1) / rows                # polar angle of the cell edges
        omega = (2.0 * np.pi / w) * (np.cos(theta[:-1]) - np.cos(theta[1:]))   # sr per cell
        luminance = np.maximum(rad.astype(np.float64) @ LUMA_REC709, 0.0)   # only shapes the density
        # Bilinear radiance inside a cell mixes its four corner pixels: weighting the cell by
        # the brightest of them bounds radiance / pdf, so a one-pixel sun makes no fireflies.
        top = luminance[:rows]
        bottom = luminance[np.minimum(np.arange(rows) + 1, h - 1)]
        corners = np.maximum(top, bottom)
        support = np.maximum(corners, np.roll(corners, -1, axis=1))      # columns x and x + 1 (wrapping)
        weight = support * omega[:, None]
        if not np.any(weight > 0):
            weight = np.broadcast_to(omega[:, None], (rows, w)).copy()
        table, p_cell = inversion_table(weight)
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "_p_cell", p_cell)
        object.__setattr__(self, "_table", table)
        object.__setattr__(self, "_flat", rad.reshape(-1, 3))

    @property
    def shape(self) -> tuple[int, int]:
        return self.radiance.shape[:2]

    def eval(self, d_world: np.ndarray) -> np.ndarray:
        """Radiance arriving from world directions ``d_world`` (pointing away from the scene), ``(N, 3)``."""
        return self.eval_pdf(d_world)[0]

    def pdf(self, d_world: np.ndarray) -> np.ndarray:
        """Density per steradian of :meth:`sample` producing ``d_world``."""
        return self.eval_pdf(d_world)[1]

    def eval_pdf(self, d_world: np.ndarray):
        """Radiance ``(N, 3)`` and sampling density per steradian for world directions."""
        n = len(d_world)
        radiance, pdf = np.empty((n, 3)), np.empty(n)
        h, w = self.shape
        _lookup(self._p_cell, self._flat, w, h, self._rows, self.to_world, np.ascontiguousarray(d_world, np.float64),
                radiance, pdf)
        return radiance, pdf

    def sample(self, u1: np.ndarray, u2: np.ndarray):
        """World directions, their radiance ``(N, 3)`` and density per steradian: a cell by
        inverting the rows' marginal CDF at ``u2`` and the row's conditional CDF at ``u1``
        (:func:`sample_cell`), then the point at the remainders, uniform in the cell."""
        n = len(u1)
        d, radiance, pdf = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
        h, w = self.shape
        _sample(self._table, self._flat, w, h, self._rows, self.to_world,
                np.ascontiguousarray(u1, np.float64), np.ascontiguousarray(u2, np.float64), d, radiance, pdf)
        return d, radiance, pdf


def inversion_table(weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 2D inversion table of the cell weights ``(rows, W)`` and the cells' probabilities.

    The table is one float64 array (offsets in :func:`sample_cell`): the marginal CDF of the
    rows (``rows + 1`` values, 0 to 1) and its guide, then each row's conditional CDF over
    its columns (``W + 1`` values each; uniform for a row of no weight, which is never
    drawn), then their guides. The guide of a CDF of ``n`` steps holds, for ``j = 0..n``,
    the last step starting at or below ``j / n`` (an integer as float64): the search for
    ``u`` starts between the guides of ``floor(u n)`` and the next, a step or two instead of
    ``log2 n``. A cell's probability is the product of its row's and its column's CDF
    steps, computed as :func:`sample_cell` computes it, so :meth:`Environment.pdf` and a
    sample agree bit for bit."""
    rows, w = weight.shape
    row_w = weight.sum(axis=1)
    row_cdf = np.concatenate([[0.0], np.cumsum(row_w)]) / row_w.sum()
    row_cdf[-1] = 1.0
    safe = np.where(row_w > 0.0, row_w, 1.0)[:, None]
    cond = np.where(row_w[:, None] > 0.0, weight / safe, 1.0 / w)
    col_cdf = np.concatenate([np.zeros((rows, 1)), np.cumsum(cond, axis=1)], axis=1)
    col_cdf[:, -1] = 1.0
    p_cell = (np.diff(row_cdf)[:, None] * np.diff(col_cdf, axis=1)).ravel()
    col_guide = np.stack([_guide(c) for c in col_cdf])
    table = np.concatenate([row_cdf, _guide(row_cdf), col_cdf.ravel(), col_guide.ravel()])
    return np.ascontiguousarray(table), p_cell


def _guide(cdf: np.ndarray) -> np.ndarray:
    """For a CDF of ``n`` steps (``n + 1`` values): the last step ``i`` with ``cdf[i] <= j / n``, ``j = 0..n``."""
    n = len(cdf) - 1
    return np.clip(np.searchsorted(cdf, np.arange(n + 1) / n, side="right") - 1, 0, n - 1).astype(np.float64)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _invert(table, start, guide, n, u):
    """The step ``i`` of the CDF ``table[start : start + n + 1]`` with ``cdf[i] <= u < cdf[i + 1]``
    (``u`` in [0, 1)), its width, and ``u``'s position in it in [0, 1). ``guide``: the offset
    of the CDF's guide (:func:`inversion_table`); the bounds it gives are checked, so the
    step is the same as a binary search over the whole CDF finds, whatever the rounding of
    ``u n``."""
    j = min(int(u * n), n - 1)
    lo = int(table[guide + j])
    hi = min(int(table[guide + j + 1]) + 1, n)
    while lo > 0 and table[start + lo] > u:
        lo -= 1
    while hi < n and table[start + hi] <= u:
        hi += 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if table[start + mid] <= u:
            lo = mid
        else:
            hi = mid
    a, b = table[start + lo], table[start + lo + 1]
    return lo, b - a, min(max((u - a) / (b - a), 0.0), 1.0) if b > a else 0.5


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _row_cdf(w, rows, row):
    """Offsets of row ``row``'s conditional CDF and of its guide in the inversion table."""
    base = 2 * (rows + 1)
    return base + row * (w + 1), base + (rows + row) * (w + 1)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def sample_cell(table, w, rows, u1, u2):
    """The cell ``(row, col)`` of a dome sample, its probability, and the point's position in
    it ``(s, t)``: the row by the marginal CDF at ``u2``, the column by the row's conditional
    CDF at ``u1``. Monotone in each coordinate, so stratified ``(u1, u2)`` stay stratified
    over the map (unlike an alias table), the sun's cells included."""
    row, p_row, t = _invert(table, 0, rows + 1, rows, u2)
    start, guide = _row_cdf(w, rows, row)
    col, p_col, s = _invert(table, start, guide, w, u1)
    return row, col, p_row * p_col, s, t


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def sample_uv(table, w, rows, u1, u2):
    """A dome sample's map coordinates ``(u, v)`` and its cell's probability (:func:`sample_cell`)."""
    row, col, p, s, t = sample_cell(table, w, rows, u1, u2)
    u = (col + 0.5 + s) / w
    if u >= 1.0:
        u -= 1.0
    return u, (row + t) / rows, p


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def sample_at(flat, w, h, rows, rot, u, v, p, rad_out, k):
    """The dome sample at map coordinates ``(u, v)`` of a cell of probability ``p``
    (:func:`sample_uv`): world direction ``(x, y, z)`` and density per steradian; radiance
    into ``rad_out[k]``."""
    dx, dy, dz, cl = uv_to_direction(u, v)
    wx = dx * rot[0, 0] + dy * rot[1, 0] + dz * rot[2, 0]
    wy = dx * rot[0, 1] + dy * rot[1, 1] + dz * rot[2, 1]
    wz = dx * rot[0, 2] + dy * rot[1, 2] + dz * rot[2, 2]
    bilinear(flat, w, h, u, v, rad_out, k)
    return wx, wy, wz, p * (w * rows) / (2.0 * np.pi * np.pi * max(cl, 1e-12))


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def sample_one(table, flat, w, h, rows, rot, u1, u2, rad_out, k):
    """One dome sample: world direction ``(x, y, z)`` and density per steradian; radiance into
    ``rad_out[k]``. ``table``: the inversion table (:func:`inversion_table`)."""
    u, v, p = sample_uv(table, w, rows, u1, u2)
    return sample_at(flat, w, h, rows, rot, u, v, p, rad_out, k)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def dome_uv(rot, dx, dy, dz):
    """The map's ``(u, v, cos(lat))`` of the world direction ``d`` (rotated into the dome's frame)."""
    x = dx * rot[0, 0] + dy * rot[0, 1] + dz * rot[0, 2]
    y = dx * rot[1, 0] + dy * rot[1, 1] + dz * rot[1, 2]
    z = dx * rot[2, 0] + dy * rot[2, 1] + dz * rot[2, 2]
    return direction_to_uv(x, y, z)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def lookup_uv(p_cell, flat, w, h, rows, u, v, cl, rad_out, k):
    """:func:`lookup_one` from the map coordinates :func:`dome_uv` gave."""
    n_cells = w * rows
    col = int(np.floor(u * w - 0.5)) % w
    row = min(max(int(v * rows), 0), rows - 1)
    bilinear(flat, w, h, u, v, rad_out, k)
    return p_cell[row * w + col] * n_cells / (2.0 * np.pi * np.pi * max(cl, 1e-12))


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def lookup_one(p_cell, flat, w, h, rows, rot, dx, dy, dz, rad_out, k):
    """Radiance arriving from the world direction ``d`` into ``rad_out[k]``; returns the sampling density."""
    u, v, cl = dome_uv(rot, dx, dy, dz)
    return lookup_uv(p_cell, flat, w, h, rows, u, v, cl, rad_out, k)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def prefetch_lookup(p_cell, flat, w, h, rows, u, v):
    """Prefetch what :func:`lookup_uv` at ``(u, v)`` will read: the cell's density, the two rows of texels."""
    x0 = int(np.floor(u * w - 0.5)) % w
    y0 = min(max(int(v * (h - 1)), 0), h - 1)
    y1 = min(y0 + 1, h - 1)
    prefetch(p_cell, min(y0, rows - 1) * w + x0)
    prefetch(flat, 3 * (y0 * w + x0))
    prefetch(flat, 3 * (y1 * w + x0))


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def prefetch_row_cdf(table, w, rows, u1, u2):
    """Prefetch the lines of the conditional CDF :func:`sample_one` with ``(u1, u2)`` will
    search: its guide entry and the CDF where the guide points (the marginal CDF of the
    rows is small and stays cached)."""
    row, _, _ = _invert(table, 0, rows + 1, rows, u2)
    start, guide = _row_cdf(w, rows, row)
    j = min(int(u1 * w), w - 1)
    prefetch(table, guide + j)
    prefetch(table, start + j)


@njit(cache=True, nogil=True, error_model="numpy")
def _sample(rec, flat, w, h, rows, rot, u1, u2, d_out, rad_out, pdf_out):
    for k in range(len(u1)):
        d_out[k, 0], d_out[k, 1], d_out[k, 2], pdf_out[k] = sample_one(rec, flat, w, h, rows, rot, u1[k], u2[k],
                                                                       rad_out, k)


@njit(cache=True, nogil=True, error_model="numpy")
def _lookup(p_cell, flat, w, h, rows, rot, d, rad_out, pdf_out):
    for k in range(len(d)):
        pdf_out[k] = lookup_one(p_cell, flat, w, h, rows, rot, d[k, 0], d[k, 1], d[k, 2], rad_out, k)
