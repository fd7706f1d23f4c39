"""Plate calibration against ground truth: a ColorChecker rendered spectrally under a
known illuminant through a real camera's sensitivities, calibrated back to its reference."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.lighting import LightingError
from usd_brdf.lighting.plate import apply, calibrate_chart, calibrate_grey, chart_reference, sample_chart

CHART_DE2000_TOLERANCE = 2.0
CHART = "BabelColor Average"          # the spectral reflectances below are BabelColor's too
WORKING = "ACEScg"


def photographed_chart(illuminant: str, noise: float = 0.002, seed: int = 0) -> np.ndarray:
    """Camera RGB (linear) of a 4 x 6 chart filling a 600 x 400 frame: reflectance x
    illuminant x the Nikon 5100's sensitivities (colour-science's data), with noise."""
    import colour

    sds = colour.SDS_COLOURCHECKERS[CHART]
    camera = colour.MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"]
    light = colour.SDS_ILLUMINANTS[illuminant].copy().align(camera.shape)
    rgb = np.array([[np.sum(sd.copy().align(camera.shape).values * light.values * camera.values[:, k])
                     for k in range(3)] for sd in sds.values()])
    rgb = rgb / rgb[18].max() * 0.8                     # the white patch at 0.8
    plate = np.zeros((400, 600, 3))
    for i, value in enumerate(rgb):
        r, c = divmod(i, 6)
        plate[r * 100:(r + 1) * 100, c * 100:(c + 1) * 100] = value
    return plate + np.random.default_rng(seed).normal(0.0, noise, plate.shape)


def _mean_de2000(a, b):
    import colour

    from usd_brdf.color.ocio import matrix

    m = matrix(WORKING, "Linear Rec.709 (sRGB)")
    lab = [colour.XYZ_to_Lab(colour.RGB_to_XYZ(v @ m.T, colour.RGB_COLOURSPACES["sRGB"])) for v in (a, b)]
    return float(np.mean(colour.difference.delta_E_CIE2000(*lab)))


@pytest.mark.parametrize("illuminant", ["A", "D65", "FL2"])
def test_a_chart_under_a_known_illuminant_calibrates_back_to_its_reference(illuminant):
    plate = photographed_chart(illuminant)
    calibration = calibrate_chart(plate, (0, 0, 600, 400), WORKING, chart_name=CHART)
    corrected = sample_chart(apply(plate, calibration), (0, 0, 600, 400))
    de = _mean_de2000(corrected, chart_reference(WORKING, chart_name=CHART))
    assert de <= CHART_DE2000_TOLERANCE, f"{illuminant}: mean CIEDE2000 {de:.2f}"
    assert calibration.patches_used == 24 and calibration.residual_de2000 == pytest.approx(de, abs=0.05)


def test_a_grey_card_sets_exposure_and_white_balance():
    plate = photographed_chart("A") * 0.3                          # under-exposed, warm
    card = (3 * 100 + 25, 3 * 100 + 25, 50, 50)                    # patch 22, "neutral 5"
    calibrated = apply(plate, calibrate_grey(plate, card))
    x, y, w, h = card
    assert np.allclose(calibrated[y:y + h, x:x + w].reshape(-1, 3).mean(axis=0), 0.18, rtol=1e-6)


def test_bad_rectangles_are_refused():
    plate = photographed_chart("D65")
    with pytest.raises(LightingError, match="does not fit the 600x400 plate"):
        calibrate_chart(plate, (100, 100, 600, 400), WORKING)
    with pytest.raises(LightingError, match="channel <= 0"):
        calibrate_grey(np.zeros((10, 10, 3)), (0, 0, 5, 5))
    with pytest.raises(LightingError, match="unknown chart"):
        chart_reference(WORKING, chart_name="Nope")


def test_plate_calibrate_on_the_command_line(capsys, tmp_path):
    import OpenImageIO as oiio

    from tests.conftest import run_cli

    plate = photographed_chart("A").astype(np.float32)
    buf = oiio.ImageBuf(oiio.ImageSpec(600, 400, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), plate)
    buf.write(str(tmp_path / "plate.exr"))
    code, out, err = run_cli(capsys, "plate", "calibrate", tmp_path / "plate.exr", "--chart", "0,0,600,400",
                             "--chart-name", CHART, "--plate-colorspace", "ACEScg", "--out", tmp_path / "cal.exr")
    assert code == 0, err and "24 patches" in out
    result = oiio.ImageBuf(str(tmp_path / "cal.exr"))
    assert result.spec().get_string_attribute("usdBrdf:colorSpace") == "ACEScg"
    corrected = sample_chart(result.get_pixels(oiio.FLOAT), (0, 0, 600, 400))
    assert _mean_de2000(corrected, chart_reference(WORKING, chart_name=CHART)) <= CHART_DE2000_TOLERANCE
    code, _, err = run_cli(capsys, "plate", "calibrate", tmp_path / "plate.exr", "--grey", "1,2,3",
                           "--out", tmp_path / "x.exr")
    assert code == 3 and "--grey: expected 4 comma-separated numbers" in err


def test_a_chart_area_without_a_chart_is_refused(capsys, tmp_path):
    """A wrong rectangle (the chart shifted by half a patch, or no chart at all) calibrates to a
    large residual: plate calibrate refuses it instead of writing a plate with mean dE00 > 6."""
    import OpenImageIO as oiio

    from tests.conftest import run_cli

    rng = np.random.default_rng(3)
    for name, plate in (("shifted", np.roll(photographed_chart("D65"), 50, axis=1)),
                        ("noise", rng.uniform(0.05, 0.8, (400, 600, 3)))):
        path = tmp_path / f"{name}.exr"
        buf = oiio.ImageBuf(oiio.ImageSpec(600, 400, 3, oiio.FLOAT))
        buf.set_pixels(oiio.ROI(), plate.astype(np.float32))
        buf.write(str(path))
        code, _, err = run_cli(capsys, "plate", "calibrate", path, "--chart", "0,0,600,400", "--chart-name", CHART,
                               "--plate-colorspace", "ACEScg", "--out", tmp_path / f"{name}_cal.exr")
        assert code == 3 and "no ColorChecker there" in err, err
        assert not (tmp_path / f"{name}_cal.exr").exists()
