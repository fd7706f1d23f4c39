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


def permutation_words(perms: np.ndarray) -> np.ndarray:
    """``(3,)`` uint64: permutation ``p`` (of :data:`PERMUTATIONS`) as the byte ``p % 8`` of word
    ``p // 8``, its image of digit ``d`` in bits ``2d, 2d + 1``: a digit's permutation without a
    table gather (:func:`_permuted_digit`)."""
    words = np.zeros(3, dtype=np.uint64)
    for p, perm in enumerate(perms):
        byte = sum(int(v) << (2 * d) for d, v in enumerate(perm))
        words[p // 8] |= np.uint64(byte << (8 * (p % 8)))
    return words


_PERM_WORDS = permutation_words(PERMUTATIONS)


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


def pascal_bytes(c: np.ndarray) -> np.ndarray:
    """``(4, 256)`` uint32: entry ``[b, x]`` is dimension 1's matrix times the byte ``x`` at index
    bits ``8b .. 8b + 7`` (the XOR of the columns of its set bits), so the product with a 32-bit
    index is four lookups instead of a loop over its bits."""
    out = np.zeros((4, 256), dtype=np.uint32)
    for b in range(4):
        for x in range(256):
            v = 0
            for j in range(8):
                if (x >> j) & 1:
                    v ^= int(c[1, 8 * b + j])
            out[b, x] = v
    return out


_PASCAL = pascal_bytes(_C)


@njit(cache=True, nogil=True, inline="always")
def _pascal(tab, a):
    """Dimension 1 (the Pascal matrix) of the index ``a``'s low 32 bits, by :func:`pascal_bytes`."""
    m = np.uint64(255)
    return np.uint64(tab[0, a & m] ^ tab[1, (a >> np.uint64(8)) & m] ^ tab[2, (a >> np.uint64(16)) & m]
                     ^ tab[3, (a >> np.uint64(24)) & m])


@njit(cache=True, nogil=True, inline="always")
def _spread16(v):
    """The 16 low bits of ``v`` moved to the even bit positions (the classic magic-number spread)."""
    v = v & np.uint64(0xFFFF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x00FF00FF)
    v = (v | (v << np.uint64(4))) & np.uint64(0x0F0F0F0F)
    v = (v | (v << np.uint64(2))) & np.uint64(0x33333333)
    return (v | (v << np.uint64(1))) & np.uint64(0x55555555)


@njit(cache=True, nogil=True, inline="always")
def _morton2(x, y):
    """Bits of x at even positions, bits of y at odd ones (x, y < 2^16)."""
    return _spread16(x) | (_spread16(y) << np.uint64(1))


@njit(cache=True, nogil=True, inline="always")
def _pair_key(seed_key, pair):
    return _mix64(seed_key ^ (np.uint64(pair + 1) * np.uint64(0x9E3779B97F4A7C15)))


@njit(cache=True, nogil=True, inline="always")
def _scramble(index, pair_key):
    """The pair's Owen-scramble seeds: index bits above 32 (a pixel's block lies below them) pick
    them, so pixels 2^32 points apart get different points although 32-bit matrices ignore those bits."""
    return _mix64(pair_key + np.uint64(0x9E3779B97F4A7C15) * (np.uint64(1) + (index >> np.uint64(32))))


@njit(cache=True, nogil=True, inline="always")
def _coordinate(index, scramble, comp, tab):
    """Coordinate ``comp`` (0 or 1) of the pair's point at the shuffled ``index``, scrambled, in [0, 1)."""
    if comp == 0:
        bits = _reverse32(index)                        # dimension 0's matrix is the bit reversal
        seed = scramble
    else:
        bits = _pascal(tab, index)
        seed = scramble >> np.uint64(32)
    return owen_scramble(bits, seed) * (1.0 / 4294967296.0)


@njit(cache=True, nogil=True, inline="always")
def _permuted_digit(w0, w1, w2, x, digit):
    """``PERMUTATIONS[x % 24, digit]`` from the words ``w`` of :func:`permutation_words` (as
    scalars: loads from an array the loop also stores to are not hoisted). ``x < 2^40``: its
    quotient by 24 is exact in float64, so the remainder is; no integer division, no gather."""
    p = x - np.uint64(24) * np.uint64(np.floor(np.float64(x) / 24.0))
    q = p >> np.uint64(3)
    word = w0 if q == np.uint64(0) else (w1 if q == np.uint64(1) else w2)
    return (word >> (((p & np.uint64(7)) << np.uint64(3)) + (digit << np.uint64(1)))) & np.uint64(3)


@njit(cache=True, nogil=True, error_model="numpy")
def _shuffled_indices(morton, log2_spp, n_digits, pair_key, words, index):
    """pbrt-v4's ``GetSampleIndex`` of every Morton index into ``index``: each base-4 digit
    permuted by one of the 24 permutations (``words``: :func:`permutation_words`), picked by a
    hash of the digits above it. A digit of the sample number takes only the 8 permutations
    that keep {0, 1} and {2, 3} together (its two bits flipped, the low one by a hash of the
    high one), so every 2^k-sample prefix of a pixel is an aligned block of the sequence: a
    net. Digit by digit over all the indices: loops over paths without a branch or a table
    gather inside."""
    odd = log2_spp & 1
    n = len(morton)
    w0, w1, w2 = words[0], words[1], words[2]
    for k in range(n):
        index[k] = np.uint64(0)
    for i in range(n_digits - 1, odd - 1, -1):
        shift = np.uint64(2 * i - odd)
        if 2 * i - odd + 2 <= log2_spp:                    # a digit of the sample number
            for k in range(n):
                digit = (morton[k] >> shift) & np.uint64(3)
                h = _mix64((morton[k] >> (shift + np.uint64(2))) ^ pair_key)
                hi = digit >> np.uint64(1)
                lo = (digit ^ (h >> (np.uint64(1) + hi))) & np.uint64(1)
                index[k] |= ((((hi ^ h) & np.uint64(1)) << np.uint64(1)) | lo) << shift
        else:
            for k in range(n):
                digit = (morton[k] >> shift) & np.uint64(3)
                h = _mix64((morton[k] >> (shift + np.uint64(2))) ^ pair_key)
                index[k] |= _permuted_digit(w0, w1, w2, h >> np.uint64(24), digit) << shift
    if odd:
        for k in range(n):
            bit = morton[k] & np.uint64(1)
            index[k] |= bit ^ (_mix64((morton[k] >> np.uint64(1)) ^ pair_key) & np.uint64(1))


@njit(cache=True, nogil=True, error_model="numpy")
def _zsobol_columns(seed_key, path, spp, width, log2_spp, n_digits, dim0, cols, tab, words, out):
    """``out[i, c] = dimension dim0 + c`` of path ``path[i]`` (``pixel * spp + sample``) for every
    ``c`` of ``cols`` (increasing); other columns untouched. A pair's shuffled indices are
    computed once for its two coordinates, pair by pair over all paths."""
    n = len(path)
    morton = np.empty(n, np.uint64)
    index = np.empty(n, np.uint64)
    scramble = np.empty(n, np.uint64)
    for i in range(n):
        pixel, sample = path[i] // spp, path[i] % spp
        morton[i] = (_morton2(np.uint64(pixel % width), np.uint64(pixel // width)) << np.uint64(log2_spp)) | sample
    q = 0
    while q < len(cols):
        pair = (dim0 + cols[q]) // 2
        key = _pair_key(seed_key, pair)
        _shuffled_indices(morton, log2_spp, n_digits, key, words, index)
        for i in range(n):
            scramble[i] = _scramble(index[i], key)
        while q < len(cols) and (dim0 + cols[q]) // 2 == pair:
            col, comp = cols[q], dim0 + cols[q] - 2 * pair
            for i in range(n):
                out[i, col] = _coordinate(index[i], scramble[i], comp, tab)
            q += 1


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
    out = np.empty((len(pixel), k))
    path = np.asarray(pixel, np.uint64) * np.uint64(spp) + np.asarray(sample, np.uint64)
    zsobol_columns(seed, path, width, height, spp, dim0, np.arange(k), out)
    return out


def zsobol_columns(seed: int, path: np.ndarray, width: int, height: int, spp: int, dim0: int,
                   cols: np.ndarray, out: np.ndarray) -> None:
    """Fills ``out[:, c]`` with dimension ``dim0 + c`` of the paths ``path`` (uint64,
    ``pixel * spp + sample``) for every column ``c`` of ``cols`` (increasing): the values of
    :func:`zsobol`, in one pass, into an ``(N, K)`` float64 array."""
    log2_spp, n_digits = layout(width, height, spp)
    _zsobol_columns(_seed_key(seed), np.ascontiguousarray(path, np.uint64), np.uint64(spp), np.uint64(width),
                    log2_spp, n_digits, int(dim0), np.ascontiguousarray(cols, np.int64), _PASCAL, _PERM_WORDS, out)


def _seed_key(seed: int) -> np.uint64:
    return np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF) ^ np.uint64(0x5A0B01)
