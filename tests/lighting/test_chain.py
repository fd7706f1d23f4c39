"""The issue's ground truth, for every CC0 probe: what the set photographer shoots (a
mirror ball, 1536 px, bracketed in 8 bits over 20 stops through a known response, with
quantisation and noise), reconstructed (response, merge, unwrap) and compared with the
probe outside the blind spot and the rim."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.lighting.hdr import merge
from usd_brdf.lighting.mirrorball import Ball, latlong_directions, render_ball, unwrap
from tests.conftest import SHARED_DATA
from tests.lighting.test_hdr import LUMA, camera_inverse, shoot

PROBES = sorted(p.name for p in (SHARED_DATA / "hdri").glob("*.exr")) or ["missing"]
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

    path = SHARED_DATA / "hdri" / name
    if not path.is_file():
        pytest.skip(f"no CC0 probes in {SHARED_DATA / 'hdri'}")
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
