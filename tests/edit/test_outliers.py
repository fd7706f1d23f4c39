"""Outlier detection against simulated scans with known injected outliers.

The acceptance figures of the issue: noise 1%, outlier rates 0.2% to 2%, on
``silk_lining`` and a sharp GGX (alpha = 0.05): precision and recall >= 0.95, and no
genuine specular-peak sample flagged.
"""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.device.plan import load_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.edit.outliers import detect_outliers
from usd_brdf.frames import spherical_to_direction
from usd_brdf.raw import Flag, RawSamples
from tests.conftest import REPO

PRECISION_MIN = 0.95
RECALL_MIN = 0.95
PEAK_DEG = 4.0  # samples this close to the mirror direction are the specular peak


@pytest.fixture(scope="module")
def plan():
    return load_plan(REPO / "assets" / "plans" / "standard.toml")


def scores(raw, truth, flagged):
    true = np.array([k is not None for k in truth["outlier"]])
    tp = int((flagged & true).sum())
    precision = tp / max(int(flagged.sum()), 1)
    recall = tp / max(int(true.sum()), 1)
    wi = spherical_to_direction(raw.theta_i, raw.phi_i)
    wo = spherical_to_direction(raw.theta_o, raw.phi_o)
    mirror = wi * np.array([-1.0, -1.0, 1.0])
    peak = (np.degrees(np.arccos(np.clip(np.sum(mirror * wo, axis=1), -1, 1))) < PEAK_DEG) & ~true
    return precision, recall, int((flagged & peak).sum()), int(peak.sum())


@pytest.mark.parametrize("material", ["silk_lining", "ggx_sharp"])
@pytest.mark.parametrize("rate", [0.002, 0.005, 0.01, 0.02])
def test_precision_recall_and_peaks(material, rate, plan):
    raw, truth = simulate_raw(material, plan.points, seed=int(rate * 1e4), defects=Defects(noise=0.01, outlier_rate=rate))
    precision, recall, peak_flagged, peaks = scores(raw, truth, detect_outliers(raw))
    print(f"{material} rate {rate}: precision {precision:.4f} recall {recall:.4f} peak flagged {peak_flagged}/{peaks}")
    assert precision >= PRECISION_MIN and recall >= RECALL_MIN
    assert peaks > 100 and peak_flagged == 0


def test_clean_data_has_no_false_alarms(plan):
    raw, _ = simulate_raw("ggx_sharp", plan.points, seed=3, defects=Defects(noise=0.01, outlier_rate=0.0))
    assert detect_outliers(raw).sum() <= 2  # of 34k samples


def test_non_finite_and_saturated_are_not_used_as_neighbours():
    theta = np.radians(np.arange(0, 80, 2.5))
    n = len(theta)
    values = np.tile((0.2 + np.cos(theta))[:, None], (1, 3))
    values[10] = np.nan
    values[20] *= 8.0  # a spike
    raw = RawSamples(np.full(n, 0.5), np.zeros(n), theta, np.full(n, np.pi), values)
    flagged = detect_outliers(raw)
    assert flagged[20] and not flagged[10]  # NaN is NON_FINITE, not an automatic outlier
    assert raw.flags[10] & Flag.NON_FINITE
    assert flagged.sum() == 1


@pytest.mark.parametrize("material", ["silk_lining", "cotton_shirt", "wool_suit", "ggx"])
def test_a_coarse_scan_never_takes_its_highlights_for_outliers(material):
    # The quick plan samples theta_o every 10 deg: a highlight spans one or two samples.
    coarse = load_plan(REPO / "assets" / "plans" / "quick.toml")
    raw, _ = simulate_raw(material, coarse.points, seed=3, defects=Defects(noise=0.01, outlier_rate=0.0))
    assert detect_outliers(raw).sum() == 0
