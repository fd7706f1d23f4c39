"""Cross-validation against Mitsuba 3 on the same scene: a rough gold sphere on a
Lambertian ground under the city probe (with its sun). The mean relative difference
is <= 2%, and per pixel the difference is consistent with the two renders' noise
(z-scores from independent sample chunks of each renderer)."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.render import crossval
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
from tests.conftest import real_file

MEAN_REL_TOLERANCE = 0.02
CHUNKS, CHUNK_SPP, RES, DEPTH = 8, 16, 64, 6


def _variant(mi):
    for name in ("llvm_ad_rgb", "scalar_rgb"):
        if name in mi.variants():
            try:
                mi.set_variant(name)
                mi.render(mi.load_dict(mi.cornell_box()), spp=1)
                return name
            except Exception:            # llvm variants need a working libLLVM
                continue
    pytest.skip("no usable Mitsuba RGB variant")


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    mi = pytest.importorskip("mitsuba")
    variant = _variant(mi)
    probe = real_file("hdri", "city.exr")
    tmp = tmp_path_factory.mktemp("xval")
    plain = crossval.plain_probe(probe, tmp / "city.exr")
    scene_path = crossval.write_usd(tmp / "xval.usda", plain)
    tracer = Tracer(load_scene(scene_path, overrides=crossval.models(), working_space="Linear Rec.709 (sRGB)"))
    settings = RenderSettings(RES, RES, CHUNKS * CHUNK_SPP, seed=11, max_depth=DEPTH)
    ours = np.stack([tracer.render_samples(settings, k * CHUNK_SPP, (k + 1) * CHUNK_SPP) / CHUNK_SPP
                     for k in range(CHUNKS)])
    scene = crossval.mitsuba_scene(plain, RES, RES, CHUNK_SPP, DEPTH)
    theirs = np.stack([np.array(mi.render(scene, seed=k, spp=CHUNK_SPP), dtype=np.float64) for k in range(CHUNKS)])
    return ours, theirs, variant


def test_mean_relative_difference_is_within_two_percent(renders):
    ours, theirs, variant = renders
    a, b = ours.mean(axis=0), theirs.mean(axis=0)
    rel = abs(a.mean() - b.mean()) / b.mean()
    assert rel <= MEAN_REL_TOLERANCE, f"mean relative difference {rel:.2%} against Mitsuba {variant}"
    for c in range(3):
        assert abs(a[..., c].mean() - b[..., c].mean()) / b[..., c].mean() <= MEAN_REL_TOLERANCE


def test_per_pixel_differences_are_consistent_with_noise(renders):
    ours, theirs, variant = renders
    var = ours.var(axis=0, ddof=1) / CHUNKS + theirs.var(axis=0, ddof=1) / CHUNKS
    diff = ours.mean(axis=0) - theirs.mean(axis=0)
    z = diff / np.sqrt(np.maximum(var, 1e-12))
    lum = theirs.mean(axis=0).mean(axis=2)
    z = z[lum > 1e-3]                               # pixels with light in them
    assert np.mean(np.abs(z) > 4.0) < 0.01, f"{np.mean(np.abs(z) > 4.0):.2%} of pixels beyond 4 sigma ({variant})"
    assert 0.5 < np.median(z ** 2) / 0.455 < 1.6    # the median of a chi-squared(1) is 0.455
