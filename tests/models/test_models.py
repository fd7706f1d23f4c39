"""Analytic BRDFs: reciprocity, energy conservation, normalisation, and the features
UsdPreviewSurface cannot express."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.errors import ModelError
from usd_brdf.frames import rotate_about_normal, spherical_to_direction
from usd_brdf.hemisphere import directional_albedo, hemisphere_quadrature
from usd_brdf.models import (
    GGX, MODELS, CharlieSheen, Lambert, OrenNayar, RetroLobe, get_model,
)
from usd_brdf.models.microfacet import ggx_ndf
from tests.conftest import hemisphere

RECIPROCITY_RTOL = 1e-10
ALBEDO_QUADRATURE_TOL = 5e-3  # quadrature error of a 256 x 512 rule on sharp lobes
ALL = sorted(MODELS)


def spread_of_wo(n_theta=8, n_phi=4):
    t, p = np.meshgrid(np.radians(np.linspace(0, 88, n_theta)), np.arange(n_phi) * np.pi / (2 * n_phi) + 0.1,
                       indexing="ij")
    return spherical_to_direction(t.ravel(), p.ravel())


@pytest.mark.parametrize("name", ALL)
def test_reciprocal_finite_nonnegative(name, rng):
    m = get_model(name)
    wi, wo = hemisphere(rng, 5000, 1e-3), hemisphere(rng, 5000, 1e-3)
    a, b = m.eval(wi, wo), m.eval(wo, wi)
    assert a.shape == (5000, 3)
    assert np.all(np.isfinite(a)) and np.all(a >= 0)
    assert np.allclose(a, b, rtol=RECIPROCITY_RTOL, atol=0)


@pytest.mark.parametrize("name", ALL)
def test_energy_conserving(name):
    rho = directional_albedo(get_model(name).eval, spread_of_wo(), n_mu=256, n_phi=512)
    assert rho.max() <= 1.0 + ALBEDO_QUADRATURE_TOL, rho.max(axis=0)
    assert rho.min() > 0.0


@pytest.mark.parametrize("name", ALL)
def test_zero_below_horizon(name):
    m = get_model(name)
    up = spherical_to_direction(0.3, 0.2)
    down = np.array([0.3, 0.0, -0.5])
    assert np.all(m.eval(up, down) == 0) and np.all(m.eval(down, up) == 0)
    assert np.allclose(m.eval_cos(up, up), m.eval(up, up) * up[2])


def test_lambert_is_albedo_over_pi(rng):
    m = Lambert(albedo=(0.2, 0.5, 0.8))
    f = m.eval(hemisphere(rng, 10), hemisphere(rng, 10))
    assert np.allclose(f, np.array([0.2, 0.5, 0.8]) / np.pi, rtol=1e-15)
    rho = directional_albedo(m.eval, spread_of_wo(3, 2), 64, 64)
    assert np.allclose(rho, [0.2, 0.5, 0.8], rtol=1e-12)


@pytest.mark.parametrize("alpha", [(0.05, 0.05), (0.1, 0.6), (0.5, 0.2), (1.0, 1.0)])
def test_ggx_ndf_normalised(alpha):
    # integral of D(h) cos(theta_h) over the hemisphere of h is 1
    dirs, w = hemisphere_quadrature(2048, 1024)
    total = w @ (ggx_ndf(dirs, *alpha) * dirs[:, 2])
    assert abs(total - 1.0) < 2e-3


def test_smooth_ggx_with_unit_fresnel_keeps_its_energy():
    # alpha = 0.05, f0 = 1: single scattering loses little, so albedo ~ 1 near the normal
    rho = directional_albedo(GGX(0.05, 0.05, f0=1.0).eval, spherical_to_direction(0.2, 0.0), 1024, 1024)
    assert 0.97 < rho[0, 0] <= 1.0 + ALBEDO_QUADRATURE_TOL


def test_oren_nayar_sigma_zero_is_lambert(rng):
    wi, wo = hemisphere(rng, 100), hemisphere(rng, 100)
    assert np.allclose(OrenNayar(0.4, 0.0).eval(wi, wo), Lambert(0.4).eval(wi, wo), rtol=1e-12)


def test_retro_lobe_albedo_bound():
    for n in (1.0, 6.0, 30.0):
        rho = directional_albedo(RetroLobe(albedo=1.0, exponent=n).eval, spread_of_wo(6, 1), 256, 256)
        assert rho.max() <= 1.0 + ALBEDO_QUADRATURE_TOL


def test_bad_parameters_are_rejected():
    with pytest.raises(ModelError, match="alpha"):
        GGX(alpha_x=0.0)
    with pytest.raises(ModelError, match="sigma"):
        OrenNayar(sigma=-0.1)
    with pytest.raises(ModelError, match="roughness"):
        CharlieSheen(roughness=2.0)
    with pytest.raises(ModelError, match="known models"):
        get_model("velvet")


# --- features UsdPreviewSurface (isotropic diffuse + GGX specular) cannot express ----


def test_silk_is_strongly_anisotropic_and_shifts_colour():
    silk = get_model("silk_lining")
    # Off-specular in the plane of the warp (at the exact mirror h is the normal,
    # where every GGX lobe is isotropic), then the same configuration turned 90 deg.
    wi = spherical_to_direction(np.radians(60), 0.0)
    wo = spherical_to_direction(np.radians(30), np.pi)
    turned = np.pi / 2
    f_warp = silk.eval(wi, wo)[0]
    f_weft = silk.eval(rotate_about_normal(wi, turned), rotate_about_normal(wo, turned))[0]
    # An isotropic BRDF is invariant under a rotation of both directions about the normal.
    assert max(f_warp.sum(), f_weft.sum()) > 3.0 * min(f_warp.sum(), f_weft.sum())
    chroma = lambda f: f[1] / f[0]  # noqa: E731
    assert abs(chroma(f_warp) - chroma(f_weft)) > 0.4  # the highlight changes colour


def test_wool_back_scatters():
    wool = get_model("wool_suit")
    w = spherical_to_direction(np.radians(60), 0.0)
    mirror = spherical_to_direction(np.radians(60), np.pi)
    # Diffuse + GGX specular is never brighter toward the light than at the mirror direction.
    assert wool.eval(w, w)[0].sum() > 1.5 * wool.eval(w, mirror)[0].sum()


def test_cotton_has_a_grazing_sheen():
    cotton = get_model("cotton_shirt")
    sheen = cotton.lobes[1]
    assert isinstance(sheen, CharlieSheen)
    grazing_wi = spherical_to_direction(np.radians(80), 0.0)
    grazing_wo = spherical_to_direction(np.radians(80), np.radians(90))
    normal = spherical_to_direction(0.0, 0.0)
    share_grazing = sheen.eval(grazing_wi, grazing_wo)[0].sum() / cotton.eval(grazing_wi, grazing_wo)[0].sum()
    share_normal = sheen.eval(normal, normal)[0].sum() / cotton.eval(normal, normal)[0].sum()
    assert share_grazing > 0.3 and share_normal < 0.02
