"""UsdPreviewSurface as a BRDF (the glslfx reference formulas) and its least-squares fit."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.frames import spherical_to_direction
from usd_brdf.hemisphere import hemisphere_quadrature
from usd_brdf.models import get_model
from usd_brdf.models.preview import PreviewSurface, fit_preview


def test_diffuse_only_at_normal_incidence_is_diffuse_color_over_pi():
    n = np.array([[0.0, 0.0, 1.0]])
    f = PreviewSurface([0.5, 0.25, 0.1], 0.0, 0.5).eval(n, n)[0]
    assert np.allclose(f, np.array([0.5, 0.25, 0.1]) / np.pi)


@pytest.mark.parametrize("roughness", [0.2, 0.5, 0.9])
def test_the_specular_lobe_uses_a_normalised_ggx_distribution(roughness):
    # with F0 = 1 (F = 1), f * 4 cos_i cos_o / G is D(h); integral D(h) cos(theta_h) dh = 1
    dirs, w = hemisphere_quadrature(512, 8)
    alpha2 = roughness ** 4
    d = alpha2 / (np.pi * (dirs[:, 2] ** 2 * (alpha2 - 1) + 1) ** 2)
    assert np.sum(w * d * dirs[:, 2]) == pytest.approx(1.0, abs=2e-3)
    # and the model's value at the mirror configuration matches D G / (4 cos cos)
    s = PreviewSurface(0.0, 1.0, roughness)
    wi = spherical_to_direction(0.4, 0.0)[None]
    wo = spherical_to_direction(0.4, np.pi)[None]
    alpha = roughness ** 2
    k = alpha / 2
    g = (np.cos(0.4) / (np.cos(0.4) * (1 - k) + k)) ** 2
    d_peak = 1.0 / (np.pi * alpha ** 2)                      # D(h = n) = 1 / (pi alpha^2)
    assert s.eval(wi, wo)[0, 0] == pytest.approx(d_peak * g / (4 * np.cos(0.4) ** 2), rel=1e-9)


def test_the_fit_recovers_a_preview_surface_exactly():
    truth = PreviewSurface([0.5, 0.3, 0.1], [0.04, 0.05, 0.06], 0.35)
    fit = fit_preview(truth.eval)
    assert np.allclose(fit.surface.diffuse_color, truth.diffuse_color, atol=1e-6)
    assert np.allclose(fit.surface.specular_color, truth.specular_color, atol=1e-6)
    assert fit.surface.roughness == pytest.approx(0.35, abs=1e-6)
    assert fit.error < 1e-8


def test_the_fit_of_measured_like_materials():
    lam = fit_preview(get_model("lambert").eval)
    assert np.allclose(lam.surface.diffuse_color, 0.5, atol=0.01) and lam.surface.specular_color.max() < 0.01
    assert lam.error < 0.01
    ggx = fit_preview(get_model("ggx_alpha_0.1").eval)       # alpha 0.1 is roughness 0.316
    assert ggx.surface.roughness == pytest.approx(np.sqrt(0.1), abs=0.03) and ggx.error < 0.15
    silk = fit_preview(get_model("silk_lining").eval)        # anisotropic: no isotropic lobe fits it well
    assert silk.error > 3 * ggx.error
