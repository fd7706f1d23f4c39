"""Sampling is what it claims: chi-squared tests of every direction sampler against its
pdf (Sidak-corrected over this module), and the sampler's returned pdf equals pdf()."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.models import get_model
from usd_brdf.render.bsdf import CosineLobe, GgxLobe, model_bsdf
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


# The environment's sampling (chi-squared over its cells, pdf against eval) is tested in
# tests/render/test_environment.py, with the lat-long convention it shares with Mitsuba 3.
