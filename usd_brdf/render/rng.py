"""Sample streams: every sample value is a pure function of its coordinates.

Two streams give a path's numbers (:func:`stream`, chosen by ``RenderSettings.sampler``):

* ``zsobol`` (:mod:`.sobol`): Owen-scrambled Sobol' points in Morton order, pbrt-v4's
  ZSobolSampler; stratified in every pair of dimensions ``(2j, 2j + 1)``;
* ``independent``: a hash per number, as below.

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

from .sobol import layout, zsobol, zsobol_columns

DIMS_PER_BOUNCE = 24
CAMERA_DIMS = 2             # pixel jitter (a 2D pair); bounce b starts at CAMERA_DIMS + b * DIMS_PER_BOUNCE
# The numbers of a bounce, as offsets from bounce_dim(b, 0). 2D samples start on an even
# offset, so a low-discrepancy stream stratifies them jointly.
LIGHT_SAMPLE = 0            # (2) the point on the chosen light
BSDF_SAMPLE = 2             # (2) the direction within the chosen lobe
LIGHT_CHOICE = 4            # which light
LOBE_CHOICE = 5             # which BSDF lobe
ROULETTE = 6                # Russian roulette
RIS_SELECT = 7              # which candidate the resampled dome estimator keeps
RIS_LIGHT = 8               # (2 each) dome candidates 1..3 (candidate 0 is LIGHT_SAMPLE)
RIS_BSDF = 14               # (2 each) BSDF candidates 1..3 (candidate 0 is the continuation)
RIS_LOBE = 20               # lobe choices of BSDF candidates 1..3; 23 is spare
MAX_CANDIDATES = 4          # per strategy
SAMPLERS = ("zsobol", "independent")


@njit(cache=True, nogil=True, inline="always")
def dome_sample_dim(c):
    """The offset within a bounce of dome candidate ``c``'s 2D sample: LIGHT_SAMPLE for
    candidate 0, then RIS_LIGHT, two dimensions each (Python and compiled callers alike)."""
    return LIGHT_SAMPLE if c == 0 else RIS_LIGHT + 2 * (c - 1)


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


class IndependentStream:
    """The hash stream: ``uniforms(path, dim0, k)`` with ``path = pixel * spp + sample``."""

    def __init__(self, seed: int, spp: int):
        self.seed, self.spp = int(seed), int(spp)

    def uniforms(self, path: np.ndarray, dim0: int, k: int) -> np.ndarray:
        return uniforms(self.seed, path, dim0, k)

    def columns(self, path: np.ndarray, dim0: int, cols: np.ndarray, out: np.ndarray) -> None:
        """``out[:, c] = uniform(seed, path, dim0 + c)`` for every ``c`` of ``cols``."""
        path = np.asarray(path, dtype=np.uint64)
        for c in cols:
            _uniforms(np.uint64(self.seed & 0xFFFFFFFFFFFFFFFF), path, dim0 + int(c), 1, out[:, c:c + 1])


class ZSobolStream:
    """The Morton-ordered Owen-scrambled Sobol' stream (:func:`.sobol.zsobol`) of a
    ``width x height`` image at ``spp``; same interface as :class:`IndependentStream`."""

    def __init__(self, seed: int, width: int, height: int, spp: int):
        layout(width, height, spp)                        # refuse a resolution it cannot index
        self.seed, self.width, self.height, self.spp = int(seed), int(width), int(height), int(spp)

    def uniforms(self, path: np.ndarray, dim0: int, k: int) -> np.ndarray:
        path = np.asarray(path, dtype=np.uint64)
        spp = np.uint64(self.spp)
        return zsobol(self.seed, (path // spp).astype(np.int64), (path % spp).astype(np.int64),
                      self.width, self.height, self.spp, dim0, k)

    def columns(self, path: np.ndarray, dim0: int, cols: np.ndarray, out: np.ndarray) -> None:
        """``out[:, c]`` = dimension ``dim0 + c`` for every ``c`` of ``cols`` (increasing), in one
        compiled pass (:func:`.sobol.zsobol_columns`; the values of :meth:`uniforms`)."""
        zsobol_columns(self.seed, path, self.width, self.height, self.spp, dim0, cols, out)


def stream(sampler: str, seed: int, width: int, height: int, spp: int):
    """The sample stream named ``sampler`` (one of :data:`SAMPLERS`) for a render."""
    if sampler == "zsobol":
        return ZSobolStream(seed, width, height, spp)
    if sampler == "independent":
        return IndependentStream(seed, spp)
    raise ValueError(f"unknown sampler {sampler!r}: expected one of {', '.join(SAMPLERS)}")
