"""The ZSobol sample stream: nets before and after scrambling, uniform scrambled points,
determinism, and values that do not depend on how the samples are asked for."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from usd_brdf.render import rng
from usd_brdf.render.path import bounce_columns, bounce_uniforms
from usd_brdf.render.sobol import pascal_bytes, sobol_matrices, zsobol


def _is_net(points: np.ndarray) -> bool:
    """Every elementary interval of area 1/n holds exactly one of the n = 2^m points."""
    n = len(points)
    m = n.bit_length() - 1
    assert n == 1 << m
    for a in range(m + 1):
        cells = np.floor(points[:, 0] * (1 << a)).astype(np.int64) * (1 << (m - a)) + \
            np.floor(points[:, 1] * (1 << (m - a))).astype(np.int64)
        if len(np.unique(cells)) != n:
            return False
    return True


def _unscrambled(index: np.ndarray) -> np.ndarray:
    c = sobol_matrices()
    out = np.zeros((len(index), 2))
    for d in range(2):
        v = np.zeros(len(index), np.uint64)
        for j in range(32):
            bit = (index >> np.uint64(j)) & np.uint64(1)
            v ^= np.where(bit == 1, np.uint64(c[d, j]), np.uint64(0))
        out[:, d] = v / 2.0 ** 32
    return out


def test_the_generator_matrices_give_02_nets_in_every_aligned_block():
    for m in range(0, 11):
        for block in (0, 1, 5, 37):
            index = np.arange(block << m, (block + 1) << m, dtype=np.uint64)
            assert _is_net(_unscrambled(index)), (m, block)
    # and an unaligned block of 4 is not stratified in x (the property is not vacuous)
    assert not _is_net(_unscrambled(np.arange(1, 5, dtype=np.uint64)))


@pytest.mark.parametrize("spp", [32, 64])
def test_every_power_of_two_prefix_of_a_pixel_is_a_net_in_every_pair(spp):
    w, h = 7, 5                                   # not powers of two
    pixel = np.repeat(np.arange(w * h), spp)
    sample = np.tile(np.arange(spp), w * h)
    u = zsobol(11, pixel, sample, w, h, spp, 0, 8).reshape(w * h, spp, 8)
    for pair in range(4):
        for p in range(w * h):
            for k in range(spp.bit_length()):
                prefix = u[p, :1 << k, 2 * pair:2 * pair + 2]
                assert _is_net(prefix), (pair, p, k)


def test_pixels_do_not_share_points():
    spp = 8
    pixel = np.repeat(np.arange(64), spp)
    u = zsobol(0, pixel, np.tile(np.arange(spp), 64), 8, 8, spp, 2, 2)
    assert len(np.unique(u[:, 0])) == len(u)


def test_a_scrambled_point_is_uniform_over_seeds():
    """Sample 3 of one pixel, over 4096 seeds: chi-squared on an 8 x 8 grid, for two pairs."""
    n = 4096
    for dim0 in (0, 10):
        u = np.concatenate([zsobol(s, np.array([21]), np.array([3]), 16, 16, 16, dim0, 2) for s in range(n)])
        counts = np.histogram2d(u[:, 0], u[:, 1], bins=8, range=[[0, 1], [0, 1]])[0].ravel()
        p = stats.chisquare(counts).pvalue
        assert p > 1e-4, (dim0, p)
        assert 0.0 <= u.min() and u.max() < 1.0


def test_pairs_are_decorrelated():
    """Two different pairs of one pixel's samples are not the same points (independent scrambles)."""
    spp = 64
    u = zsobol(3, np.zeros(spp, np.int64), np.arange(spp), 4, 4, spp, 0, 8)
    for a in range(4):
        for b in range(a + 1, 4):
            r = np.corrcoef(u[:, 2 * a], u[:, 2 * b])[0, 1]
            assert abs(r) < 0.5
            assert not np.array_equal(np.sort(u[:, 2 * a]), np.sort(u[:, 2 * b]))


def test_the_stream_is_deterministic_per_seed_and_differs_between_seeds():
    stream = rng.stream("zsobol", 7, 32, 24, 16)
    path = np.arange(32 * 24 * 16, dtype=np.uint64)[::7]
    a = stream.uniforms(path, 2, 24)
    assert np.array_equal(a, rng.stream("zsobol", 7, 32, 24, 16).uniforms(path, 2, 24))
    assert not np.array_equal(a, rng.stream("zsobol", 8, 32, 24, 16).uniforms(path, 2, 24))


def test_a_value_depends_only_on_its_coordinates():
    """Whatever the batch (order, subset, chunk of samples) or the dimensions asked together,
    sample i of pixel p in dimension d is the same number: renders are stable under chunking."""
    spp = 12
    stream = rng.stream("zsobol", 5, 20, 10, spp)
    path = np.arange(20 * 10 * spp, dtype=np.uint64)
    full = stream.uniforms(path, 0, 26)
    order = np.random.default_rng(0).permutation(len(path))[:500]
    assert np.array_equal(stream.uniforms(path[order], 0, 26), full[order])
    chunk = path.reshape(200, spp)[:, 4:8].ravel()             # samples 4..7 of every pixel
    assert np.array_equal(stream.uniforms(chunk, 0, 26), full.reshape(200, spp, 26)[:, 4:8].reshape(-1, 26))
    for dim0, k in ((3, 1), (7, 5), (20, 6)):                  # odd and even starts
        assert np.array_equal(stream.uniforms(path, dim0, k), full[:, dim0:dim0 + k])


def test_the_byte_tables_give_the_pascal_matrix_product():
    """Four byte lookups are dimension 1's matrix times the index's low 32 bits (bit by bit)."""
    tab = pascal_bytes(sobol_matrices())
    index = np.random.default_rng(4).integers(0, 2 ** 63, 2000, dtype=np.uint64)
    index[:3] = [0, 1, 2 ** 32 - 1]
    looked_up = np.zeros(len(index), np.uint64)
    for b in range(4):
        looked_up ^= tab[b, (index >> np.uint64(8 * b)) & np.uint64(255)].astype(np.uint64)
    expected = _unscrambled(index & np.uint64(0xFFFFFFFF))[:, 1] * 2.0 ** 32
    assert np.array_equal(looked_up.astype(np.float64), expected)


@pytest.mark.parametrize("sampler", ["zsobol", "independent"])
def test_a_bounce_fills_its_columns_with_the_streams_values(sampler):
    """The one-pass fill of a bounce's dimensions gives each column the value asked alone."""
    spp = 16
    stream = rng.stream(sampler, 2, 12, 9, spp)
    path = np.random.default_rng(1).permutation(12 * 9 * spp).astype(np.uint64)[:700]
    for depth, candidates in ((0, 2), (3, 0), (5, 4)):
        u = bounce_uniforms(stream, path, depth, candidates)
        cols = bounce_columns(candidates)
        for c in range(rng.DIMS_PER_BOUNCE):
            expected = stream.uniforms(path, rng.bounce_dim(depth, c), 1)[:, 0] if c in cols else 0.0
            assert np.array_equal(u[:, c], np.broadcast_to(expected, len(path))), (depth, candidates, c)
    out = np.full((len(path), 3), -1.0)                  # columns not asked for are left alone
    stream.columns(path, 41, np.array([0, 2]), out)
    assert np.array_equal(out[:, [0, 2]], stream.uniforms(path, 41, 3)[:, [0, 2]])
    assert np.all(out[:, 1] == -1.0)


def test_the_independent_stream_is_the_counter_hash():
    stream = rng.stream("independent", 9, 8, 8, 4)
    path = np.arange(256, dtype=np.uint64)
    assert np.array_equal(stream.uniforms(path, 3, 2)[:, 1], rng.uniform(9, path, 4))


def test_bad_sampler_and_resolution_are_refused():
    with pytest.raises(ValueError, match="unknown sampler"):
        rng.stream("sobol", 0, 8, 8, 4)
    with pytest.raises(ValueError, match="zsobol"):
        rng.stream("zsobol", 0, 70000, 8, 4)
