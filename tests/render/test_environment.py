"""The lat-long environment: the convention (rows at the poles, columns at texel centres)
matches Mitsuba 3's envmap value for value; the sampling density integrates to one,
is what the sampler draws (chi-squared over its cells), agrees with pdf() and eval(),
and E[L / pdf] is the integral of L over the sphere; the sampler is monotone in each
coordinate, so stratified points stay stratified on the map (the sun included)."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf import latlong
from usd_brdf.render.environment import Environment
from tests.conftest import real_file

LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def city():
    path = real_file("hdri", "city.exr")
    rotation = np.array([[np.cos(0.4), 0.0, -np.sin(0.4)], [0.0, 1.0, 0.0], [np.sin(0.4), 0.0, np.cos(0.4)]])
    return Environment(latlong.read_latlong(str(path)), rotation)


def _ramp(w=8, h=5):
    """A map whose pixels say where they are: R = column, G = row, B = 1."""
    img = np.zeros((h, w, 3), np.float32)
    img[..., 0] = np.arange(w)[None, :]
    img[..., 1] = np.arange(h)[:, None]
    img[..., 2] = 1.0
    return img


def test_rows_lie_at_the_poles_and_columns_at_texel_centres():
    img = _ramp()
    h, w = img.shape[:2]
    d = latlong.directions(w, h)
    assert np.allclose(d[0, :, 1], 1.0) and np.allclose(d[-1, :, 1], -1.0)      # first and last rows: the poles
    assert np.allclose(np.degrees(latlong.latitudes(h)), [90, 45, 0, -45, -90])
    inner = d[1:-1].reshape(-1, 3)
    assert np.allclose(latlong.lookup(img, inner), img[1:-1].reshape(-1, 3), atol=1e-5)   # every pixel found again
    # Column 0 is half a texel from the seam (-Z, u = 0); +X is u = 1/4, +Z u = 1/2.
    eq = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(latlong.lookup(img, eq)[:, 0], [3.5, 1.5, 3.5], atol=1e-5)
    assert latlong.solid_angles(w, h).sum() == pytest.approx(4 * np.pi, rel=1e-12)
    assert latlong.solid_angles(640, 320).sum() == pytest.approx(4 * np.pi, rel=1e-12)


def test_lookup_matches_mitsuba_envmap():
    """Mitsuba 3's envmap evaluated at random directions gives our bilinear lookup (float32)."""
    mi = pytest.importorskip("mitsuba")
    import drjit as dr

    mi.set_variant("scalar_rgb")
    img = (np.random.default_rng(3).random((9, 16, 3)) * 4).astype(np.float32)
    emitter = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img)})
    rng = np.random.default_rng(4)
    d = rng.normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = np.vstack([d, [[0, 1, 0], [0, -1e-9, -1], [1, 0, 0], [0, 0.999, 0.0447]]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    theirs = []
    for v in d:
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(*(-v))
        theirs.append(np.array(emitter.eval(si)))
    ours = latlong.lookup(img, d)
    keep = np.abs(d[:, 1]) < 0.9999            # at a pole exactly, longitude (and so the value) is undefined
    assert np.allclose(ours[keep], np.array(theirs)[keep], rtol=1e-4, atol=1e-5)


def _sphere_quadrature(n_theta=1024, n_phi=2048):
    """Directions at the centres of an equal-angle grid on the sphere and their exact solid angles."""
    t_edges = np.linspace(0, np.pi, n_theta + 1)
    t = 0.5 * (t_edges[:-1] + t_edges[1:])
    p = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    omega = (2 * np.pi / n_phi) * (np.cos(t_edges[:-1]) - np.cos(t_edges[1:]))
    tt, pp = np.meshgrid(t, p, indexing="ij")
    d = np.stack([np.sin(tt) * np.sin(pp), np.cos(tt), np.sin(tt) * np.cos(pp)], axis=-1).reshape(-1, 3)
    return d, np.repeat(omega, n_phi)


def test_pdf_integrates_to_one_and_eval_over_pdf_is_the_integral(city):
    d, omega = _sphere_quadrature()
    d = d @ city.to_world
    radiance, pdf = city.eval_pdf(d)
    assert np.sum(pdf * omega) == pytest.approx(1.0, abs=2e-3)
    power = (radiance @ LUMA) @ omega                         # the integral of luminance over the sphere
    rng = np.random.default_rng(2)
    n = 400_000
    ds, rad, pdf_s = city.sample(rng.random(n), rng.random(n))
    estimate = (rad @ LUMA) / pdf_s
    error = estimate.std() / np.sqrt(n)
    assert abs(estimate.mean() - power) < 4 * error + 1e-3 * power, (estimate.mean(), power, error)
    # Bounded: the sun does not make fireflies, where uniform sampling would.
    assert estimate.max() / estimate.mean() < 5.0
    uniform = (radiance @ LUMA) * 4 * np.pi
    assert uniform.max() / power > 1000.0
    # pdf() and eval() find what the sampler returned (but for samples on a cell edge, within rounding).
    assert np.mean(np.isclose(city.pdf(ds), pdf_s, rtol=1e-9)) > 0.9999
    assert np.mean(np.all(np.isclose(city.eval(ds), rad), axis=1)) > 0.9999


def test_sampling_matches_its_cell_distribution(city):
    """Histogram of samples over the cells (between four pixels) against the cell probabilities."""
    from tests.chi2 import _test

    env = city
    h, w = env.shape
    rows = h - 1
    rng = np.random.default_rng(5)
    n = 1_000_000
    d, _, _ = env.sample(rng.random(n), rng.random(n))
    local = d @ env.to_world.T
    u = (np.pi - np.arctan2(local[:, 0], local[:, 2])) / (2 * np.pi)
    v = np.arccos(np.clip(local[:, 1], -1, 1)) / np.pi
    cell_x = np.floor(np.mod(u * w - 0.5, w)).astype(int) % w      # cell x runs from column x to x + 1
    cell_y = np.minimum(np.floor(v * rows).astype(int), rows - 1)
    gy, gx = -(-rows // 16), w // 32                                 # blocks of whole cells (the last may be short)
    nby, nbx = -(-rows // gy), -(-w // gx)
    observed = np.bincount((cell_y // gy) * nbx + cell_x // gx, minlength=nby * nbx)
    block = (np.arange(rows)[:, None] // gy) * nbx + np.arange(w)[None, :] // gx
    expected = np.bincount(block.ravel(), weights=env._p_cell, minlength=nby * nbx)
    result = _test(observed, expected * n, 0.01)
    assert result.passed, f"chi2 {result.statistic:.1f} for {result.dof} dof, p = {result.p_value:.2e}"


def test_a_tiny_map_samples_and_evaluates_consistently():
    """A 2-row map (one row of cells, both rows at the poles) and a one-row map still integrate to one."""
    for h in (1, 2, 3):
        env = Environment(_ramp(6, h) + 0.1)
        d, omega = _sphere_quadrature(256, 512)
        assert np.sum(env.pdf(d) * omega) == pytest.approx(1.0, abs=5e-3)
        rng = np.random.default_rng(h)
        ds, rad, pdf = env.sample(rng.random(20000), rng.random(20000))
        assert np.mean(np.isclose(env.pdf(ds), pdf, rtol=1e-6)) > 0.999    # but within a hair of a pole (1/sin)
        assert np.allclose(env.eval(ds), rad, rtol=1e-6)


def _cells_of(env, d):
    """The cell (between four pixels) holding each world direction, as ``row * W + column``."""
    h, w = env.shape
    rows = max(h - 1, 1)
    local = d @ env.to_world.T
    u = (np.pi - np.arctan2(local[:, 0], local[:, 2])) / (2 * np.pi)
    v = np.arccos(np.clip(local[:, 1], -1, 1)) / np.pi
    cell_x = np.floor(np.mod(u * w - 0.5, w)).astype(int) % w
    cell_y = np.minimum(np.floor(v * rows).astype(int), rows - 1)
    return cell_y * w + cell_x


def test_stratified_samples_hit_the_sun_in_proportion(city):
    """The dome sampler is monotone in each coordinate (CDF inversion, not an alias table), so a
    stratified point set keeps its strata on the map: over jittered 32 x 32 grids, the share of
    samples in the sun's cells (0.05% of the cells, 40% of the sampling weight) is off its
    probability by far less than independent samples are (measured: 0.0028 RMS, against 0.0153
    for independent samples and 0.0116 through the former alias table, which fails this)."""
    sun = city._p_cell > np.quantile(city._p_cell, 0.9995)
    p_sun = city._p_cell[sun].sum()
    assert 0.3 < p_sun < 0.5
    n = 32
    rng = np.random.default_rng(1)
    errors = []
    for _ in range(20):
        u2 = ((np.arange(n)[:, None] + rng.random((n, n))) / n).ravel()
        u1 = ((np.arange(n)[None, :] + rng.random((n, n))) / n).ravel()
        d, _, _ = city.sample(u1, u2)
        errors.append(sun[_cells_of(city, d)].mean() - p_sun)
    independent = np.sqrt(p_sun * (1 - p_sun) / n ** 2)
    assert np.sqrt(np.mean(np.square(errors))) < 0.4 * independent


def test_the_sampled_cell_is_monotone_in_each_coordinate(city):
    """The row rises with ``u2`` whatever ``u1``; within a row the column rises with ``u1``."""
    h, w = city.shape
    grid = (np.arange(400) + 0.5) / 400
    for fixed in (0.1, 0.5, 0.93):
        d, _, _ = city.sample(np.full(400, fixed), grid)
        rows = _cells_of(city, d) // w
        assert np.all(np.diff(rows) >= 0)
    d, _, _ = city.sample(grid, np.full(400, 0.37))
    cells = _cells_of(city, d)
    assert len(np.unique(cells // w)) == 1
    assert np.all(np.diff(cells % w) >= 0)


def test_the_guided_search_finds_the_step_a_full_search_finds(city):
    """The guide tables only shorten the search: row and column are the CDF steps holding
    ``u`` (``searchsorted``), at random points and at and just below every guide threshold."""
    from usd_brdf.render.environment import sample_cell

    h, w = city.shape
    rows = h - 1
    table = city._table
    row_cdf = table[:rows + 1]
    thresholds = np.arange(rows) / rows
    u2 = np.concatenate([np.random.default_rng(3).random(300), thresholds, np.nextafter(thresholds[1:], 0.0)])
    for k, b in enumerate(u2):
        a = (k * 0.618034) % 1.0
        if k % 3 == 0:                                    # column thresholds of the row too
            a = (k % w) / w
        elif k % 3 == 1:
            a = np.nextafter(((k % (w - 1)) + 1) / w, 0.0)
        row, col, p, s, t = sample_cell(table, w, rows, a, b)
        assert row == np.searchsorted(row_cdf, b, side="right") - 1
        start = 2 * (rows + 1) + row * (w + 1)
        col_cdf = table[start:start + w + 1]
        assert col == np.searchsorted(col_cdf, a, side="right") - 1
        assert p == city._p_cell[row * w + col]
        assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
