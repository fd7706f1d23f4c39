"""The tracer's OpenPBR Surface: its sampling mixture (chi-squared), and white furnaces
rendered through the mtlx render context from a UsdShade OpenPBR graph."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.models.openpbr import OpenPbrSurface
from usd_brdf.render.openpbr_bsdf import RotatedLobe, openpbr_bsdf
from usd_brdf.render.bsdf import GgxLobe
from tests.chi2 import chi2_directions

LOBES = {   # one configuration per lobe the fit uses, each with the lobe prominent
    "diffuse": OpenPbrSurface(base_color=0.9, base_diffuse_roughness=0.8, specular_weight=0.0),
    "specular": OpenPbrSurface(base_color=0.05, specular_roughness=0.45, specular_roughness_anisotropy=0.7,
                               specular_rotation=0.9, specular_ior=8.0),
    "coat": OpenPbrSurface(base_color=0.3, specular_weight=0.0, coat_weight=1.0, coat_roughness=0.35,
                           coat_roughness_anisotropy=0.5, coat_rotation=-0.6, coat_ior=1.6),
    "fuzz": OpenPbrSurface(base_color=0.2, specular_weight=0.0, fuzz_weight=1.0, fuzz_color=0.9, fuzz_roughness=0.5),
}
N_TESTS = len(LOBES) + 1


def _wo(theta_deg, phi_deg):
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


@pytest.mark.parametrize("name", sorted(LOBES))
def test_mixture_samples_its_pdf(tmp_path, name):
    bsdf = openpbr_bsdf(LOBES[name])
    wo = _wo(50.0, 30.0)
    rng = np.random.default_rng(5)

    def sample(u1, u2):
        wo_n = np.broadcast_to(wo, (len(u1), 3)).copy()
        wi, pdf, valid = bsdf.sample(wo_n, rng.random(len(u1)), u1, u2)
        assert np.allclose(pdf[valid], bsdf.pdf(wi[valid], wo_n[valid]))
        return wi, valid

    result = chi2_directions(sample, lambda wi: bsdf.pdf(wi, np.broadcast_to(wo, wi.shape).copy()),
                             n_tests=N_TESTS, out=tmp_path / f"{name}.png")
    assert result.passed, f"{name}: chi2 {result.statistic:.1f}, {result.dof} dof, p = {result.p_value:.2e}"


def test_rotated_ggx_lobe_samples_its_pdf(tmp_path):
    lobe = RotatedLobe(GgxLobe(0.4, 0.08), 1.1)
    wo = _wo(40.0, 10.0)

    def sample(u1, u2):
        wi = lobe.sample(np.broadcast_to(wo, (len(u1), 3)).copy(), u1, u2)
        return wi, np.all(np.isfinite(wi), axis=1)

    result = chi2_directions(sample, lambda wi: lobe.pdf(wi, np.broadcast_to(wo, wi.shape).copy()),
                             n_tests=N_TESTS, out=tmp_path / "rotated.png")
    assert result.passed, f"rotated GGX: chi2 {result.statistic:.1f}, p = {result.p_value:.2e}"


def _mtlx_scene(tmp_path, surface, tint=(1.0, 1.0, 1.0)):
    """A sphere in a uniform white dome bound to a Material carrying only an OpenPBR graph."""
    from pxr import Gf, Sdf, Usd, UsdShade

    from tests.render import scenes
    from usd_brdf.usd import register
    from usd_brdf.usd.mtlx import author_openpbr

    register()
    stage = Usd.Stage.CreateNew(str(tmp_path / "look.usda"))
    material = UsdShade.Material.Define(stage, "/Look")
    stage.SetDefaultPrim(material.GetPrim())
    for key, vtype, value in (("tint", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(*tint)),
                              ("scale", Sdf.ValueTypeNames.Float, 1.0),
                              ("tangentRotation", Sdf.ValueTypeNames.Float, 0.0)):
        material.CreateInput(f"usdBrdf:{key}", vtype).Set(value)
    author_openpbr(stage, material, surface)
    stage.Save()
    return scenes.sphere_in_dome(tmp_path / "scene.usda", intensity=1.0, material=str(tmp_path / "look.usda"))


@pytest.mark.parametrize("surface, low, high", [
    (OpenPbrSurface(base_color=1.0, specular_weight=0.0), 0.98, 1.02),
    (OpenPbrSurface(base_color=1.0, base_diffuse_roughness=0.6, specular_roughness=0.3,
                    specular_roughness_anisotropy=0.5, fuzz_weight=0.5, fuzz_roughness=0.4), 0.9, 1.02),
])
def test_white_furnace_through_the_mtlx_render_context(tmp_path, surface, low, high):
    """Under a uniform dome of radiance 1, a white OpenPBR sphere is (nearly) 1 everywhere."""
    from usd_brdf.render.render import aov_pass, render_scene as render
    from usd_brdf.render.scene import load_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer

    path = _mtlx_scene(tmp_path, surface)
    scene = load_scene(path, render_context="mtlx", working_space="Linear Rec.709 (sRGB)")
    assert [m.kind for m in scene.materials] == ["openpbr"]
    assert load_scene(path, render_context="universal").materials[0].kind == "default"   # no UsdPreviewSurface
    settings = RenderSettings(32, 32, 32, seed=3)
    image = render(Tracer(scene), settings)
    inside = aov_pass(Tracer(scene), settings, ["depth"], samples=1)["depth"] > 0
    assert inside.mean() > 0.2
    mean = image[inside].mean(axis=0)
    assert np.all(mean >= low) and np.all(mean <= high), mean


def test_a_tint_on_the_material_reaches_the_openpbr_render(tmp_path):
    """A stronger opinion on the Material's usdBrdf:tint (a session layer) scales the
    graph's base/specular/fuzz colours through the multiply nodes: the render follows."""
    from pxr import Gf, Usd, UsdShade

    from usd_brdf.render.render import render_scene as render
    from usd_brdf.render.scene import stage_to_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer

    surface = OpenPbrSurface(base_color=0.8, specular_roughness=0.4, specular_color=0.9)
    path = _mtlx_scene(tmp_path, surface)
    settings = RenderSettings(24, 24, 16, seed=4)
    stage = Usd.Stage.Open(str(path))
    plain = render(Tracer(stage_to_scene(stage, render_context="mtlx", working_space="Linear Rec.709 (sRGB)")),
                   settings)
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        material = UsdShade.Material(stage.GetPrimAtPath("/World/Looks/Measured"))
        material.GetInput("usdBrdf:tint").Set(Gf.Vec3f(0.5, 1.0, 1.0))
    tinted = render(Tracer(stage_to_scene(stage, render_context="mtlx", working_space="Linear Rec.709 (sRGB)")),
                    settings)
    sphere = plain[..., 1] < 0.95                      # the dome is 1; the sphere (not its edge) reflects less
    assert sphere.mean() > 0.2
    ratio = np.median(tinted[sphere] / plain[sphere], axis=0)
    assert ratio[0] == pytest.approx(0.5, abs=0.03)    # f is linear in the tinted colours (EON: nearly)
    assert ratio[1] == pytest.approx(1.0, abs=0.03) and ratio[2] == pytest.approx(1.0, abs=0.03)


def test_render_cli_renders_the_mtlx_context(capsys, tmp_path):
    """``usd-brdf render --render-context mtlx`` renders the graph and records the context."""
    import OpenImageIO as oiio

    from tests.conftest import run_cli
    from usd_brdf.cli import EXIT_OK

    path = _mtlx_scene(tmp_path, OpenPbrSurface(base_color=(0.6, 0.3, 0.2), specular_roughness=0.3))
    out = tmp_path / "mtlx.exr"
    code, _, err = run_cli(capsys, "render", path, "--out", out, "--res", "16", "16", "--spp", "4",
                           "--render-context", "mtlx")
    assert code == EXIT_OK, err
    spec = oiio.ImageBuf(str(out)).spec()
    assert spec.get_string_attribute("usdBrdf:renderContext") == "mtlx"
    pixels = oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT)
    centre = pixels[6:10, 6:10, :3].mean(axis=(0, 1))
    assert centre[0] > centre[1] > centre[2] > 0.0      # the graph's base colour, not the grey default
