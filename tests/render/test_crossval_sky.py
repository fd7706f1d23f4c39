"""Cross-validation against Mitsuba 3 where the sky is seen directly: the pixels whose
whole area sees the probe (no geometry) are set by the lat-long lookup alone, so they
test the two renderers' environment conventions (row and column mapping, bilinear
interpolation, orientation) pixel by pixel. Mean difference <= 2%, and the per-pixel
differences are consistent with the renders' noise (z-scores from independent chunks:
few beyond 4 sigma, median z^2 that of a chi-squared(1)).

The test has the power to see the half-row shift of the former texel-centre rows: with
them, 4.7% of sky pixel channels lie beyond 4 sigma and the median z^2 is 2.8 times
chi-squared(1)'s; with Mitsuba's rows at the poles, 0.5% (what Student's t of 7
degrees of freedom gives) and 1.15."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.render import crossval
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
from tests.conftest import real_file
from tests.render.test_mitsuba import _variant

CHUNKS, CHUNK_SPP, RES = 8, 32, 128
DEPTH = 0              # camera rays only (Mitsuba: max_depth 1): the sky pixels are all that is lit


@pytest.fixture(scope="module")
def sky(tmp_path_factory):
    mi = pytest.importorskip("mitsuba")
    variant = _variant(mi)
    tmp = tmp_path_factory.mktemp("xval_sky")
    plain = crossval.plain_probe(real_file("hdri", "city.exr"), tmp / "city.exr")
    scene_path = crossval.write_usd(tmp / "xval.usda", plain)
    tracer = Tracer(load_scene(scene_path, overrides=crossval.models(), working_space="Linear Rec.709 (sRGB)"))
    settings = RenderSettings(RES, RES, CHUNKS * CHUNK_SPP, seed=3, max_depth=DEPTH)
    ours = np.stack([tracer.render_samples(settings, k * CHUNK_SPP, (k + 1) * CHUNK_SPP) / CHUNK_SPP
                     for k in range(CHUNKS)])
    scene = crossval.mitsuba_scene(plain, RES, RES, CHUNK_SPP, DEPTH)
    theirs = np.stack([np.array(mi.render(scene, seed=100 + k, spp=CHUNK_SPP), dtype=np.float64)
                       for k in range(CHUNKS)])
    mask = crossval.sky_fraction(tracer, RES, RES) == 1.0
    return ours, theirs, mask, variant


def test_a_good_part_of_the_frame_sees_the_sky_directly(sky):
    _, _, mask, _ = sky
    assert 0.2 < mask.mean() < 0.8, f"{mask.mean():.0%} of the pixels see only sky"


def test_sky_pixels_mean_within_two_percent(sky):
    ours, theirs, mask, variant = sky
    a, b = ours.mean(axis=0)[mask], theirs.mean(axis=0)[mask]
    for c in range(3):
        rel = abs(a[:, c].mean() - b[:, c].mean()) / b[:, c].mean()
        assert rel <= 0.02, f"channel {c}: sky mean differs by {rel:.2%} from Mitsuba {variant}"


def test_sky_pixel_z_scores_are_noise(sky):
    ours, theirs, mask, variant = sky
    var = ours.var(axis=0, ddof=1) / CHUNKS + theirs.var(axis=0, ddof=1) / CHUNKS
    z = (ours.mean(axis=0) - theirs.mean(axis=0)) / np.sqrt(np.maximum(var, 1e-12))
    z = z[mask].ravel()
    beyond = np.mean(np.abs(z) > 4.0)
    assert beyond < 0.01, f"{beyond:.2%} of sky pixel channels beyond 4 sigma ({variant})"
    assert 0.5 < np.median(z ** 2) / 0.455 < 1.6, f"median z^2 {np.median(z ** 2):.3f} (chi-squared(1): 0.455)"
