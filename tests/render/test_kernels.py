"""The compiled wavefront against the numpy reference path: the same BSDF values, densities
and samples for every lobe type, and the same images (same estimator, same sample values)
on small scenes covering every material kind and light type the tracer has."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.color.names import ACESCG, LINEAR_REC709
from usd_brdf.models import Lambert
from usd_brdf.models.microfacet import GGX, RoughConductor
from usd_brdf.models.openpbr import OpenPbrSurface
from usd_brdf.models.preview import PreviewSurface
from usd_brdf.render import compiled_bsdf as cb
from usd_brdf.render import crossval
from usd_brdf.render.bsdf import model_bsdf, preview_bsdf, textured_preview_bsdf
from usd_brdf.render.compiled_scene import pack_materials
from usd_brdf.render.lights import DistantLight, RectLight, SphereLight
from usd_brdf.render.measured import table_bsdf
from usd_brdf.render.openpbr_bsdf import openpbr_bsdf
from usd_brdf.render.scene import load_scene
from usd_brdf.render.scene_materials import ColorConverter, Material
from usd_brdf.render.texture import Texture
from usd_brdf.render.tracer import RenderSettings, Tracer
from usd_brdf.table import BrdfTable
from usd_brdf.table.sampling import TableSampler

REPO = Path(__file__).resolve().parents[2]
PROBE = REPO / "tests" / "data" / "hdri" / "city.exr"


def _texture() -> Texture:
    texels = np.random.default_rng(3).uniform(0.05, 0.9, (8, 8, 3)).astype(np.float32)
    return Texture(texels, "repeat", "mirror", (0.9, 1.0, 0.8), (0.02, 0.0, 0.01))


@pytest.fixture(scope="module")
def materials() -> dict[str, Material]:
    """One material per kind of value and lobe the tracer has."""
    iso = BrdfTable.from_model(RoughConductor(0.35, 0.35), "incidentOutgoingIsotropic", (8, 16, 16))
    aniso = BrdfTable.from_model(GGX(0.2, 0.5, f0=[0.9, 0.6, 0.3]) + Lambert(0.2), "incidentOutgoing", (6, 12, 6, 12))
    small = dict(n_theta_o=8, n_phi_o=8, n_theta=16, n_phi=32)
    surface = PreviewSurface([0.5, 0.3, 0.2], 0.04, 0.4)
    texture = _texture()
    to_aces = ColorConverter(ACESCG, None)
    pbr = OpenPbrSurface(base_color=[0.4, 0.2, 0.1], specular_roughness=0.35, specular_roughness_anisotropy=0.6,
                         specular_rotation=0.7, coat_weight=0.6, coat_roughness=0.2, coat_rotation=-0.4)
    return {
        "lambert": Material(model_bsdf(Lambert(0.6)), kind="model"),
        "conductor": Material(model_bsdf(RoughConductor(0.3, 0.15)), 0.4, kind="model"),
        "ggx+lambert": Material(model_bsdf(GGX(0.2, 0.4, f0=[0.9, 0.5, 0.2], weight=0.8) + Lambert(0.3)),
                                kind="model"),
        "aces lambert": Material(to_aces.bsdf(model_bsdf(Lambert([0.7, 0.4, 0.2])), LINEAR_REC709), kind="model"),
        "preview": Material(preview_bsdf(surface)),
        "textured preview": Material(textured_preview_bsdf(surface, texture.mean()), texture=texture),
        "table iso": Material(table_bsdf(iso, [0.9, 0.8, 0.7]), 0.5, kind="measured"),
        "table aniso": Material(table_bsdf(aniso, 1.0, TableSampler.build(aniso, **small)), 0.3, kind="measured"),
        "openpbr": Material(to_aces.bsdf(openpbr_bsdf(pbr), LINEAR_REC709), kind="openpbr"),
    }


def _directions(rng, n):
    u1, u2 = rng.random(n), rng.random(n)
    z = np.sqrt(1.0 - u1)
    r = np.sqrt(u1)
    return np.stack([r * np.cos(2 * np.pi * u2), r * np.sin(2 * np.pi * u2), z], axis=1)


def test_every_material_packs_and_only_analytic_values_are_compiled(materials):
    mat, _, compiled, textured = pack_materials(list(materials.values()))
    names = list(materials)
    assert {n for n, c in zip(names, compiled) if not c} == {"table iso", "table aniso", "openpbr"}
    assert [n for n, t in zip(names, textured) if t] == ["textured preview"]


def test_compiled_bsdfs_sample_and_weigh_as_the_numpy_ones(materials):
    mat, tab, compiled, _ = pack_materials(list(materials.values()))
    rng = np.random.default_rng(11)
    n = 4000
    wo = _directions(rng, n)
    wo[:50, 2] *= -1.0                                           # some below the horizon
    wi = _directions(rng, n)
    u = rng.random((n, 3))
    st = rng.random((n, 2)) * 3.0 - 1.0
    for m, (name, material) in enumerate(materials.items()):
        bsdf = material.bsdf_at(st)
        wi_n, pdf_n, valid_n = bsdf.sample(wo, u[:, 0], u[:, 1], u[:, 2])
        wi_c, pdf_c, valid_c = np.zeros((n, 3)), np.zeros(n), np.zeros(n, bool)
        cb.sample_many(mat[1], *tab, m, wo, u[:, 0], u[:, 1], u[:, 2], wi_c, pdf_c, valid_c)
        assert np.array_equal(valid_c, valid_n), name
        np.testing.assert_allclose(wi_c[valid_n], wi_n[valid_n], rtol=1e-9, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(pdf_c, pdf_n, rtol=1e-9, atol=1e-12, err_msg=name)
        out = np.zeros(n)
        cb.pdf_many(mat[1], *tab, m, wi, wo, out)
        np.testing.assert_allclose(out, bsdf.pdf(wi, wo), rtol=1e-9, atol=1e-12, err_msg=name)
        if compiled[m]:
            f = np.zeros((n, 3))
            cb.eval_many(mat[0], m, wi, wo, material.texture.lookup(st) if material.texture else np.zeros((n, 3)), f)
            np.testing.assert_allclose(f, bsdf.eval(wi, wo), rtol=1e-9, atol=1e-12, err_msg=name)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("kernels")
    plain = crossval.plain_probe(PROBE, tmp / "city.exr")
    return load_scene(crossval.write_usd(tmp / "xval.usda", plain), overrides=crossval.models(),
                      working_space=LINEAR_REC709)


def _agree(scene, settings):
    tracer = Tracer(scene)
    assert tracer.kernel_for(settings) == "numba"
    fast = tracer.render_samples(settings, 0, settings.spp)
    slow = tracer.render_samples(replace(settings, kernel="numpy"), 0, settings.spp)
    assert np.all(np.isfinite(fast)) and fast.max() > 0.0
    np.testing.assert_allclose(fast, slow, rtol=1e-5, atol=1e-6 * float(slow.max()))


@pytest.mark.parametrize("candidates,sampler", [(2, "zsobol"), (0, "zsobol"), (3, "independent")])
def test_the_bench_scene_renders_the_same(scene, candidates, sampler):
    """Rough conductor, Lambert, the dome (resampled with 2 or 3 candidates, or plain NEE + MIS)."""
    _agree(scene, RenderSettings(24, 24, 4, seed=3, max_depth=6, threads=1, dome_candidates=candidates,
                                 sampler=sampler))


LIGHTS = [DistantLight(np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3]), np.array([3.0, 2.5, 2.0]), 5.0),
          DistantLight(np.array([-0.5, 0.8, 0.2]) / np.linalg.norm([-0.5, 0.8, 0.2]), np.array([1.0, 1.0, 1.5]), 0.0),
          SphereLight(np.array([1.5, 2.5, 1.5]), 0.3, np.array([20.0, 18.0, 15.0])),
          RectLight(np.array([-1.0, 3.5, 0.5]), np.array([0.0, 0.0, 0.4]), np.array([0.4, 0.0, 0.0]),
                    np.array([8.0, 8.0, 9.0]))]


@pytest.mark.parametrize("sphere,ground", [("table iso", "textured preview"), ("openpbr", "ggx+lambert"),
                                           ("table aniso", "aces lambert"), ("preview", "conductor")])
def test_every_material_and_light_renders_the_same(scene, materials, sphere, ground):
    """The sphere and ground swapped for each material kind, lit by the dome and a distant
    cone, a delta distant light, a sphere light and a rect light (one light chosen per vertex);
    the ground also emits."""
    mats = [replace(materials[sphere], path=crossval.SPHERE_MATERIAL),
            replace(materials[ground], path=crossval.PLANE_MATERIAL, emission=(0.02, 0.01, 0.0))]
    order = [m.path for m in scene.materials]
    lit = replace(scene, materials=sorted(mats, key=lambda m: order.index(m.path)),
                  lights=list(scene.lights) + LIGHTS)
    _agree(lit, RenderSettings(20, 20, 4, seed=5, max_depth=5, threads=1))


def test_a_scene_without_lights_or_a_dome(scene):
    _agree(replace(scene, lights=LIGHTS[2:]), RenderSettings(16, 16, 4, seed=1, max_depth=4, threads=1))


def test_an_unknown_kernel_is_refused(scene):
    with pytest.raises(ValueError, match="kernel 'cuda'"):
        Tracer(scene).kernel_for(RenderSettings(kernel="cuda"))
