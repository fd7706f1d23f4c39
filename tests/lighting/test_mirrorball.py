"""Mirror-ball unwrap against ground truth: a ball photographed under a CC0 probe,
unwrapped back, compared with the probe outside the blind spot and the rim."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.lighting import LightingError
from usd_brdf.lighting.mirrorball import Ball, fill, latlong_directions, merge, render_ball, unwrap
from tests.conftest import real_file

MEAN_REL_TOLERANCE = 0.05
SUN_TOLERANCE_DEG = 1.0
LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def city():
    from usd_brdf.render.scene import read_latlong

    path = real_file("hdri", "city.exr")
    return read_latlong(str(path))


def _truth(probe, width):
    from usd_brdf.render.environment import Environment

    dirs = latlong_directions(width, width // 2)
    return Environment(probe).eval(dirs.reshape(-1, 3)).reshape(width // 2, width, 3), dirs


def _brightest(image, dirs, mask):
    lum = np.where(mask, image @ LUMA, 0.0)
    return dirs.reshape(-1, 3)[np.argmax(lum)]


@pytest.mark.parametrize("view", [(0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.6, -0.3, 0.74)])
def test_one_ball_unwraps_to_the_probe_outside_its_blind_spot(city, view):
    ball = Ball((512.0, 500.0), 480.0, view)
    photo = render_ball(city, ball, 1024, reflectance=0.7)
    result = unwrap(photo, ball, 512, reflectance=0.7)
    truth, dirs = _truth(city, 512)
    m = result.valid
    assert 0.9 < m.mean() < 0.99                              # the blind spot and the rim are left out
    rel = np.abs(result.image @ LUMA - truth @ LUMA) / np.maximum(truth @ LUMA, 1e-4)
    assert rel[m].mean() <= MEAN_REL_TOLERANCE
    a, b = _brightest(result.image, dirs, m), _brightest(truth, dirs, m)
    assert np.degrees(np.arccos(np.clip(a @ b, -1, 1))) <= SUN_TOLERANCE_DEG
    assert (result.image @ LUMA)[m].sum() == pytest.approx((truth @ LUMA)[m].sum(), rel=0.05)
    behind = -np.asarray(view) / np.linalg.norm(view)
    assert not m.reshape(-1)[np.argmax(dirs.reshape(-1, 3) @ -behind)]   # straight behind the ball: masked


def test_two_balls_90_degrees_apart_cover_each_others_blind_spot(city):
    balls = [Ball((256.0, 256.0), 250.0, (0.0, 0.0, -1.0)), Ball((256.0, 256.0), 250.0, (1.0, 0.0, 0.0))]
    parts = [unwrap(render_ball(city, b, 512), b, 256) for b in balls]
    merged = merge(parts)
    assert merged.valid.all()
    truth, _ = _truth(city, 256)
    rel = np.abs(merged.image @ LUMA - truth @ LUMA) / np.maximum(truth @ LUMA, 1e-4)
    assert rel.mean() <= MEAN_REL_TOLERANCE
    assert np.array_equal(fill(merged), merged.image)             # nothing left to fill


def test_the_blind_spot_is_filled_smoothly(city):
    ball = Ball((256.0, 256.0), 250.0, (0.0, 0.0, -1.0))
    result = unwrap(render_ball(city, ball, 512), ball, 256)
    filled = fill(result)
    assert np.all(np.isfinite(filled)) and np.allclose(filled[result.valid], result.image[result.valid])
    hole = filled[~result.valid] @ LUMA
    seen = result.image[result.valid] @ LUMA
    assert seen.min() <= hole.min() and hole.max() <= seen.max()  # diffusion: within the seen values


def test_a_ball_that_does_not_fit_is_refused():
    with pytest.raises(LightingError, match="does not fit"):
        unwrap(np.zeros((100, 100, 3), np.float32), Ball((50.0, 50.0), 80.0), 64)
    with pytest.raises(LightingError, match="parallel to up"):
        Ball((50.0, 50.0), 40.0, (0.0, 1.0, 0.0)).camera_frame()


def _sun(image, dirs, mask):
    """The luminance-weighted mean direction of the brightest pixels (sub-pixel)."""
    lum = np.where(mask, image @ LUMA, 0.0).reshape(-1)
    top = lum > 0.5 * lum.max()
    d = (dirs.reshape(-1, 3)[top] * lum[top, None]).sum(axis=0)
    return d / np.linalg.norm(d)


def test_a_ball_photographed_by_the_path_tracer_unwraps_to_the_sun_where_it_was(city, tmp_path):
    """Independent of :func:`render_ball`: the path tracer renders a chrome sphere lit by the
    probe on a DomeLight, seen from far away; the unwrapped probe's sun is the probe's."""
    from pxr import Gf, Usd, UsdGeom

    from usd_brdf.models.microfacet import RoughConductor
    from usd_brdf.render.render import render_scene
    from usd_brdf.render.scene import load_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer
    from tests.render import scenes

    path = scenes.sphere_in_dome(tmp_path / "ball.usda", probe=real_file("hdri", "city.exr"))
    stage = Usd.Stage.Open(str(path))
    cam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera"))
    cam.GetFocalLengthAttr().Set(2000.0)              # 400 radii away: nearly orthographic
    cam.GetHorizontalApertureAttr().Set(10.0)
    cam.GetClippingRangeAttr().Set(Gf.Vec2f(1.0, 1000.0))
    cam.GetPrim().GetAttribute("xformOp:transform").Set(Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, 0, 400)))
    stage.GetRootLayer().Save()
    chrome = RoughConductor(alpha_x=0.002, alpha_y=0.002, eta=(0.2, 0.2, 0.2), k=(8.0, 8.0, 8.0))
    scene = load_scene(path, working_space="Linear Rec.709 (sRGB)", overrides={"/World/Looks/Measured": chrome})
    photo = render_scene(Tracer(scene), RenderSettings(384, 384, 8, seed=0, max_depth=2))
    ball = Ball((192.0, 192.0), 192.0, (0.0, 0.0, -1.0))
    result = unwrap(photo, ball, 512)
    truth, dirs = _truth(city, 512)
    a, b = _sun(result.image, dirs, result.valid), _sun(truth, dirs, result.valid)
    assert np.degrees(np.arccos(np.clip(a @ b, -1, 1))) <= SUN_TOLERANCE_DEG
    x = np.log(result.image @ LUMA + 1e-3)[result.valid]
    y = np.log(truth @ LUMA + 1e-3)[result.valid]
    assert np.corrcoef(x, y)[0, 1] > 0.95                            # the whole map, not mirrored


@pytest.mark.parametrize("name, seed", [("courtyard.exr", 0), ("city.exr", 1), ("forest.exr", 2)])
def test_the_ball_is_found_in_a_frame(name, seed):
    """A ball at a random place and size in a 640 x 480 frame over a noisy grey table."""
    from usd_brdf.lighting.mirrorball import detect_ball
    from usd_brdf.render.scene import read_latlong

    path = real_file("hdri", name)
    rng = np.random.default_rng(seed)
    truth = Ball((320.0 + rng.uniform(-30, 30), 240.0 + rng.uniform(-20, 20)), 180.0 + rng.uniform(-15, 15))
    photo = render_ball(read_latlong(str(path)), truth, 640)[:480]
    yy, xx = np.mgrid[0:480, 0:640]
    on = (xx + 0.5 - truth.center[0]) ** 2 + (yy + 0.5 - truth.center[1]) ** 2 < truth.radius ** 2
    frame = np.where(on[..., None], photo, 0.3 + 0.02 * rng.standard_normal((480, 640, 3)))
    centre, radius = detect_ball(frame)
    assert np.hypot(centre[0] - truth.center[0], centre[1] - truth.center[1]) <= 1.5
    assert abs(radius - truth.radius) <= 0.005 * truth.radius
