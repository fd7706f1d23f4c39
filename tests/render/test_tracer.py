"""The tracer against identities: the furnace, white furnace, a tabulated Lambertian
equal to the analytic one, and determinism whatever the split of the work."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.cli import EXIT_OK
from usd_brdf.models import Lambert
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import SceneError, load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import SHIPPED_PROBE, run_cli, real_file
from tests.render import scenes

FURNACE_TOLERANCE = 0.025
LINEAR_709 = "Linear Rec.709 (sRGB)"


def _render(path, settings, **kwargs):
    scene = load_scene(path, working_space=LINEAR_709, **kwargs)
    return render_scene(Tracer(scene), settings).astype(np.float64)


def test_furnace_closed_sphere_albedo_half_emission_half_is_one(tmp_path):
    image = _render(scenes.furnace(tmp_path / "furnace.usda"), RenderSettings(32, 32, 32, seed=1, max_depth=64))
    assert image.mean() == pytest.approx(1.0, abs=FURNACE_TOLERANCE)
    assert np.abs(image.mean(axis=(0, 1)) - 1.0).max() < FURNACE_TOLERANCE


def _published(capsys, tmp_path, model, name):
    table = tmp_path / f"{name}.exr"
    write_table(BrdfTable.from_model(model, "incidentOutgoingIsotropic", (10, 20, 24)), table)
    assert run_cli(capsys, "publish", table, "--name", name, "--out", tmp_path / "assets")[0] == EXIT_OK
    return tmp_path / "assets" / name / f"{name}.usda"


def _sphere_mask(tmp_path, settings):
    """Pixels that see the sphere (the depth AOV of a one-sample camera pass)."""
    from usd_brdf.render.render import aov_pass

    scene = load_scene(tmp_path / "scene.usda", working_space=LINEAR_709)
    return aov_pass(Tracer(scene), settings, ["depth"], samples=1)["depth"] > 0


def test_white_furnace_energy_conserving_table(capsys, tmp_path):
    """A table of a white Lambertian (albedo 1) under a uniform dome of radiance 1 is 1 everywhere."""
    asset = _published(capsys, tmp_path, Lambert(albedo=1.0), "white")
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", intensity=1.0, material=str(asset))
    settings = RenderSettings(48, 48, 32, seed=2)
    image = _render(path, settings)
    assert load_scene(path).materials[0].kind == "measured"
    inside = _sphere_mask(tmp_path, settings)
    assert inside.mean() > 0.2
    assert image[inside].mean() == pytest.approx(1.0, abs=0.01)
    assert image[~inside].mean() == pytest.approx(1.0, abs=2e-3)         # the dome (and edge pixels)


def test_the_universal_render_context_renders_the_preview_fallback(capsys, tmp_path):
    """``render_context="universal"`` ignores the measured shader: a renderer without usd_brdf
    sees the published UsdPreviewSurface fit, here of a white Lambertian table (diffuse 1)."""
    asset = _published(capsys, tmp_path, Lambert(albedo=1.0), "white")
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", intensity=1.0, material=str(asset))
    scene = load_scene(path, render_context="universal")
    assert [m.kind for m in scene.materials] == ["preview"]
    assert load_scene(path).materials[0].kind == "measured"
    with pytest.raises(SceneError, match="render context 'hydra'"):
        load_scene(path, render_context="hydra")
    settings = RenderSettings(32, 32, 16, seed=2)
    image = _render(path, settings, render_context="universal")
    inside = _sphere_mask(tmp_path, settings)
    assert image[inside].mean() == pytest.approx(1.0, abs=0.03)


def test_tabulated_lambertian_renders_like_the_analytic_one(capsys, tmp_path):
    probe = SHIPPED_PROBE
    asset = _published(capsys, tmp_path, Lambert(albedo=0.5), "grey")
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", probe=probe, material=str(asset))
    settings = RenderSettings(48, 48, 64, seed=3)
    measured = _render(path, settings)
    analytic = _render(path, RenderSettings(48, 48, 64, seed=4),
                       overrides={"/World/Looks/Measured": Lambert(albedo=0.5)})
    inside = _sphere_mask(tmp_path, settings)
    # Per 6x6 block (noise averaged down), the two agree within their own noise.
    a = measured.mean(axis=2).reshape(8, 6, 8, 6).mean(axis=(1, 3))
    b = analytic.mean(axis=2).reshape(8, 6, 8, 6).mean(axis=(1, 3))
    m = inside.reshape(8, 6, 8, 6).all(axis=(1, 3))
    assert m.sum() >= 6
    rel = np.abs(a[m] - b[m]) / b[m]
    assert np.median(rel) < 0.03 and rel.max() < 0.1
    assert abs(measured[inside].mean() - analytic[inside].mean()) / analytic[inside].mean() < 0.01


def test_a_seed_gives_one_image_whatever_the_threads(tmp_path):
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", probe=real_file("hdri", "city.exr"))
    one = _render(path, RenderSettings(24, 24, 8, seed=5, threads=1))
    two = _render(path, RenderSettings(24, 24, 8, seed=5, threads=2, batch_paths=512))
    assert np.array_equal(one, two)
    other = _render(path, RenderSettings(24, 24, 8, seed=6, threads=2))
    assert not np.array_equal(one, other)


def test_a_coverage_matte_covers_the_geometry_bound_to_a_material(capsys, tmp_path):
    from usd_brdf.render.render import coverage

    asset = _published(capsys, tmp_path, Lambert(albedo=0.5), "grey")
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", intensity=1.0, material=str(asset))
    settings = RenderSettings(40, 40, 1, seed=1)
    tracer = Tracer(load_scene(path))
    [material] = [m.path for m in tracer.scene.materials]
    matte = coverage(tracer, settings, [material])
    inside = _sphere_mask(tmp_path, settings)
    assert ((matte > 0.5) == inside).mean() > 0.98                 # only silhouette pixels may differ
    assert 0.0 < matte[(matte > 0) & (matte < 1)].size < 0.2 * matte.size
    with pytest.raises(SceneError, match="no geometry bound to /World/Looks/Nothing"):
        coverage(tracer, settings, ["/World/Looks/Nothing"])
