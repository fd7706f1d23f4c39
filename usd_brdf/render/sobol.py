"""A low-discrepancy sample stream: Owen-scrambled Sobol' points in Morton (Z) order.

The construction is pbrt-v4's ``ZSobolSampler`` (Ahmed and Wonka, "Screen-space
blue-noise diffusion of Monte Carlo sampling error via hierarchical ordering of
pixels", SIGGRAPH Asia 2020; Pharr, Jakob and Humphreys, *PBR* 4th ed., 8.7.7):

* the global index of sample ``i`` of pixel ``(x, y)`` is
  ``morton(x, y) * 2^m + i`` with ``2^m >= spp`` (``m = ceil(log2 spp)``), so the
  samples of a pixel are one block of ``2^m`` consecutive points of the sequence,
  and neighbouring pixels hold neighbouring blocks;
* for every pair of dimensions, that index is shuffled by a random permutation of each
  of its base-4 digits, chosen by a hash of the digits above it (and of the pair and
  seed): each pixel still receives one whole block of the sequence, but which block,
  and in which order, is decorrelated between pixels and between pairs. The digits of
  the sample number (below ``2^m``) take only the permutations that keep the binary
  structure (one of 8; pbrt-v4 draws from all 24), so the first ``2^k`` samples of a
  pixel, for every k, are an aligned block: a net, as progressive renders need;
* the pair's two coordinates are Sobol' dimensions 0 (van der Corput) and 1 (the Pascal
  matrix mod 2), the 2D (0, 2)-sequence; every block of ``2^k`` points aligned at a
  multiple of ``2^k`` is a (0, k, 2)-net: each elementary interval of area ``2^-k``
  holds exactly one point;
* each coordinate is Owen-scrambled by Vegdahl's hash-based nested uniform scramble
  (the ``FastOwenScrambler`` of pbrt-v4), seeded per pair and per coordinate: a scramble
  keeps the nets and makes every single point uniform in [0, 1)^2.

Dimensions come in pairs ``(2j, 2j + 1)``: the 2D sample of a strategy (a pixel
position, a light sample, a BSDF sample) must sit on an even dimension to be
stratified jointly (:mod:`.rng` lays its dimensions out so). Values are multiples of
2^-32 in [0, 1). Index bits above the 32 the matrices use (beyond 4096 x 4096 pixels at
256 spp) select the scramble, so no two pixels share points. A sample is a pure function
of (seed, pixel, sample index, spp, resolution, dimension): the image does not depend on
how samples are chunked.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MAX_RESOLUTION = 1 << 16       # Morton codes of 16 bits per axis
MAX_SPP = 1 << 32               # a pixel's samples are one block of the 32-bit sequence

# The 24 permutations of {0, 1, 2, 3} (pbrt-v4's table, in its order).
PERMUTATIONS = np.array([
    [0, 1, 2, 3], [0, 1, 3, 2], [0, 2, 1, 3], [0, 2, 3, 1], [0, 3, 2, 1], [0, 3, 1, 2],
    [1, 0, 2, 3], [1, 0, 3, 2], [1, 2, 0, 3], [1, 2, 3, 0], [1, 3, 2, 0], [1, 3, 0, 2],
    [2, 1, 0, 3], [2, 1, 3, 0], [2, 0, 1, 3], [2, 0, 3, 1], [2, 3, 0, 1], [2, 3, 1, 0],
    [3, 1, 2, 0], [3, 1, 0, 2], [3, 2, 1, 0], [3, 2, 0, 1], [3, 0, 2, 1], [3, 0, 1, 2]], dtype=np.int64)


def sobol_matrices() -> np.ndarray:
    """``(2, 32)`` uint32 generator matrices of Sobol' dimensions 0 and 1, one column per
    index bit (bit 31 the most significant output bit): the identity (van der Corput)
    and the Pascal matrix mod 2 (direction numbers m_k = m_{k-1} xor 2 m_{k-1}, m_1 = 1)."""
    c = np.zeros((2, 32), dtype=np.uint64)
    m = 1
    for j in range(32):
        c[0, j] = 1 << (31 - j)
        c[1, j] = (m << (31 - j)) & 0xFFFFFFFF
        m ^= m << 1
    return c.astype(np.uint32)


_C = sobol_matrices()


@njit(cache=True, nogil=True, inline="always")
def _mix64(x):
    """SplitMix64's finaliser (the hash of :mod:`.rng`)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True, nogil=True, inline="always")
def _reverse32(v):
    v = ((v >> np.uint64(1)) & np.uint64(0x55555555)) | ((v & np.uint64(0x55555555)) << np.uint64(1))
    v = ((v >> np.uint64(2)) & np.uint64(0x33333333)) | ((v & np.uint64(0x33333333)) << np.uint64(2))
    v = ((v >> np.uint64(4)) & np.uint64(0x0F0F0F0F)) | ((v & np.uint64(0x0F0F0F0F)) << np.uint64(4))
    v = ((v >> np.uint64(8)) & np.uint64(0x00FF00FF)) | ((v & np.uint64(0x00FF00FF)) << np.uint64(8))
    return ((v >> np.uint64(16)) | (v << np.uint64(16))) & np.uint64(0xFFFFFFFF)


@njit(cache=True, nogil=True, inline="always")
def owen_scramble(v, seed):
    """Nested uniform (Owen) scramble of the 32-bit fraction ``v`` by a hash (Vegdahl 2021):
    on the bit-reversed value, every step flips bit b by a function of the bits below it
    only, i.e. of the digits above it in the fraction."""
    mask = np.uint64(0xFFFFFFFF)
    seed = seed & mask
    v = _reverse32(v & mask)
    v = (v ^ (v * np.uint64(0x3D20ADEA))) & mask
    v = (v + seed) & mask
    v = (v * ((seed >> np.uint64(16)) | np.uint64(1))) & mask
    v = (v ^ (v * np.uint64(0x05526C56))) & mask
    v = (v ^ (v * np.uint64(0x53A22864))) & mask
    return _reverse32(v)


@njit(cache=True, nogil=True, inline="always")
def _sobol_bits(c, dim, a):
    v = np.uint64(0)
    j = 0
    while a != np.uint64(0):
        if a & np.uint64(1):
            v ^= np.uint64(c[dim, j])
        a >>= np.uint64(1)
        j += 1
    return v


@njit(cache=True, nogil=True, inline="always")
def _morton2(x, y):
    """Bits of x at even positions, bits of y at odd ones (x, y < 2^16)."""
    out = np.uint64(0)
    for b in range(16):
        out |= ((x >> np.uint64(b)) & np.uint64(1)) << np.uint64(2 * b)
        out |= ((y >> np.uint64(b)) & np.uint64(1)) << np.uint64(2 * b + 1)
    return out


@njit(cache=True, nogil=True, inline="always")
def _shuffled_index(morton, log2_spp, n_digits, pair_key, perms):
    """pbrt-v4's ``GetSampleIndex``: every base-4 digit of the Morton index permuted by one
    of the 24 permutations, picked by a hash of the digits above it."""
    odd = log2_spp & 1
    index = np.uint64(0)
    for i in range(n_digits - 1, odd - 1, -1):
        shift = np.uint64(2 * i - odd)
        digit = (morton >> shift) & np.uint64(3)
        higher = morton >> (shift + np.uint64(2))
        h = _mix64(higher ^ pair_key)
        if 2 * i - odd + 2 <= log2_spp:
            # A digit of the sample number: only the 8 permutations that keep {0, 1} and {2, 3}
            # together (its two bits flipped, the low one by a hash of the high one), so
            # every 2^k-sample prefix of a pixel is an aligned block of the sequence: a net.
            hi = digit >> np.uint64(1)
            lo = (digit ^ (h >> (np.uint64(1) + hi))) & np.uint64(1)
            index |= ((((hi ^ h) & np.uint64(1)) << np.uint64(1)) | lo) << shift
        else:
            p = (h >> np.uint64(24)) % np.uint64(24)
            index |= np.uint64(perms[p, digit]) << shift
    if odd:
        bit = morton & np.uint64(1)
        index |= bit ^ (_mix64((morton >> np.uint64(1)) ^ pair_key) & np.uint64(1))
    return index


@njit(cache=True, nogil=True, error_model="numpy")
def _zsobol(seed_key, pixel, sample, width, log2_spp, n_digits, dim0, k, c, perms, out):
    scale = 1.0 / 4294967296.0
    golden = np.uint64(0x9E3779B97F4A7C15)
    low32 = np.uint64(0xFFFFFFFF)
    pair0 = dim0 // 2
    keys = np.empty((dim0 + k + 1) // 2 - pair0, np.uint64)          # per pair: independent of the pixel
    for q in range(len(keys)):
        keys[q] = _mix64(seed_key ^ (np.uint64(pair0 + q + 1) * golden))
    for i in range(len(pixel)):
        px = np.uint64(pixel[i] % width)
        py = np.uint64(pixel[i] // width)
        morton = (_morton2(px, py) << np.uint64(log2_spp)) | np.uint64(sample[i])
        j = 0
        while j < k:
            dim = dim0 + j
            pair = dim // 2
            pair_key = keys[pair - pair0]
            index = _shuffled_index(morton, log2_spp, n_digits, pair_key, perms)
            # Index bits above 32 (a pixel's block lies below them) pick the scramble: pixels
            # 2^32 points apart get different points although 32-bit matrices ignore those bits.
            scramble = _mix64(pair_key + golden * (np.uint64(1) + (index >> np.uint64(32))))
            comp = dim - 2 * pair
            while comp < 2 and j < k:
                if comp == 0 and index <= low32:
                    bits = _reverse32(index)                 # dimension 0's matrix is the bit reversal
                else:
                    bits = _sobol_bits(c, comp, index)
                seed = scramble if comp == 0 else scramble >> np.uint64(32)
                out[i, j] = owen_scramble(bits, seed) * scale
                comp += 1
                j += 1


def layout(width: int, height: int, spp: int) -> tuple[int, int]:
    """``(log2_spp, n_digits)``: the sample bits and the base-4 digits of the Morton index."""
    log2_spp = max(int(spp) - 1, 0).bit_length()
    log2_res = max(max(int(width), int(height)) - 1, 0).bit_length()
    if max(width, height) > MAX_RESOLUTION or spp > MAX_SPP:
        raise ValueError(f"zsobol sampler: {width}x{height} at {spp} spp is beyond "
                         f"{MAX_RESOLUTION} pixels a side or {MAX_SPP} spp")
    return log2_spp, log2_res + (log2_spp + 1) // 2


def zsobol(seed: int, pixel: np.ndarray, sample: np.ndarray, width: int, height: int, spp: int,
           dim0: int, k: int) -> np.ndarray:
    """``(N, k)`` sample values of dimensions ``dim0 .. dim0 + k - 1`` for the samples
    ``sample`` (< ``spp``) of the pixels ``pixel`` (row-major index, ``y * width + x``)."""
    log2_spp, n_digits = layout(width, height, spp)
    out = np.empty((len(pixel), k))
    seed_key = np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF) ^ np.uint64(0x5A0B01)
    _zsobol(seed_key, np.ascontiguousarray(pixel, np.int64), np.ascontiguousarray(sample, np.int64), int(width),
            log2_spp, n_digits, int(dim0), int(k), _C, PERMUTATIONS, out)
    return out
