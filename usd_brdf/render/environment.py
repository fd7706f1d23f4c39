"""The lat-long environment of a DomeLight: lookup and importance sampling.

Orientation, pixel layout and bilinear lookup are :mod:`usd_brdf.latlong`'s (UsdLux's
convention, the OpenEXR lat-long map, with Mitsuba 3's sampling of it: first and last
rows at the poles, columns at texel centres); ``to_world`` turns the dome's frame into
world space. Radiance is bilinear between the pixels, so the sphere is cut into the
``W x (H - 1)`` cells between four neighbouring pixels (``u`` from ``(x + 0.5) / W`` to
``(x + 1.5) / W``, wrapping; ``v`` from ``y / (H - 1)`` to ``(y + 1) / (H - 1)``), inside
which radiance mixes only those four. Sampling draws a cell with probability
proportional to its solid angle times the largest Rec.709 luminance of its four
corners (Walker's alias method, Vose's construction: O(1) per sample), then a point
uniform in ``(u, v)`` in it; the density per steradian (no cosine) is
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
        p_cell = (weight / weight.sum()).ravel()
        prob, alias = _alias_table(p_cell)
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "_p_cell", p_cell)
        # One 32-byte record per alias slot: (prob, alias, p_cell of the slot, p_cell of its
        # alias), so drawing a cell touches one cache line of the table instead of three.
        object.__setattr__(self, "_alias_rec", np.ascontiguousarray(
            np.stack([prob, alias.astype(np.float64), p_cell, p_cell[alias]], axis=1)))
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
        """World directions, their radiance ``(N, 3)`` and density per steradian: a pixel by
        Walker's alias method (O(1) per sample), then a point uniform in it."""
        n = len(u1)
        d, radiance, pdf = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
        h, w = self.shape
        _sample(self._alias_rec, self._flat, w, h, self._rows, self.to_world,
                np.ascontiguousarray(u1, np.float64), np.ascontiguousarray(u2, np.float64), d, radiance, pdf)
        return d, radiance, pdf


def _alias_table(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vose's alias table for the discrete distribution ``p`` (sums to 1)."""
    n = len(p)
    scaled = p * n
    prob = np.ones(n)
    alias = np.arange(n, dtype=np.int64)
    _vose(scaled, prob, alias)
    return prob, alias


@njit(cache=True, nogil=True)
def _vose(scaled, prob, alias):
    n = len(scaled)
    small = np.empty(n, np.int64)
    large = np.empty(n, np.int64)
    ns = nl = 0
    for i in range(n):
        if scaled[i] < 1.0:
            small[ns] = i
            ns += 1
        else:
            large[nl] = i
            nl += 1
    while ns > 0 and nl > 0:
        ns -= 1
        s = small[ns]
        g = large[nl - 1]
        prob[s] = scaled[s]
        alias[s] = g
        scaled[g] = (scaled[g] + scaled[s]) - 1.0
        if scaled[g] < 1.0:
            nl -= 1
            small[ns] = g
            ns += 1
    for k in range(nl):
        prob[large[k]] = 1.0
    for k in range(ns):
        prob[small[k]] = 1.0


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def sample_one(rec, flat, w, h, rows, rot, u1, u2, rad_out, k):
    """One dome sample: world direction ``(x, y, z)`` and density per steradian; radiance into
    ``rad_out[k]``. ``rec``: the alias records (prob, alias, p_cell, p_cell of the alias) per slot."""
    n_cells = w * rows
    x = u1 * n_cells
    i = min(int(x), n_cells - 1)
    f = x - i
    prob = rec[i, 0]
    if f < prob:
        cell, s, p = i, f / prob, rec[i, 2]
    else:
        cell, s, p = int(rec[i, 1]), (f - prob) / (1.0 - prob), rec[i, 3]
    row, col = cell // w, cell % w
    u = (col + 0.5 + min(max(s, 0.0), 1.0)) / w
    if u >= 1.0:
        u -= 1.0
    v = (row + u2) / rows
    dx, dy, dz, cl = uv_to_direction(u, v)
    wx = dx * rot[0, 0] + dy * rot[1, 0] + dz * rot[2, 0]
    wy = dx * rot[0, 1] + dy * rot[1, 1] + dz * rot[2, 1]
    wz = dx * rot[0, 2] + dy * rot[1, 2] + dz * rot[2, 2]
    bilinear(flat, w, h, u, v, rad_out, k)
    return wx, wy, wz, p * n_cells / (2.0 * np.pi * np.pi * max(cl, 1e-12))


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
def prefetch_alias(rec, w, rows, u1):
    """Prefetch the alias record :func:`sample_one` with ``u1`` will read."""
    prefetch(rec, 4 * min(int(u1 * (w * rows)), w * rows - 1))


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def prefetch_sample(rec, flat, w, h, rows, u1):
    """Prefetch the texels :func:`sample_one` with ``u1`` will read (its alias record is read now)."""
    n_cells = w * rows
    x = u1 * n_cells
    i = min(int(x), n_cells - 1)
    cell = i if x - i < rec[i, 0] else int(rec[i, 1])
    row, col = cell // w, cell % w                   # the sample lies between texel rows row, row + 1
    prefetch(flat, 3 * (row * w + col))
    prefetch(flat, 3 * (min(row + 1, h - 1) * w + col))


@njit(cache=True, nogil=True, error_model="numpy")
def _sample(rec, flat, w, h, rows, rot, u1, u2, d_out, rad_out, pdf_out):
    for k in range(len(u1)):
        d_out[k, 0], d_out[k, 1], d_out[k, 2], pdf_out[k] = sample_one(rec, flat, w, h, rows, rot, u1[k], u2[k],
                                                                       rad_out, k)


@njit(cache=True, nogil=True, error_model="numpy")
def _lookup(p_cell, flat, w, h, rows, rot, d, rad_out, pdf_out):
    for k in range(len(d)):
        pdf_out[k] = lookup_one(p_cell, flat, w, h, rows, rot, d[k, 0], d[k, 1], d[k, 2], rad_out, k)
