"""The issue's ground truth, for every CC0 probe: what the set photographer shoots (a
mirror ball, 1536 px, bracketed in 8 bits over 20 stops through a known response, with
quantisation and noise), reconstructed (response, merge, unwrap) and compared with the
probe outside the blind spot and the rim."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from usd_brdf.lighting.hdr import merge
from usd_brdf.lighting.mirrorball import Ball, latlong_directions, render_ball, unwrap
from tests.conftest import real_file, real_files
from tests.lighting.test_hdr import LUMA, camera_inverse, shoot

PROBES = [p.name for p in real_files("hdri")]
MEAN_REL_TOLERANCE = 0.05
ENERGY_TOLERANCE = 0.05
SUN_TOLERANCE_DEG = 1.0
RESPONSE_TOLERANCE = 0.02


def _dominant(image, dirs, mask):
    """The luminance-weighted direction of the pixels brighter than half the brightest."""
    lum = np.where(mask, image @ LUMA, 0.0).reshape(-1)
    top = lum > 0.5 * lum.max()
    d = (dirs.reshape(-1, 3)[top] * lum[top, None]).sum(axis=0)
    return d / np.linalg.norm(d)


@pytest.mark.parametrize("name", PROBES)
def test_the_set_photographers_bracket_reconstructs_the_probe(name):
    from usd_brdf.render.environment import Environment
    from usd_brdf.render.scene import read_latlong

    path = real_file("hdri", name)
    probe = read_latlong(str(path)).astype(np.float64)
    ball = Ball((768.0, 768.0), 750.0, (0.0, 0.0, -1.0))
    bracket = shoot(render_ball(probe, ball, 1536).astype(np.float64), stops=20, step=2)
    merged = merge(bracket)
    truth_response = camera_inverse(np.arange(256) / 255.0)
    err = np.abs(merged.response[10:246] / merged.response[128] / (truth_response / truth_response[128])[10:246, None]
                 - 1.0)
    assert np.percentile(err, 95) <= RESPONSE_TOLERANCE
    result = unwrap(merged.radiance, ball, 256)
    dirs = latlong_directions(256, 128)
    truth = Environment(probe.astype(np.float32)).eval(dirs.reshape(-1, 3)).reshape(128, 256, 3)
    seen = result.valid & (truth @ LUMA > 1e-3)
    scale = np.median((truth @ LUMA)[seen] / (result.image @ LUMA)[seen])     # relative radiance
    estimate = result.image.astype(np.float64) * scale
    rel = np.abs(estimate @ LUMA - truth @ LUMA) / (truth @ LUMA)
    assert rel[seen].mean() <= MEAN_REL_TOLERANCE
    assert (estimate @ LUMA)[result.valid].sum() == pytest.approx((truth @ LUMA)[result.valid].sum(),
                                                                  rel=ENERGY_TOLERANCE)
    a, b = _dominant(estimate, dirs, result.valid), _dominant(truth, dirs, result.valid)
    assert np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))) <= SUN_TOLERANCE_DEG


def test_a_render_lit_by_the_reconstructed_probe_is_lit_from_where_the_sun_was(tmp_path):
    """The city probe reconstructed from its set photographs, put on a DomeLight, lights a
    white Lambertian sphere like the original probe does: the same bright side, the same
    image within a few percent."""
    import OpenImageIO as oiio

    from usd_brdf.models import Lambert
    from usd_brdf.render.render import render_scene
    from usd_brdf.render.scene import load_scene, read_latlong
    from usd_brdf.render.tracer import RenderSettings, Tracer
    from tests.render import scenes

    path = real_file("hdri", "city.exr")
    probe = read_latlong(str(path)).astype(np.float64)
    ball = Ball((768.0, 768.0), 750.0, (0.0, 0.0, -1.0))
    merged = merge(shoot(render_ball(probe, ball, 1536).astype(np.float64), stops=20, step=2))
    result = unwrap(merged.radiance, ball, 512)
    from usd_brdf.lighting.mirrorball import fill

    reconstructed = fill(result)
    dirs = latlong_directions(512, 256)
    from usd_brdf.render.environment import Environment

    truth = Environment(probe.astype(np.float32)).eval(dirs.reshape(-1, 3)).reshape(256, 512, 3)
    seen = result.valid & (truth @ LUMA > 1e-3)
    reconstructed *= np.median((truth @ LUMA)[seen] / (reconstructed @ LUMA)[seen])     # relative -> the probe's
    buf = oiio.ImageBuf(oiio.ImageSpec(512, 256, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), reconstructed.astype(np.float32))
    buf.write(str(tmp_path / "reconstructed.exr"))
    white = {"/World/Looks/Measured": Lambert(albedo=0.8)}
    settings = RenderSettings(48, 48, 64, seed=3)
    images = []
    for light in (path, tmp_path / "reconstructed.exr"):
        scene_path = scenes.sphere_in_dome(tmp_path / f"lit_{Path(light).stem}.usda", probe=light)
        scene = load_scene(scene_path, overrides=white, working_space="Linear Rec.709 (sRGB)")
        images.append(render_scene(Tracer(scene), settings).astype(np.float64) @ LUMA)
    original, rebuilt = images
    sphere = original > 0                                           # every pixel sees the sphere or the dome
    centre = (slice(12, 36), slice(12, 36))                         # the sphere's disc
    a, b = original[centre], rebuilt[centre]
    assert abs(a.mean() - b.mean()) / a.mean() < 0.05
    def bright_side(image):
        top = image > np.percentile(image, 80)
        yy, xx = np.nonzero(top)
        w = image[top]
        return np.array([np.sum(yy * w), np.sum(xx * w)]) / w.sum()

    assert np.linalg.norm(bright_side(a) - bright_side(b)) <= 1.0      # the bright side faces the same sun
    assert sphere.all()
