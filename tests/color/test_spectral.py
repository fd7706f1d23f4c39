"""Spectral to RGB: a known reflectance, flat spectra, and colour-science's own integrator."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from usd_brdf.color.spectral import ColorError, spectral_to_rgb

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour

LAM = np.arange(380.0, 731.0, 10.0)
PATCHES = colour.SDS_COLOURCHECKERS["BabelColor Average"]


def reflectance(name):
    sd = PATCHES[name]
    return np.interp(LAM, sd.wavelengths, sd.values)


def test_dark_skin_matches_its_published_srgb():
    # BabelColor's ColorChecker average, patch 1 "dark skin": sRGB (115, 82, 68) under D65.
    rgb = spectral_to_rgb(reflectance("dark skin")[None] / np.pi, LAM, "Linear Rec.709 (sRGB)")[0] * np.pi
    encoded = colour.cctf_encoding(np.clip(rgb, 0, 1), "sRGB") * 255
    assert np.allclose(encoded, [115, 82, 68], atol=1.0)


def test_all_patches_agree_with_colour_science_integration():
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    d65 = colour.SDS_ILLUMINANTS["D65"]
    for name, sd in PATCHES.items():
        ours = spectral_to_rgb(reflectance(name)[None], LAM, "Linear Rec.709 (sRGB)")[0]
        with warnings.catch_warnings():  # colour notes how it trims the patch to the CMFs' range
            warnings.simplefilter("ignore")
            xyz = colour.sd_to_XYZ(sd, cmfs, d65) / 100.0
            ref = colour.XYZ_to_RGB(xyz, "sRGB")
        assert np.allclose(ours, ref, atol=5e-3), name


def test_flat_spectra_are_grey_in_every_space():
    for space in ("Linear Rec.709 (sRGB)", "ACEScg", "Linear Rec.2020", "Linear P3-D65"):
        assert np.allclose(spectral_to_rgb(np.full((1, len(LAM)), 0.25), LAM, space), 0.25, rtol=1e-9), space


def test_bad_requests():
    with pytest.raises(ColorError, match="supported"):
        spectral_to_rgb(np.ones((1, 3)), np.array([400.0, 500.0, 600.0]), "Kodak 2383")
    with pytest.raises(ColorError, match="increasing"):
        spectral_to_rgb(np.ones((1, 2)), np.array([500.0, 400.0]), "ACEScg")
    with pytest.raises(ColorError, match="outside"):
        spectral_to_rgb(np.ones((1, 2)), np.array([200.0, 300.0]), "ACEScg")


def test_one_colour_error_class_for_ocio_and_spectral_conversions():
    from usd_brdf.color import ocio, spectral
    from usd_brdf.errors import ColorError, UsdBrdfError

    assert spectral.ColorError is ocio.ColorError is ColorError and issubclass(ColorError, UsdBrdfError)
