"""The lat-long environment of a DomeLight: lookup and importance sampling.

Orientation is UsdLux's (the OpenEXR lat-long convention): in the dome's frame, +Y
is the top pole; pixel column ``x`` is longitude ``pi - 2 pi (x + 0.5) / W`` and row
``y`` latitude ``pi/2 - pi (y + 0.5) / H``; latitude 0, longitude 0 is +Z and
longitude +pi/2 is +X:

    d = (cos(lat) sin(lon), sin(lat), cos(lat) cos(lon))

The map is piecewise constant per pixel (no filtering), so lookup and density agree
exactly. Sampling draws a pixel from the 2D distribution of luminance x sin(theta)
(a marginal CDF over rows, a conditional CDF per row; Pharr, Jakob & Humphreys,
PBRT 4th ed., 12.5), then a uniform point in it; the density per steradian is
``p_pixel W H / (2 pi^2 sin(theta))``. A small sun in the probe is therefore drawn
in proportion to its power, which keeps it from making fireflies.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])     # Rec.709 weights: only used to build the sampling density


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
        h, w, _ = rad.shape
        sin_theta = np.sin(np.pi * (np.arange(h) + 0.5) / h)
        weight = np.maximum(rad.astype(np.float64) @ LUMA, 0.0) * sin_theta[:, None]
        if not np.any(weight > 0):
            weight = np.broadcast_to(sin_theta[:, None], (h, w)).copy()
        row_sums = weight.sum(axis=1)
        object.__setattr__(self, "_row_cdf", _cdf(row_sums))
        col_cdf = np.stack([_cdf(r) for r in weight])
        object.__setattr__(self, "_col_cdf_flat", (col_cdf + np.arange(h)[:, None]).ravel())
        object.__setattr__(self, "_p_pixel", weight / weight.sum())

    @property
    def shape(self) -> tuple[int, int]:
        return self.radiance.shape[:2]

    def _pixel(self, d_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = d_world @ self.to_world.T                       # world -> dome frame
        h, w = self.shape
        lon = np.arctan2(d[:, 0], d[:, 2])
        lat = np.arcsin(np.clip(d[:, 1], -1.0, 1.0))
        x = np.clip(((np.pi - lon) / (2.0 * np.pi) * w).astype(np.int64), 0, w - 1)
        y = np.clip(((0.5 * np.pi - lat) / np.pi * h).astype(np.int64), 0, h - 1)
        return y, x, np.cos(lat)

    def eval(self, d_world: np.ndarray) -> np.ndarray:
        """Radiance arriving from world directions ``d_world`` (pointing away from the scene), ``(N, 3)``."""
        y, x, _ = self._pixel(d_world)
        return self.radiance[y, x].astype(np.float64)

    def pdf(self, d_world: np.ndarray) -> np.ndarray:
        """Density per steradian of :meth:`sample` producing ``d_world``."""
        y, x, sin_theta = self._pixel(d_world)
        h, w = self.shape
        return self._p_pixel[y, x] * (w * h) / (2.0 * np.pi ** 2 * np.maximum(sin_theta, 1e-12))

    def sample(self, u1: np.ndarray, u2: np.ndarray):
        """World directions, their radiance ``(N, 3)`` and density per steradian."""
        h, w = self.shape
        y = np.minimum(np.searchsorted(self._row_cdf, u1, side="right") - 1, h - 1)
        y = np.maximum(y, 0)
        lo, hi = self._row_cdf[y], self._row_cdf[y + 1]
        v = (y + np.clip((u1 - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)) / h
        # Every row's CDF lies in [0, 1]; offset by the row number they form one sorted array.
        flat = self._col_cdf_flat
        idx = np.searchsorted(flat, y + u2, side="right") - 1
        x = np.clip(idx - y * (w + 1), 0, w - 1)
        base = y * (w + 1) + x
        lo, hi = flat[base] - y, flat[base + 1] - y
        u = (x + np.clip((u2 - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)) / w
        lon, lat = np.pi - 2.0 * np.pi * u, 0.5 * np.pi - np.pi * v
        d = np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1)
        sin_theta = np.maximum(np.cos(lat), 1e-12)
        pdf = self._p_pixel[y, x] * (w * h) / (2.0 * np.pi ** 2 * sin_theta)
        return d @ self.to_world, self.radiance[y, x].astype(np.float64), pdf


def _cdf(weights: np.ndarray) -> np.ndarray:
    """A CDF with a leading 0 and a trailing 1; all-zero weights give a uniform one."""
    total = weights.sum()
    if total <= 0:
        weights = np.ones_like(weights)
        total = weights.sum()
    cdf = np.concatenate([[0.0], np.cumsum(weights) / total])
    cdf[-1] = 1.0
    return cdf
