"""The incident-light meter: illuminance of a lat-long probe on a plane, and the scale to a reading."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.lighting import LightingError
from usd_brdf.lighting.meter import illuminance, scale_to_reading


def test_a_uniform_sky_gives_pi_times_its_radiance_on_any_plane():
    probe = np.full((256, 512, 3), 2.0, np.float32)
    for normal in ((0, 1, 0), (1, 0, 0), (0, -1, 0), (0.3, 0.2, -0.9)):
        np.testing.assert_allclose(illuminance(probe, normal), 2.0 * np.pi, rtol=2e-3)


def test_only_the_upper_hemisphere_reaches_a_plane_facing_up():
    probe = np.zeros((256, 512, 3), np.float32)
    probe[128:] = 5.0                                          # the ground half (below the horizon)
    np.testing.assert_allclose(illuminance(probe), 0.0, atol=1e-9)
    np.testing.assert_allclose(illuminance(probe, (0, -1, 0)), 5.0 * np.pi, rtol=2e-3)


def test_the_probe_is_scaled_to_the_reading():
    rng = np.random.default_rng(1)
    probe = rng.uniform(0.1, 3.0, (128, 256, 3)).astype(np.float32)
    scaled, scale = scale_to_reading(probe, 10.0)
    assert float(illuminance(scaled) @ np.array([0.2126, 0.7152, 0.0722])) == pytest.approx(10.0, rel=1e-5)
    np.testing.assert_allclose(scaled, probe * scale, rtol=1e-6)


def test_a_colour_meter_reading_also_white_balances_the_probe():
    rng = np.random.default_rng(2)
    truth = rng.uniform(0.1, 3.0, (128, 256, 3)).astype(np.float32)
    tinted = truth * np.array([0.9, 1.1, 1.3], np.float32) * 7.0          # a response recovered with a cast
    scaled, scale = scale_to_reading(tinted, illuminance(truth))
    np.testing.assert_allclose(scaled, truth, rtol=1e-5)
    np.testing.assert_allclose(scale, 1.0 / (7.0 * np.array([0.9, 1.1, 1.3])), rtol=1e-5)
    with pytest.raises(LightingError, match="3 channel irradiances"):
        scale_to_reading(tinted, [1.0, 2.0])


def test_a_black_sky_cannot_be_scaled():
    with pytest.raises(LightingError, match="no light"):
        scale_to_reading(np.zeros((64, 128, 3), np.float32), 1.0)
