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
