"""OpenPBR Surface (MaterialX's formulas) and its least-squares fit."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.frames import spherical_to_direction
from usd_brdf.hemisphere import directional_albedo
from usd_brdf.models import get_model
from usd_brdf.models.openpbr import Geometry, OpenPbrSurface, f0_to_ior, ggx_dir_albedo, ior_to_f0
from usd_brdf.models.openpbr_fit import fit_openpbr
from usd_brdf.models.preview import fit_preview

WO = spherical_to_direction(np.radians([0.0, 35.0, 65.0, 82.0]), np.radians([0.0, 20.0, 200.0, 90.0]))


def _albedo(model):
    return directional_albedo(model.eval, WO, 96, 192)


@pytest.mark.parametrize("surface, low", [
    (OpenPbrSurface(base_color=1.0, specular_weight=0.0), 0.995),                                  # Lambert
    (OpenPbrSurface(base_color=1.0, base_diffuse_roughness=1.0, specular_weight=0.0), 0.99),       # EON
    (OpenPbrSurface(base_color=1.0, base_diffuse_roughness=0.5, specular_roughness=0.4), 0.95),     # specular over EON
    (OpenPbrSurface(base_color=1.0, fuzz_weight=1.0, fuzz_roughness=0.4, specular_weight=0.0), 0.99),  # fuzz
    (OpenPbrSurface(base_color=1.0, specular_weight=0.0, coat_weight=1.0, coat_roughness=0.3), 0.85),  # coat
])
def test_white_furnace_each_lobe_conserves_energy(surface, low):
    """A white base under each lobe reflects (nearly) all the light and never more."""
    rho = _albedo(surface)
    assert np.all(rho <= 1.025), rho
    assert np.all(rho[:3] >= low), rho          # up to 65 degrees; grazing loses to the layers' single scattering


def test_anisotropic_specular_is_bounded_and_rotates_with_its_tangent():
    """The compensated GGX lobe stays below 1 (the GLSL's mean-alpha G2 gains ~35% here);
    rotating the tangent by theta is the same as rotating both directions by -theta."""
    mirror = dict(base_weight=0.0, specular_ior=1e6, specular_roughness=0.5, specular_roughness_anisotropy=0.8)
    rho = _albedo(OpenPbrSurface(**mirror, specular_rotation=0.4))
    assert np.all(rho <= 1.0) and np.all(rho >= 0.9), rho
    rng = np.random.default_rng(1)
    wi = spherical_to_direction(rng.uniform(0, 1.4, 500), rng.uniform(0, 6.28, 500))
    wo = spherical_to_direction(rng.uniform(0, 1.4, 500), rng.uniform(0, 6.28, 500))
    theta = 0.7

    def rot(w, a):
        c, s = np.cos(a), np.sin(a)
        return np.stack([c * w[:, 0] - s * w[:, 1], s * w[:, 0] + c * w[:, 1], w[:, 2]], axis=1)

    rotated = OpenPbrSurface(**mirror, specular_rotation=theta).eval(wi, wo)
    plain = OpenPbrSurface(**mirror).eval(rot(wi, -theta), rot(wo, -theta))
    assert np.allclose(rotated, plain, rtol=1e-9)
    # the larger alpha is along the tangent: the highlight is stretched along it
    along = OpenPbrSurface(**mirror).eval(spherical_to_direction(np.array([0.6]), np.array([0.0])),
                                          spherical_to_direction(np.array([0.3]), np.array([np.pi])))
    across = OpenPbrSurface(**mirror).eval(spherical_to_direction(np.array([0.6]), np.array([np.pi / 2])),
                                           spherical_to_direction(np.array([0.3]), np.array([-np.pi / 2])))
    assert along[0, 0] > 2.0 * across[0, 0]


def test_materialx_ggx_albedo_fit_matches_quadrature():
    """MaterialX's rational fit of GGX directional albedo (F = 1, no compensation) is within
    a few percent of the lobe integrated numerically (D G2 / (4 cos cos) with Smith G2)."""
    from usd_brdf.models.microfacet import GGX

    for alpha in (0.1, 0.3, 0.6):
        numeric = directional_albedo(GGX(alpha, alpha, f0=1.0).eval, WO[:3], 128, 256)[:, 0]
        fitted = ggx_dir_albedo(WO[:3, 2], alpha, 1.0, 1.0)
        assert np.allclose(fitted, numeric, atol=0.03), (alpha, fitted, numeric)


def test_ior_and_f0_round_trip_and_geometry_is_clamped():
    for f0 in (0.02, 0.04, 0.5, 0.9):
        assert ior_to_f0(f0_to_ior(f0)) == pytest.approx(f0, rel=1e-9)
    g = Geometry.of(np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    assert g.n_v[0] == pytest.approx(1e-8)


def test_fit_recovers_an_openpbr_surface():
    """Fitting an OpenPBR Surface gives it back (error ~0), rotation included."""
    truth = OpenPbrSurface(base_color=(0.4, 0.2, 0.1), base_diffuse_roughness=0.5, specular_color=(0.9, 0.8, 0.7),
                           specular_roughness=0.35, specular_roughness_anisotropy=0.6, specular_rotation=0.5,
                           specular_ior=1.8, fuzz_weight=0.5, fuzz_color=(0.3, 0.3, 0.4), fuzz_roughness=0.5)
    fit = fit_openpbr(truth.eval, pairs=1500, seed=2)
    assert fit.error < 0.03
    assert fit.surface.specular_rotation % np.pi == pytest.approx(0.5, abs=0.05)
    assert fit.surface.specular_roughness_anisotropy == pytest.approx(0.6, abs=0.1)


def test_fit_of_silk_is_far_better_than_the_preview_fit():
    """The anisotropic silk: OpenPBR's anisotropic specular along the rotated tangent (and a
    coat only if it helps) fits several times better than UsdPreviewSurface."""
    silk = get_model("silk_lining")
    openpbr = fit_openpbr(silk.eval, pairs=1500)
    preview = fit_preview(silk.eval, pairs=1500)
    assert openpbr.error < 0.5 * preview.error
    assert openpbr.error <= openpbr.error_without_coat
    assert openpbr.surface.specular_roughness_anisotropy > 0.5
    # the warp lobe is narrow along +X, so OpenPBR's tangent (the rough direction) turns ~90 degrees
    assert abs(np.cos(openpbr.surface.specular_rotation)) < 0.2
    if not openpbr.coat:
        assert openpbr.error == openpbr.error_without_coat


def test_fit_refuses_non_rgb():
    with pytest.raises(ValueError, match="RGB"):
        fit_openpbr(lambda wi, wo: np.ones((len(wi), 1)), n_channels=1)
