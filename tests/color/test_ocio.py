"""OCIO: config selection, conversions (round trips, a published matrix), display
transforms, luminance, table conversion."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.color import ACESCG, DEFAULT_CONFIG_URI, LINEAR_REC709
from usd_brdf.color.ocio import (ColorError, config_uri, convert, convert_table, display_to_xyz, display_view,
                                 get_config, luminance, matrix, working_space)

ROUND_TRIP = 1e-5
# Rec.709 (D65) -> ACEScg (AP1, D60), Bradford adaptation: the matrix published with ACES
# (S-2014-004 / aces-dev), rounded to 4 decimals.
REC709_TO_ACESCG = np.array([[0.6131, 0.3395, 0.0474], [0.0702, 0.9164, 0.0135], [0.0206, 0.1096, 0.8698]])


def test_the_default_config_is_pinned_and_ocio_overrides(monkeypatch):
    monkeypatch.delenv("OCIO", raising=False)
    assert config_uri() == DEFAULT_CONFIG_URI and working_space() == ACESCG
    monkeypatch.setenv("OCIO", "ocio://studio-config-latest")
    assert config_uri() == "ocio://studio-config-latest"
    assert config_uri("ocio://cg-config-latest") == "ocio://cg-config-latest"
    with pytest.raises(ColorError, match="not a usable OCIO config"):
        get_config("/nonexistent/config.ocio")


def test_rec709_to_acescg_matches_the_published_matrix():
    assert np.allclose(matrix(LINEAR_REC709, ACESCG), REC709_TO_ACESCG, atol=1e-4)
    white = convert(np.ones((1, 3)), LINEAR_REC709, ACESCG)
    assert np.allclose(white, 1.0, atol=1e-4)              # white stays white (chromatic adaptation)


@pytest.mark.parametrize("src, dst", [(LINEAR_REC709, ACESCG), (ACESCG, "ACES2065-1"),
                                      ("sRGB Encoded Rec.709 (sRGB)", LINEAR_REC709), (ACESCG, "ACEScct")])
def test_forward_then_inverse_is_the_identity(src, dst):
    rng = np.random.default_rng(0)
    image = rng.random((16, 16, 3)).astype(np.float32)
    back = convert(convert(image, src, dst), dst, src)
    assert np.allclose(back, image, atol=ROUND_TRIP)


def test_srgb_encoding_is_the_iec_curve():
    v = np.array([[0.0, 0.04045, 0.5]], np.float32)
    linear = convert(np.repeat(v[..., None], 3, -1).reshape(-1, 3), "sRGB Encoded Rec.709 (sRGB)", LINEAR_REC709)
    expected = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).ravel()
    assert np.allclose(linear[:, 0], expected, atol=1e-5)


def test_display_view_and_back_to_xyz():
    grey = np.full((1, 3), 0.18, np.float32)
    shown = display_view(grey, ACESCG)                      # sRGB - Display, ACES 1.0 - SDR Video
    assert 0.3 < shown[0, 0] < 0.45 and np.allclose(shown, shown[0, 0], atol=1e-4)
    raw = display_view(grey, LINEAR_REC709, view="Un-tone-mapped")
    assert np.allclose(raw, ((1.055 * 0.18 ** (1 / 2.4)) - 0.055), atol=2e-3)   # sRGB-encoded 18%
    white = display_to_xyz(np.ones((1, 3), np.float32), "sRGB - Display")
    assert np.allclose(white, [[0.9505, 1.0, 1.089]], atol=2e-3)              # D65, Y = 1
    with pytest.raises(ColorError, match="has no view"):
        display_view(grey, ACESCG, view="Nope")
    with pytest.raises(ColorError, match="unknown colour space"):
        convert(grey, "NotASpace", ACESCG)


def test_luminance_is_cie_y():
    rgb = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(luminance(rgb, LINEAR_REC709), [0.2126, 0.7152, 0.0722])
    acescg = convert(rgb, LINEAR_REC709, ACESCG)
    assert np.allclose(luminance(acescg, ACESCG), [0.2126, 0.7152, 0.0722], atol=1e-4)


def test_tables_convert_between_colour_spaces():
    from usd_brdf.models import get_model
    from usd_brdf.table import BrdfTable

    table = BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoingIsotropic", (4, 8, 8))
    converted = convert_table(table, ACESCG)
    assert converted.color_space == ACESCG
    assert np.allclose(converted.values, np.maximum(table.values @ matrix(LINEAR_REC709, ACESCG).T, 0), rtol=1e-5)
    back = convert_table(converted, LINEAR_REC709)
    assert np.allclose(back.values, table.values, rtol=1e-4, atol=1e-6)
