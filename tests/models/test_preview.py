"""UsdPreviewSurface as a BRDF (the glslfx reference formulas) and its least-squares fit."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.frames import spherical_to_direction
from usd_brdf.hemisphere import hemisphere_quadrature
from usd_brdf.models import get_model
from usd_brdf.models.preview import (F0_MAX, PreviewSurface, encoding, f0_for_ior, fit_preview, from_inputs,
                                     ior_for_f0, tinted)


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
    fit = fit_preview(truth.eval, workflow="specular")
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


def test_the_published_fit_is_metallic_workflow_and_recovers_such_a_surface():
    truth = from_inputs((0.5, 0.3, 0.1), 0.35, 0, metallic=0.0, ior=2.2)
    fit = fit_preview(truth.eval)
    assert fit.workflow == "metallic" and fit.error < 1e-8
    assert fit.inputs["useSpecularWorkflow"] == 0 and fit.inputs["metallic"] == 0.0
    assert "specularColor" not in fit.inputs                     # Blender would put it on Specular Tint
    assert fit.inputs["ior"] == pytest.approx(2.2, rel=1e-6)
    assert np.allclose(fit.inputs["diffuseColor"], (0.5, 0.3, 0.1), atol=1e-6)


def test_the_metallic_fit_costs_what_a_white_specular_costs():
    # a coloured F0 cannot be a white one: the metallic fit is worse, never better, and exact on white
    coloured = PreviewSurface([0.2, 0.2, 0.2], [0.3, 0.05, 0.02], 0.4)
    spec, metal = fit_preview(coloured.eval, workflow="specular"), fit_preview(coloured.eval)
    assert spec.error < 1e-8 < metal.error
    assert metal.surface.specular_color[0] == metal.surface.specular_color[2] <= F0_MAX


def test_inputs_mean_what_the_glslfx_computes():
    # metallic 0: F0 = ((1 - ior) / (1 + ior))^2, F90 = 1, d = diffuseColor
    s = from_inputs((0.4, 0.5, 0.6), 0.3, 0, metallic=0.0, ior=1.5)
    assert np.allclose(s.specular_color, 0.04) and np.allclose(s.specular_90, 1.0)
    assert np.allclose(s.diffuse_color, (0.4, 0.5, 0.6))
    # metallic 1: F0 = F90 = diffuseColor, no diffuse
    m = from_inputs((0.9, 0.6, 0.3), 0.3, 0, metallic=1.0, ior=1.5)
    assert np.allclose(m.specular_color, (0.9, 0.6, 0.3)) and np.allclose(m.specular_90, (0.9, 0.6, 0.3))
    assert np.allclose(m.diffuse_color, 0.0)
    # metallic 0.5: mix(R^2 s, s, m) with s = mix(1, d, m)
    h = from_inputs((0.5, 0.5, 0.5), 0.3, 0, metallic=0.5, ior=1.5)
    assert np.allclose(h.specular_color, 0.5 * 0.04 * 0.75 + 0.5 * 0.75) and np.allclose(h.specular_90, 0.75)
    # specular workflow: F0 = specularColor, F90 = 1; metallic and ior ignored
    w = from_inputs((0.4, 0.5, 0.6), 0.3, 1, (0.1, 0.2, 0.3), metallic=1.0, ior=3.0)
    assert np.allclose(w.specular_color, (0.1, 0.2, 0.3)) and np.allclose(w.specular_90, 1.0)
    # F90 enters Schlick: at grazing half vectors F -> F90
    wi = spherical_to_direction(np.radians(89.0), 0.0)[None]
    wo = spherical_to_direction(np.radians(89.0), np.pi + 0.3)[None]
    assert not np.allclose(m.eval(wi, wo), PreviewSurface(0.0, m.specular_color, 0.3).eval(wi, wo))


@pytest.mark.parametrize("f0", [0.0, 0.04, 0.2, 0.5])
def test_ior_carries_the_specular_level(f0):
    assert f0_for_ior(ior_for_f0(f0)) == pytest.approx(f0, abs=1e-12) and ior_for_f0(f0) >= 1.0
    s = PreviewSurface([0.3, 0.2, 0.1], f0, 0.5)
    again = from_inputs(**{k: v for k, v in _as_kwargs(encoding(s)).items()})
    wi, wo = spherical_to_direction(0.5, 0.0)[None], spherical_to_direction(0.7, 2.0)[None]
    assert np.allclose(again.eval(wi, wo), s.eval(wi, wo), rtol=1e-9)


def test_a_tint_scales_the_diffuse_and_a_white_specular_by_its_luminance():
    s = from_inputs((0.5, 0.4, 0.3), 0.4, 0, ior=2.0)
    t = tinted(s, np.array([1.0, 0.5, 0.25]) * 0.8)
    assert np.allclose(t.diffuse_color, np.array([0.5, 0.4, 0.3]) * [0.8, 0.4, 0.2])
    y = 0.8 * (0.2126 + 0.7152 * 0.5 + 0.0722 * 0.25)
    assert np.allclose(t.specular_color, f0_for_ior(2.0) * y) and encoding(t)["useSpecularWorkflow"] == 0
    coloured = tinted(PreviewSurface(0.2, [0.3, 0.2, 0.1], 0.4), [1.0, 0.5, 0.5])
    assert np.allclose(coloured.specular_color, [0.3, 0.1, 0.05])     # the specular workflow keeps its colour


def _as_kwargs(inputs):
    names = {"diffuseColor": "diffuse_color", "roughness": "roughness", "useSpecularWorkflow": "use_specular_workflow",
             "specularColor": "specular_color", "metallic": "metallic", "ior": "ior"}
    return {names[k]: v for k, v in inputs.items()}
