"""Counter-based random numbers: every sample is a pure function of its coordinates.

``uniform(seed, path, dim)`` hashes (seed, path index, dimension) to a float in
[0, 1) with a SplitMix64-style finaliser (Steele et al., "Fast splittable
pseudorandom number generators", OOPSLA 2014). A path's index is
``pixel * spp + sample``, and each bounce uses its own block of dimensions, so a
pixel's image does not depend on how paths are chunked across threads or Dask
workers: the render for a given seed is the same with 1 worker or 20.
"""

from __future__ import annotations

import numpy as np
from numba import njit

DIMS_PER_BOUNCE = 8         # light choice, light sample (2), BSDF lobe, BSDF sample (2), roulette, spare
CAMERA_DIMS = 2             # pixel jitter; bounce b starts at CAMERA_DIMS + b * DIMS_PER_BOUNCE

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_DIM = np.uint64(0xD1B54A32D192ED03)


def _mix(x: np.ndarray) -> np.ndarray:
    x = x ^ (x >> np.uint64(30))
    x = x * _M1
    x = x ^ (x >> np.uint64(27))
    x = x * _M2
    return x ^ (x >> np.uint64(31))


def uniform(seed: int, path: np.ndarray, dim: int) -> np.ndarray:
    """Floats in [0, 1), one per path index, for dimension ``dim`` (53-bit resolution)."""
    with np.errstate(over="ignore"):
        key = _mix(np.uint64(seed & 0xFFFFFFFFFFFFFFFF) * _GOLDEN + np.uint64(dim) * _DIM)
        x = _mix(path.astype(np.uint64) * _GOLDEN ^ key)
    return (x >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def bounce_dim(bounce: int, k: int) -> int:
    """The dimension of the ``k``-th number used at ``bounce`` (0 = the camera ray's hit)."""
    return CAMERA_DIMS + bounce * DIMS_PER_BOUNCE + k


@njit(cache=True, nogil=True)
def _uniforms(key_seed, path, dim0, k, out):
    m1, m2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
    golden, dim_mul = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xD1B54A32D192ED03)
    s30, s27, s31, s11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
    scale = 1.0 / 9007199254740992.0
    for j in range(k):
        x = key_seed * golden + np.uint64(dim0 + j) * dim_mul
        x = (x ^ (x >> s30)) * m1
        x = (x ^ (x >> s27)) * m2
        key = x ^ (x >> s31)
        for i in range(len(path)):
            y = (path[i] * golden) ^ key
            y = (y ^ (y >> s30)) * m1
            y = (y ^ (y >> s27)) * m2
            y = y ^ (y >> s31)
            out[i, j] = (y >> s11) * scale


def uniforms(seed: int, path: np.ndarray, dim0: int, k: int) -> np.ndarray:
    """``(N, k)``: ``uniform(seed, path, dim0 + j)`` for j < k, in one compiled pass (same values)."""
    out = np.empty((len(path), k))
    _uniforms(np.uint64(seed & 0xFFFFFFFFFFFFFFFF), path.astype(np.uint64), dim0, k, out)
    return out
