"""Outlier detection against simulated scans with known injected outliers.

The acceptance figures of the issue: noise 1%, outlier rates 0.2% to 2%, on
``silk_lining`` and a sharp GGX (alpha = 0.05): precision and recall >= 0.95, and no
genuine specular-peak sample flagged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from usd_brdf.device.plan import load_plan, parse_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.edit.outliers import detect_outliers
from usd_brdf.frames import spherical_to_direction
from usd_brdf.raw import Flag, RawSamples
from tests.conftest import REPO, plan_text

PRECISION_MIN = 0.95
RECALL_MIN = 0.95
PEAK_DEG = 4.0  # samples this close to the mirror direction are the specular peak


@pytest.fixture(scope="module")
def full_plan():
    return load_plan(REPO / "assets" / "plans" / "standard.toml")


@pytest.fixture(scope="module")
def plan(full_plan):
    """The shipped standard plan's geometry (24 planes, theta_o every 2.5 deg to 85 deg) at
    half its incident directions: the pole and phi_i 0, 90, 180, 270 deg of each theta_i
    ring (21 of 41, ~17,600 samples; ~90 outliers at 0.5%). At 0.2% the whole plan is used
    (~35-70 outliers: on the half plan one miss in ~19 is recall 0.947)."""
    full = full_plan
    planes = [float(p) for p in range(0, 360, 15)]
    incidents = sorted({(round(float(np.degrees(p.theta_i)), 3), round(float(np.degrees(p.phi_i)), 3) % 360.0)
                        for p in full.points})
    keep = [(t, ph, planes) for t, ph in incidents if t == 0.0 or ph % 90.0 == 0.0]
    return parse_plan(plan_text(keep, step=2.5, stop=85.0, name="standard-half"), Path("standard-half.toml"))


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
def test_precision_recall_and_peaks(material, rate, plan, full_plan):
    plan = full_plan if rate < 0.005 else plan
    raw, truth = simulate_raw(material, plan.points, seed=int(rate * 1e4), defects=Defects(noise=0.01, outlier_rate=rate))
    precision, recall, peak_flagged, peaks = scores(raw, truth, detect_outliers(raw))
    print(f"{material} rate {rate}: precision {precision:.4f} recall {recall:.4f} peak flagged {peak_flagged}/{peaks}")
    assert precision >= PRECISION_MIN and recall >= RECALL_MIN
    assert peaks > 50 and peak_flagged == 0   # the half plan holds ~68 peak samples, the whole one ~130


def test_clean_data_has_no_false_alarms(plan):
    raw, _ = simulate_raw("ggx_sharp", plan.points, seed=3, defects=Defects(noise=0.01, outlier_rate=0.0))
    assert detect_outliers(raw).sum() <= 1  # of 17.6k samples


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


# --- irregular scans shaped like real instrument logs (issue 16, point 6) -------------------

GRAZING_DEG = 75.0
FALSE_FLAGS_MAX = 0.005


@pytest.fixture(scope="module")
def irregular_fabric_plan():
    """The shipped irregular fabric plan's azimuths, holes and jitter on 3 of its 9 directions."""
    import dataclasses

    from usd_brdf.device.irregular import irregular_plan_text
    from usd_brdf.device.plan import parse_plan
    from tests.resample.test_irregular import _make_plans

    spec = dataclasses.replace(_make_plans()["irregular_fabric"], incidents=((0.0, 0.0), (25.0, 95.0), (50.0, 30.0)))
    return parse_plan(irregular_plan_text(spec), Path("reduced.toml"))


def _grazing(raw, truth):
    return (np.degrees(raw.theta_o) > GRAZING_DEG) & ~np.array([k is not None for k in truth["outlier"]])


@pytest.mark.parametrize("material", ["silk_lining", "cotton_shirt", "wool_suit"])
@pytest.mark.parametrize("rate", [0.002, 0.02])
def test_irregular_scans_precision_recall_peaks_and_grazing(material, rate, irregular_fabric_plan):
    raw, truth = simulate_raw(material, irregular_fabric_plan.points, seed=int(rate * 1e4) + 1,
                              defects=Defects(noise=0.01, outlier_rate=rate, jitter_deg=0.1))
    flagged = detect_outliers(raw)
    precision, recall, peak_flagged, peaks = scores(raw, truth, flagged)
    assert precision >= PRECISION_MIN and recall >= RECALL_MIN, (precision, recall)
    assert peaks > 10 and peak_flagged == 0
    assert not np.any(flagged & _grazing(raw, truth))


@pytest.mark.parametrize("material", ["silk_lining", "cotton_shirt", "wool_suit", "coating"])
def test_clean_irregular_scans_are_hardly_flagged(material, irregular_fabric_plan):
    plan = load_plan(REPO / "assets" / "plans" / "irregular_coating.toml") if material == "coating" \
        else irregular_fabric_plan
    raw, truth = simulate_raw(material, plan.points, seed=1, defects=Defects(noise=0.01, outlier_rate=0.0, jitter_deg=0.1))
    flagged = detect_outliers(raw)
    assert flagged.mean() <= FALSE_FLAGS_MAX and not np.any(flagged & _grazing(raw, truth))
    assert scores(raw, truth, flagged)[2] == 0


def test_two_close_azimuths_are_two_planes_and_a_sample_beyond_a_hole_is_not_judged():
    theta = np.radians(np.arange(0.0, 80.0, 2.5))
    a = 0.05 + np.cos(theta) ** 4          # plane 1 at phi_o 190 deg
    b = 0.5 * a                            # plane 2 at 191.5 deg: same stations, half the value
    th = np.concatenate([theta + 1e-3, theta[2:]])
    ph = np.radians(np.concatenate([np.full(len(theta), 190.0), np.full(len(theta) - 2, 191.5)]))
    v = np.concatenate([a, b[2:]])
    lone = np.radians(85.0)                # after a 10-station hole, well above the trend
    th, ph, v = np.append(th, lone), np.append(ph, np.radians(190.0)), np.append(v, 0.4)
    keep = (th < np.radians(40)) | (th > np.radians(84))  # the hole: 40-82.5 deg missing in both planes
    raw = RawSamples(np.full(keep.sum(), 0.6), np.zeros(keep.sum()), th[keep], ph[keep],
                     np.tile(v[keep, None], (1, 3)))
    assert detect_outliers(raw).sum() == 0


@pytest.mark.parametrize("rate", [0.002, 0.02])
def test_the_sparse_coating_scan_is_judged_across_planes(rate):
    """theta_o every 10 deg: the hemisphere fit of usd_brdf.edit.sparse, the specular lobe
    judged in the half-vector domain. Each of 4 scans (a 0.2% scan holds only ~4 outliers, so
    one miss is 0.75): precision and recall >= 0.95, no specular-core or grazing sample
    flagged. (Before the lobe judge, single scans fell to recall 0.75 at 0.2%, 0.969 at 2%;
    benchmarks/bench_outliers.py measures 8 scans per rate for docs/resampling.md.)"""
    plan = load_plan(REPO / "assets" / "plans" / "irregular_coating.toml")
    for seed in (1, 2, 3, 4):
        raw, truth = simulate_raw("coating", plan.points, seed=seed * 100 + int(rate * 1e4),
                                  defects=Defects(noise=0.01, outlier_rate=rate, jitter_deg=0.1))
        flagged = detect_outliers(raw)
        precision, recall, peak_flagged, _ = scores(raw, truth, flagged)
        assert precision >= PRECISION_MIN and recall >= RECALL_MIN, (seed, precision, recall)
        assert peak_flagged == 0 and not np.any(flagged & _grazing(raw, truth))


def test_the_lobe_judge_leaves_a_few_plane_scan_to_its_runs():
    """The tidy quick plan (8 planes, 45 deg apart) is sparse too, but too few of its planes
    cross the lobe for a fit there: its flags are those of the run judge, as before."""
    from usd_brdf.edit.sparse import LOBE_PLANE_GAP_DEG, _plane_gap_deg, is_sparse
    from usd_brdf.raw.structure import incident_directions

    raw, _ = simulate_raw("coating", load_plan(REPO / "assets" / "plans" / "quick.toml").points, seed=1)
    groups = incident_directions(raw)
    assert all(is_sparse(raw, g) and _plane_gap_deg(g) > LOBE_PLANE_GAP_DEG for g in groups)
    coating = load_plan(REPO / "assets" / "plans" / "irregular_coating.toml")
    raw, _ = simulate_raw("coating", coating.points, seed=1, defects=Defects(jitter_deg=0.1))
    assert all(_plane_gap_deg(g) <= LOBE_PLANE_GAP_DEG for g in incident_directions(raw))


def test_a_spike_at_the_pole_is_judged_against_its_replicates():
    """Every azimuth run of a sparse scan starts at theta_o 0: there a spike is compared with
    the same direction measured by the other runs, even where its own run (whose end doubles
    the tolerance) would let an x4 spike pass. Seeds whose scans hold such spikes."""
    plan = load_plan(REPO / "assets" / "plans" / "irregular_coating.toml")
    found = 0
    for seed, rate in ((350, 0.005), (550, 0.01), (400, 0.02), (500, 0.02)):
        raw, truth = simulate_raw("coating", plan.points, seed=seed, defects=Defects(
            noise=0.01, outlier_rate=rate, jitter_deg=0.1))
        at_pole = np.array([k is not None for k in truth["outlier"]]) & (np.degrees(raw.theta_o) < 0.5)
        flagged = detect_outliers(raw)
        assert np.all(flagged[at_pole]), np.flatnonzero(at_pole & ~flagged)
        assert not np.any(flagged & (np.degrees(raw.theta_o) < 0.5) & ~at_pole)
        found += int(at_pole.sum())
    assert found >= 4


def test_a_run_end_behind_two_outliers_is_not_judged():
    """A genuine last sample (theta_o 85 deg) whose two run neighbours are a spike and a
    drop-out: with them set aside its next genuine neighbours are 7.5 and 10 deg away, too
    far for a prediction, so it must not be flagged (it was, on 2 of 12 silk scans of the
    fabric plan, where the planes either side differ by 2x and cannot vouch for it)."""
    theta = np.radians(np.arange(0.0, 85.1, 2.5))
    n = len(theta)
    th = np.tile(theta, 3)
    ph = np.repeat(np.radians([200.0, 210.0, 220.0]), n)
    v = np.concatenate([(0.1 + 0.3 * np.sin(theta) ** 2) * 2.0 ** k for k in range(3)])  # sheen rising to grazing
    spike, drop = 2 * n - 3, 2 * n - 2          # the middle plane at 80 and 82.5 deg; its genuine end at 85
    v[spike] *= 6.0
    v[drop] *= 0.03
    raw = RawSamples(np.full(3 * n, np.radians(25.0)), np.zeros(3 * n), th, ph, np.tile(v[:, None], (1, 3)))
    assert np.flatnonzero(detect_outliers(raw)).tolist() == [spike, drop]


@pytest.mark.parametrize("seed, rate", [(850, 0.005), (900, 0.01), (520, 0.002)])
def test_the_coating_lobe_edge_and_outer_station_are_not_flagged(seed, rate):
    """Scans of benchmarks/bench_outliers.py where the lobe fit (a local quadratic of
    log(f cos theta_o) in the half vector's disk) overshot the peak at the lobe's edge and
    flagged genuine samples in the plane of incidence 4.9 deg from the mirror direction
    (seeds 850 and 900, theta_o 79.8 and 69.9 deg), and where a spike on the outer
    station at half vector 9 deg is found only if the lobe fit does not widen its
    threshold there (seed 520: 4 outliers, so one miss is recall 0.75)."""
    plan = load_plan(REPO / "assets" / "plans" / "irregular_coating.toml")
    raw, truth = simulate_raw("coating", plan.points, seed=seed,
                              defects=Defects(noise=0.01, outlier_rate=rate, jitter_deg=0.1))
    flagged = detect_outliers(raw)
    precision, recall, peak_flagged, _ = scores(raw, truth, flagged)
    assert precision == 1.0 and recall >= RECALL_MIN, (precision, recall)
    assert peak_flagged == 0 and not np.any(flagged & _grazing(raw, truth))
