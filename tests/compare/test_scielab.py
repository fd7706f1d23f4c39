"""S-CIELAB: flat fields pass unchanged, pixel noise is discounted, area colour errors are not."""

from __future__ import annotations

import numpy as np

from usd_brdf.compare.metrics import delta_e_2000_map
from usd_brdf.compare.scielab import channel_kernels, scielab_filter


def _grey_xyz(shape=(96, 96), y=0.2):
    white = np.array([0.95047, 1.0, 1.08883])
    return np.broadcast_to(white * y, shape + (3,)).copy()


def test_every_kernel_has_unit_sum_and_one_degree_of_support():
    for kernels in channel_kernels(67.0):
        assert abs(sum(w * k.sum() for k, w in kernels) - 1.0) < 1e-3      # weights sum to one
        assert all(len(k) == 67 for k, _ in kernels)


def test_a_flat_field_is_unchanged():
    xyz = _grey_xyz()
    np.testing.assert_allclose(scielab_filter(xyz, 67.0), xyz, rtol=1e-3)


def test_pixel_noise_counts_far_less_than_per_pixel():
    rng = np.random.default_rng(0)
    ref = _grey_xyz()
    noisy = ref * (1.0 + 0.08 * rng.standard_normal(ref.shape[:2] + (1,)))
    per_pixel = delta_e_2000_map(ref, noisy, spatial=False).mean()
    spatial = delta_e_2000_map(ref, noisy).mean()
    assert per_pixel > 1.0
    assert spatial < 0.35 * per_pixel


def test_an_area_colour_shift_is_not_filtered_away():
    ref = _grey_xyz()
    shifted = ref.copy()
    shifted[..., 2] *= 0.85                            # a warmer cast over the whole frame
    per_pixel = delta_e_2000_map(ref, shifted, spatial=False).mean()
    spatial = delta_e_2000_map(ref, shifted).mean()
    assert per_pixel > 3.0
    assert abs(spatial - per_pixel) < 0.05 * per_pixel


def test_with_a_mask_what_lies_outside_does_not_bleed_in():
    ref = _grey_xyz()
    test = ref.copy()
    test[:, 60:] *= 3.0                                  # a background the plate clipped differently
    mask = np.zeros(ref.shape[:2], bool)
    mask[:, :56] = True                                  # the region under approval stops short of it
    bled = delta_e_2000_map(ref, test)[mask]
    kept = delta_e_2000_map(ref, test, mask=mask)[mask]
    assert bled.max() > 1.0
    assert kept.max() < 1e-3
