"""Sampling is what it claims: chi-squared tests of every direction sampler against its
pdf (Sidak-corrected over this module), and the sampler's returned pdf equals pdf()."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.models import get_model
from usd_brdf.render.bsdf import CosineLobe, GgxLobe, model_bsdf
from usd_brdf.render.environment import Environment
from usd_brdf.render.measured import table_bsdf
from usd_brdf.table import BrdfTable
from usd_brdf.table.sampling import TableSampler
from tests.chi2 import chi2_directions

N_TESTS = 16           # the chi-squared tests in this module, for the Sidak correction


def _wo(theta_deg, phi_deg=0.0):
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def _check(sample_lobe, pdf_lobe, wo, tmp_path, name):
    def sample(u1, u2):
        wi = sample_lobe(np.broadcast_to(wo, (len(u1), 3)).copy(), u1, u2)
        return wi, np.all(np.isfinite(wi), axis=1)

    def pdf(wi):
        return pdf_lobe(wi, np.broadcast_to(wo, wi.shape).copy())

    result = chi2_directions(sample, pdf, n_tests=N_TESTS, out=tmp_path / f"{name}.png")
    assert result.passed, f"{name}: chi2 {result.statistic:.1f} for {result.dof} dof, p = {result.p_value:.2e} " \
                          f"(figure: {tmp_path / f'{name}.png'})"


@pytest.fixture(scope="module")
def silk_sampler():
    table = BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", (10, 12, 46, 90))
    return TableSampler.build(table)


@pytest.fixture(scope="module")
def ggx_sampler():
    table = BrdfTable.from_model(get_model("ggx_alpha_0.1"), "incidentOutgoingIsotropic", (46, 91, 91))
    return TableSampler.build(table)


@pytest.fixture(scope="module")
def carpaint_sampler():
    from usd_brdf.table.formats import read_table
    from tests.conftest import real_files

    return TableSampler.build(read_table(real_files("mbsdf")[0]))


# Outgoing directions at sampler nodes (theta_o cell centres; phi_o on a node), so the
# piecewise-constant pdf lines up with the histogram's bins and the expected counts are exact.
@pytest.mark.parametrize("theta_o, phi_o", [(15.47, 0.0), (46.41, 90.0), (70.31, 202.5)])
def test_table_sampler_on_silk(silk_sampler, tmp_path, theta_o, phi_o):
    wo = _wo(theta_o, phi_o)
    _check(silk_sampler.sample, silk_sampler.pdf, wo, tmp_path, f"silk_{theta_o:.0f}_{phi_o:.0f}")


@pytest.mark.parametrize("theta_o", [15.47, 46.41, 70.31])
def test_table_sampler_on_ggx_alpha_0_1(ggx_sampler, tmp_path, theta_o):
    _check(ggx_sampler.sample, ggx_sampler.pdf, _wo(theta_o), tmp_path, f"ggx_{theta_o:.0f}")


@pytest.mark.parametrize("theta_o", [18.28, 60.47])
def test_table_sampler_on_real_carpaint(carpaint_sampler, tmp_path, theta_o):
    _check(carpaint_sampler.sample, carpaint_sampler.pdf, _wo(theta_o), tmp_path, f"carpaint_{theta_o:.0f}")


@pytest.mark.parametrize("alpha_x, alpha_y, theta_o", [(0.1, 0.1, 30.0), (0.06, 0.5, 60.0), (0.5, 0.5, 80.0)])
def test_ggx_visible_normal_lobe(tmp_path, alpha_x, alpha_y, theta_o):
    lobe = GgxLobe(alpha_x, alpha_y)
    _check(lobe.sample, lobe.pdf, _wo(theta_o, 30.0), tmp_path, f"vndf_{alpha_x}_{alpha_y}")


def test_cosine_lobe(tmp_path):
    lobe = CosineLobe()
    _check(lobe.sample, lobe.pdf, _wo(40.0), tmp_path, "cosine")


@pytest.mark.parametrize("model", ["silk_lining", "ggx_alpha_0.1"])
def test_bsdf_mixtures_sample_their_mixture_pdf(tmp_path, model):
    bsdf = model_bsdf(get_model(model))
    wo = _wo(50.0, 20.0)
    rng = np.random.default_rng(3)

    def sample(wo_n, u1, u2):
        wi, pdf, valid = bsdf.sample(wo_n, rng.random(len(u1)), u1, u2)
        assert np.allclose(pdf[valid], bsdf.pdf(wi[valid], wo_n[valid]))
        return np.where(valid[:, None], wi, np.nan)

    _check(sample, bsdf.pdf, wo, tmp_path, f"mixture_{model}")


def test_table_bsdf_returns_its_own_pdf():
    table = BrdfTable.from_model(get_model("wool_suit"), "incidentOutgoingIsotropic", (16, 32, 32))
    bsdf = table_bsdf(table)
    rng = np.random.default_rng(0)
    wo = np.broadcast_to(_wo(35.0, 77.0), (20000, 3)).copy()
    wi, pdf, valid = bsdf.sample(wo, rng.random(20000), rng.random(20000), rng.random(20000))
    assert valid.mean() > 0.99
    assert np.allclose(pdf[valid], bsdf.pdf(wi[valid], wo[valid]), rtol=1e-6)


def test_table_sampler_density_integrates_to_one(ggx_sampler, silk_sampler):
    rng = np.random.default_rng(1)
    n = 400_000
    z = rng.random(n)
    phi = 2 * np.pi * rng.random(n)
    r = np.sqrt(1 - z * z)
    wi = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    for sampler, wo in ((ggx_sampler, _wo(33.0, 41.0)), (silk_sampler, _wo(52.0, 130.0))):
        integral = np.mean(sampler.pdf(wi, np.broadcast_to(wo, wi.shape))) * 2 * np.pi
        assert integral == pytest.approx(1.0, abs=0.02)


# --- the environment ----------------------------------------------------------------


@pytest.fixture(scope="module")
def city():
    from usd_brdf.render.scene import read_latlong
    from tests.conftest import real_file

    path = real_file("hdri", "city.exr")
    rotation = np.array([[np.cos(0.4), 0.0, -np.sin(0.4)], [0.0, 1.0, 0.0], [np.sin(0.4), 0.0, np.cos(0.4)]])
    return Environment(read_latlong(str(path)), rotation)


def test_environment_sampling_matches_its_pixel_distribution(city):
    """Histogram of samples over pixel-aligned lat-long bins against the exact bin probabilities."""
    from tests.chi2 import _test, sidak

    env = city
    h, w = env.shape
    rng = np.random.default_rng(5)
    n = 1_000_000
    d, radiance, pdf = env.sample(rng.random(n), rng.random(n))
    local = d @ env.to_world.T
    lon = np.arctan2(local[:, 0], local[:, 2])
    lat = np.arcsin(np.clip(local[:, 1], -1, 1))
    x = (np.pi - lon) / (2 * np.pi) * w
    y = (0.5 * np.pi - lat) / np.pi * h
    bx, by = 64, 32
    observed, _, _ = np.histogram2d(y, x, bins=(by, bx), range=((0, h), (0, w)))
    expected = env._p_pixel.reshape(h, w).reshape(by, h // by, bx, w // bx).sum(axis=(1, 3)) * n
    result = _test(observed, expected, sidak(0.01, N_TESTS))
    assert result.passed, f"chi2 {result.statistic:.1f} for {result.dof} dof, p = {result.p_value:.2e}"
    # Lookup finds the sampled pixel again (but for samples on a pixel edge, within rounding).
    assert np.mean(np.isclose(env.pdf(d), pdf, rtol=1e-9)) > 0.9999
    assert np.mean(np.all(np.isclose(env.eval(d), radiance), axis=1)) > 0.9999


def test_environment_pdf_integrates_to_one_and_favours_the_sun(city):
    """pdf() at every pixel centre times the pixel's exact solid angle sums to 1; and the
    sampler makes the estimate of the probe's power nearly noise-free (the sun included)."""
    h, w = city.shape
    lat = 0.5 * np.pi - np.pi * (np.arange(h) + 0.5) / h
    lon = np.pi - 2 * np.pi * (np.arange(w) + 0.5) / w
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    local = np.stack([np.cos(la) * np.sin(lo), np.sin(la), np.cos(la) * np.cos(lo)], axis=-1).reshape(-1, 3)
    edges = np.pi * np.arange(h + 1) / h                          # polar angle of the row edges
    omega = (2 * np.pi / w) * (np.cos(edges[:-1]) - np.cos(edges[1:]))
    total = np.sum(city.pdf(local @ city.to_world).reshape(h, w) * omega[:, None])
    assert total == pytest.approx(1.0, abs=1e-3)
    rng = np.random.default_rng(2)
    luma = np.array([0.2126, 0.7152, 0.0722])
    d, radiance, pdf = city.sample(rng.random(500_000), rng.random(500_000))
    estimate = (radiance @ luma) / pdf
    assert estimate.max() / estimate.mean() < 5.0               # bounded: no fireflies from the sun
    v = rng.normal(size=(500_000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    uniform = (city.eval(v) @ luma) * 4 * np.pi                 # what uniform sampling would give
    assert uniform.max() / uniform.mean() > 1000.0
    assert estimate.std() / estimate.mean() < 0.02 * uniform.std() / uniform.mean()
