"""The simulated camera: the plate's encoding and noise, the bracket's response and times."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.color.ocio import convert
from usd_brdf.demo.photography import PLATE_COLORSPACE, Sensor, exposure_for, photograph, response, shoot_bracket

LIN = "Linear Rec.709 (sRGB)"


def test_sensor_noise_is_shot_noise_plus_read_noise():
    rng = np.random.default_rng(0)
    sensor = Sensor(40000.0, 3.0)
    grey = sensor.expose(np.full(200000, 0.18), rng)
    assert grey.std() / 0.18 == pytest.approx(np.sqrt(0.18 / 40000.0) / 0.18, rel=0.02)   # about 1.2%
    black = sensor.expose(np.zeros(200000), rng)
    assert black.std() == pytest.approx(3.0 / 40000.0, rel=0.02)


def test_the_plate_is_srgb_encoded_radiance_times_the_exposure():
    radiance = np.linspace(0.01, 1.5, 64 * 64 * 3, dtype=np.float32).reshape(64, 64, 3)
    codes = photograph(radiance, LIN, exposure=0.8, seed=1)
    assert codes.dtype == np.uint8
    decoded = convert(codes.astype(np.float32) / 255.0, PLATE_COLORSPACE, LIN)
    expected = np.clip(radiance * 0.8, 0.0, 1.0)
    bright = expected > 0.05
    rel = np.abs(decoded[bright] - expected[bright]) / expected[bright]
    assert np.median(rel) < 0.01 and rel.max() < 0.08              # 8-bit steps and 1% noise
    assert codes[radiance * 0.8 > 1.05].min() == 255              # clipped at white


def test_the_exposure_keeps_the_subjects_highlights_below_white():
    radiance = np.random.default_rng(2).uniform(0.0, 4.0, (32, 32, 3))
    mask = np.zeros((32, 32), bool)
    mask[8:24, 8:24] = True
    k = exposure_for(radiance, mask)
    assert np.percentile(radiance.max(axis=-1)[mask] * k, 99) == pytest.approx(0.9)


def test_the_bracket_response_is_monotone_with_a_linear_toe_and_white_at_one():
    x = np.linspace(0.0, 1.0, 1001)
    y = response(x)
    assert y[0] == 0.0 and y[-1] == pytest.approx(1.0)
    assert np.all(np.diff(y) > 0)
    assert response(np.array([1e-4]))[0] < 0.01                   # read noise stays in the blacks


def test_the_bracket_steps_two_stops_over_twenty():
    frames, times = shoot_bracket(np.full((8, 8, 3), 0.05), stops=20, step=2)
    assert len(frames) == 11 and frames[0].dtype == np.uint8
    np.testing.assert_allclose(np.log2(times[:-1] / times[1:]), 2.0)
    assert frames[0].mean() > frames[-1].mean()
