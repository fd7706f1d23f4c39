"""The spectral instrument: Smits upsampling, the simulator's bands, the fold back to RGB."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.color.spectral import colour, spectral_to_rgb
from usd_brdf.device.acquire import channels_color_space
from usd_brdf.device.plan import parse_plan
from usd_brdf.device.protocol import MAX_LINE, Command
from usd_brdf.device.simulator import Defects, SimulatedDevice, simulate_raw
from usd_brdf.models import get_model
from usd_brdf.models.spectral import DEFAULT_WAVELENGTHS_NM, SpectralModel, smits_basis, smits_coefficients
from usd_brdf.raw.spectral import samples_to_rgb

from ..conftest import plan_text

REC709 = "Linear Rec.709 (sRGB)"
PLAN = plan_text([(20, 0, range(0, 360, 30)), (50, 0, range(0, 360, 30))], step=10.0)


def test_vectorised_smits_matches_colour_science():
    rgb = np.random.default_rng(0).uniform(0.0, 4.0, (300, 3))
    lam = np.array(DEFAULT_WAVELENGTHS_NM)
    ours = smits_coefficients(rgb) @ smits_basis(lam)
    ref = np.array([[colour.recovery.RGB_to_sd_Smits1999(x)[w] for w in lam] for x in rgb])
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_grey_is_flat_and_spectra_are_non_negative():
    m = SpectralModel(get_model("silk_lining"))
    rng = np.random.default_rng(1)
    wi = rng.normal(size=(400, 3)); wo = rng.normal(size=(400, 3))
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
    wi /= np.linalg.norm(wi, axis=1, keepdims=True); wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    assert np.all(m.eval(wi, wo) >= 0.0)
    grey = smits_coefficients(np.array([[0.3, 0.3, 0.3]])) @ smits_basis(DEFAULT_WAVELENGTHS_NM)
    np.testing.assert_allclose(grey, 0.3, rtol=1e-3)


@pytest.mark.parametrize("material, median_bound", [("cotton_shirt", 0.01), ("wool_suit", 0.01), ("silk_lining", 0.03)])
def test_simulated_spectra_fold_back_near_the_rgb_model(tmp_path, material, median_bound):
    plan = parse_plan(PLAN, tmp_path / "p.toml")
    raw, truth = simulate_raw(material, plan.points, seed=2, defects=Defects(noise=0.0, outlier_rate=0.0),
                              wavelengths_nm=DEFAULT_WAVELENGTHS_NM)
    assert raw.channels == tuple(f"{w:g}nm" for w in DEFAULT_WAVELENGTHS_NM) and raw.color_space == "spectral"
    rgb = samples_to_rgb(raw, REC709)
    # truth: the RGB model at the reached geometry (no noise); Smits' round trip is approximate
    wi = np.stack([np.sin(raw.theta_i) * np.cos(raw.phi_i), np.sin(raw.theta_i) * np.sin(raw.phi_i),
                   np.cos(raw.theta_i)], axis=1)
    wo = np.stack([np.sin(raw.theta_o) * np.cos(raw.phi_o), np.sin(raw.theta_o) * np.sin(raw.phi_o),
                   np.cos(raw.theta_o)], axis=1)
    f_rgb = get_model(material).eval(wi, wo)
    rel = np.abs(rgb.values - f_rgb) / np.maximum(f_rgb, 1e-4)
    assert np.median(rel) < median_bound
    np.testing.assert_allclose(spectral_to_rgb(truth["f_true"], DEFAULT_WAVELENGTHS_NM, REC709),
                               spectral_to_rgb(raw.values, DEFAULT_WAVELENGTHS_NM, REC709), rtol=1e-9)


def test_a_spectral_device_reports_its_bands_and_replies_fit_a_line():
    lam = tuple(float(x) for x in np.linspace(380, 770, 40))
    dev = SimulatedDevice("silk_lining", wavelengths_nm=lam)
    status = dev.handle(Command(1, "STATUS", ()))
    channels = dict(f.split("=", 1) for f in status.fields)["channels"].split(",")
    assert channels == [f"{w:g}nm" for w in lam] and channels_color_space(tuple(channels)) == "spectral"
    dev.handle(Command(2, "HOME", ()))
    dev.handle(Command(3, "SRC", ("45", "0")))
    dev.handle(Command(4, "DET", ("45", "180")))
    reply = dev.handle(Command(5, "MEAS", ()))
    assert reply.ok and len(reply.encode()) <= MAX_LINE
    assert channels_color_space(("R", "G", "B")) == REC709


def test_bad_bands_are_refused():
    with pytest.raises(ValueError, match="wavelengths"):
        SpectralModel(get_model("lambert"), (700.0, 400.0))
