"""Merging brackets against ground truth: 8-bit exposures of a CC0 probe through a known
camera response, with noise and quantisation, merged back."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.lighting import LightingError
from usd_brdf.lighting.hdr import Bracket, merge, read_bracket, read_times, recover_response
from tests.conftest import SHIPPED_PROBE, real_file

RESPONSE_TOLERANCE = 0.02         # p95 of |f^-1 / truth - 1| over the well-exposed codes
MEAN_REL_TOLERANCE = 0.05
ENERGY_TOLERANCE = 0.05
LUMA = np.array([0.2126, 0.7152, 0.0722])
GAIN = 4.0


def camera(x):
    """A camera response with a shoulder: f(1) = 1."""
    u = np.clip(x, 0.0, 1.0) ** 0.45
    return 1.1 * u / (0.1 + u)


def camera_inverse(y):
    u = 0.1 * y / (1.1 - y)
    return u ** (1.0 / 0.45)


def shoot(probe, stops=20, step=2, seed=0, noise=0.002):
    """What the photographer's camera writes: 8-bit codes, one exposure every ``step`` stops."""
    rng = np.random.default_rng(seed)
    times = np.array([2.0 ** -k for k in range(0, stops + 1, step)])
    images = []
    for t in times:
        z = camera(probe * GAIN * t) + rng.normal(0.0, noise, probe.shape)
        images.append((np.round(np.clip(z, 0, 1) * 255) / 255).astype(np.float32))
    return Bracket(images, times, True, 8, [f"t{k}.png" for k in range(len(times))])


@pytest.fixture(scope="module", params=["city.exr", "courtyard.exr"])
def probe(request):
    from usd_brdf.render.scene import read_latlong

    path = real_file("hdri", request.param)
    return read_latlong(str(path)).astype(np.float64)


def test_the_response_curve_is_recovered_within_two_percent(probe):
    bracket = shoot(probe)
    response = recover_response(bracket.images, bracket.times)
    truth = camera_inverse(np.arange(256) / 255.0)
    truth = truth / truth[128]                                    # known up to a scale: compare shapes
    err = np.abs(response[10:246] / response[128] / truth[10:246, None] - 1.0)
    assert np.percentile(err, 95) <= RESPONSE_TOLERANCE, f"p95 {np.percentile(err, 95):.4f}, max {err.max():.4f}"


def test_a_16_stop_bracket_merges_back_to_the_probe(probe):
    bracket = shoot(probe, stops=20)            # 20 stops: the sun of city.exr is not clipped away
    merged = merge(bracket)
    ok = probe @ LUMA > 1e-3
    scale = np.median((probe @ LUMA)[ok] / (merged.radiance.astype(np.float64) @ LUMA)[ok])   # relative radiance
    hdr = merged.radiance.astype(np.float64) * scale
    rel = np.abs(hdr @ LUMA - probe @ LUMA) / (probe @ LUMA)
    assert rel[ok].mean() <= MEAN_REL_TOLERANCE
    assert (hdr @ LUMA).sum() == pytest.approx((probe @ LUMA).sum(), rel=ENERGY_TOLERANCE)
    h, w = probe.shape[:2]
    ka, kb = np.argmax(hdr @ LUMA), np.argmax(probe @ LUMA)
    assert abs(ka // w - kb // w) <= 1 and abs(ka % w - kb % w) <= 1      # the sun's pixel (0.35 deg)
    assert merged.clipped == 0.0


def test_a_short_bracket_clips_the_sun_and_says_so():
    from usd_brdf.render.scene import read_latlong

    path = real_file("hdri", "city.exr")             # the probe with a sun
    probe = read_latlong(str(path)).astype(np.float64)
    merged = merge(shoot(probe, stops=6))
    assert merged.clipped > 0.0
    ok = probe @ LUMA > 1e-3
    scale = np.median((probe @ LUMA)[ok] / (merged.radiance.astype(np.float64) @ LUMA)[ok])
    assert (merged.radiance.astype(np.float64) @ LUMA).sum() * scale < 0.95 * (probe @ LUMA).sum()


def test_linear_exr_brackets_need_no_response(probe):
    times = np.array([1.0, 1 / 16, 1 / 256, 1 / 4096, 1 / 65536])
    clip = 8.0
    images = [np.minimum(probe * t, clip).astype(np.float32) for t in times]
    merged = merge(Bracket(images, times, False, 32, ["a.exr"] * 5))
    ok = probe @ LUMA > 1e-3
    rel = np.abs(merged.radiance @ LUMA - probe @ LUMA) / (probe @ LUMA)
    assert merged.response is None and rel[ok].max() < 1e-4


def test_times_from_a_list_file_and_bad_brackets(tmp_path):
    listing = tmp_path / "times.txt"
    listing.write_text("# file seconds\na.png 1/250\nb.png 0.5\n")
    assert np.allclose(read_times(listing, ["x/a.png", "x/b.png"]), [0.004, 0.5])
    listing.write_text("1/8\n2\n")
    assert np.allclose(read_times(listing, ["a.png", "b.png"]), [0.125, 2.0])
    listing.write_text("1/0\n2\n")
    with pytest.raises(LightingError, match="is not a number of seconds"):
        read_times(listing, ["a.png", "b.png"])
    with pytest.raises(LightingError, match="at least 2 exposures"):
        read_bracket([tmp_path / "a.png"])
    with pytest.raises(LightingError, match="a.png: bracket exposure not found"):
        read_bracket([tmp_path / "a.png", tmp_path / "b.png"])


def test_probe_merge_and_unwrap_on_the_command_line(capsys, tmp_path, probe):
    """Synthesised set photographs through the CLI: a bracket of 8-bit PNGs of a mirror
    ball, merged, unwrapped: the probe's sun comes back where it was."""
    import OpenImageIO as oiio

    from usd_brdf.lighting.mirrorball import Ball, latlong_directions, render_ball
    from tests.conftest import run_cli

    ball = Ball((128.0, 128.0), 120.0, (0.0, 0.0, -1.0))
    photo = render_ball(probe, ball, 256).astype(np.float64)
    bracket = shoot(photo, stops=20, step=2)
    files = []
    for k, image in enumerate(bracket.images):
        path = tmp_path / f"ball_{k:02d}.png"
        buf = oiio.ImageBuf(oiio.ImageSpec(256, 256, 3, oiio.UINT8))
        buf.set_pixels(oiio.ROI(), np.round(image * 255).astype(np.uint8))
        buf.write(str(path))
        files.append(path)
    (tmp_path / "times.txt").write_text("".join(f"{f.name} {t}\n" for f, t in zip(files, bracket.times)))
    code, out, err = run_cli(capsys, "probe", "merge", *files, "--times", tmp_path / "times.txt",
                             "--out", tmp_path / "ball.exr", "--figures", tmp_path / "fig")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == ["exposures.png", "response.png"]
    assert "11 exposures over 20.0 stops, response recovered" in out
    code, out, err = run_cli(capsys, "probe", "unwrap", tmp_path / "ball.exr", "--center", "128,128", "--radius",
                             "120", "--width", "256", "--out", tmp_path / "probe.exr", "--figure",
                             tmp_path / "fig" / "probe.png")
    assert code == 0, err
    assert (tmp_path / "fig" / "probe.png").stat().st_size > 10_000
    spec = oiio.ImageBuf(str(tmp_path / "probe.exr")).spec()
    assert (spec.width, spec.height) == (256, 128)
    assert "UsdLux" in spec.get_string_attribute("usdBrdf:probe")
    result = oiio.ImageBuf(str(tmp_path / "probe.exr")).get_pixels(oiio.FLOAT)
    dirs = latlong_directions(256, 128).reshape(-1, 3)
    from usd_brdf.render.environment import Environment

    truth = Environment(probe.astype(np.float32)).eval(dirs).reshape(128, 256, 3)
    a, b = dirs[np.argmax(result @ LUMA)], dirs[np.argmax(truth @ LUMA)]
    assert np.degrees(np.arccos(np.clip(a @ b, -1, 1))) <= 2.0                # one lat-long pixel is 1.4 deg
    code, _, err = run_cli(capsys, "probe", "unwrap", tmp_path / "ball.exr", "--center", "1,2", "--out",
                           tmp_path / "x.exr")
    assert code == 3 and "give both --center X,Y and --radius R, or neither" in err
    code, out, err = run_cli(capsys, "probe", "unwrap", tmp_path / "ball.exr", "--width", "256", "--out",
                             tmp_path / "detected.exr")
    assert code == 0, err and "(detected)" in out
    detected = oiio.ImageBuf(str(tmp_path / "detected.exr")).get_pixels(oiio.FLOAT)
    a2 = dirs[np.argmax(detected @ LUMA)]
    assert np.degrees(np.arccos(np.clip(a2 @ b, -1, 1))) <= 2.0


def test_a_16_bit_bracket_is_read_and_merged(tmp_path):
    import OpenImageIO as oiio

    from usd_brdf.render.scene import read_latlong

    probe = read_latlong(str(SHIPPED_PROBE)).astype(np.float64)[::4, ::4]
    times = np.array([2.0 ** -k for k in range(0, 13, 2)])
    files = []
    for k, t in enumerate(times):
        code = np.round(np.clip(camera(probe * GAIN * t), 0, 1) * 65535).astype(np.uint16)
        buf = oiio.ImageBuf(oiio.ImageSpec(code.shape[1], code.shape[0], 3, oiio.UINT16))
        buf.set_pixels(oiio.ROI(), code)
        buf.write(str(tmp_path / f"b{k}.tif"))
        files.append(tmp_path / f"b{k}.tif")
    (tmp_path / "t.txt").write_text("".join(f"{t}\n" for t in times))
    bracket = read_bracket(files, tmp_path / "t.txt")
    assert bracket.bits == 16 and bracket.encoded
    merged = merge(bracket)
    ok = probe @ LUMA > 1e-3
    scale = np.median((probe @ LUMA)[ok] / (merged.radiance.astype(np.float64) @ LUMA)[ok])
    rel = np.abs(merged.radiance.astype(np.float64) @ LUMA * scale - probe @ LUMA) / (probe @ LUMA)
    assert rel[ok].mean() <= MEAN_REL_TOLERANCE


def test_exposure_times_come_from_exif(tmp_path):
    """JPEGs as a camera writes them, with EXIF ExposureTime, need no list file."""
    import OpenImageIO as oiio

    from usd_brdf.render.scene import read_latlong

    probe = read_latlong(str(SHIPPED_PROBE)).astype(np.float64)[::4, ::4]
    times = np.array([1 / 2, 1 / 8, 1 / 32, 1 / 128, 1 / 512])
    files = []
    for k, t in enumerate(times):
        spec = oiio.ImageSpec(probe.shape[1], probe.shape[0], 3, oiio.UINT8)
        spec.attribute("ExposureTime", float(t))
        spec.attribute("Compression", "jpeg:98")
        buf = oiio.ImageBuf(spec)
        buf.set_pixels(oiio.ROI(), np.round(np.clip(camera(probe * GAIN * t), 0, 1) * 255).astype(np.uint8))
        buf.write(str(tmp_path / f"IMG_{k:04d}.jpg"))
        files.append(tmp_path / f"IMG_{k:04d}.jpg")
    bracket = read_bracket(files)
    assert np.allclose(bracket.times, times, rtol=1e-6) and bracket.bits == 8
    assert merge(bracket).clipped < 0.01
