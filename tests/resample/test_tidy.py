"""Tidy scans (the simulator's plans: constant, evenly spaced planes over the whole
hemisphere, theta_o every 2.5 deg) take none of the irregular-scan rules of
usd_brdf.resample.nurbs, so their tables are the ones of the code before those rules
(issue 16: "today's tidy-scan figures must not get worse") except at the run ends,
where the grazing rule (a jittered last sample covers its station) fixes a 9x error.

The gates: near-duplicate merging finds nothing to merge; every gap of a run is
bridged by the run's own curve (excluded outliers, the retro-reflection blind spot);
the loft is never clipped (its runs are evenly spaced). An irregular scan takes each
rule, so the gates are not simply off. test_accuracy checks the reduced-size figures
against the ones measured before the rules.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.device.irregular import irregular_plan_text
from usd_brdf.device.plan import parse_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.resample import accuracy, nurbs
from usd_brdf.resample.scan import prepare_scan
from tests.resample.helpers import cleaned_scan

INCIDENTS = [(0.0, 0.0), (30.0, 0.0), (60.0, 90.0)]


def _gates(scan):
    """Per incident direction: (merges, interior holes, fraction of directions the loft clips)."""
    tol = nurbs.MERGE_STEPS * scan.theta_step
    merges = sum(int(np.any(np.diff(np.sort(scan.theta_o[r.index])) <= tol)) for r in scan.runs)
    stations = nurbs._stations(scan)
    covered = nurbs.run_coverage(scan, stations)
    last = np.array([scan.theta_o[r.index].max() for r in scan.runs])
    holes = int(np.sum(~covered & (stations[None, :] < last[:, None])))
    surf = nurbs.loft_channel(scan, 0)
    wo = accuracy.random_outgoing(np.random.default_rng(0), 4000, 89.0)
    return merges, holes, float(surf.uneven(wo).mean())


@pytest.fixture(scope="module")
def tidy():
    raw, truth = cleaned_scan("silk_lining", INCIDENTS, seed=2)
    return raw, truth


def test_a_tidy_scan_takes_none_of_the_irregular_rules(tidy):
    raw, truth = tidy
    assert (raw.flags != 0).sum() > 0, "the scan should hold flagged outliers (gaps the run's curve bridges)"
    for scan in prepare_scan(raw):
        merges, holes, clipped = _gates(scan)
        assert (merges, holes, clipped) == (0, 0, 0.0), (np.degrees(scan.theta_i), merges, holes, clipped)


def test_merge_stations_returns_distinct_samples_as_they_are():
    u = np.array([0.1, 0.2, 0.3])
    v = np.array([[1.0], [2.0], [3.0]])
    w = np.array([1.0, 2.0, 3.0])
    mu, mv, mw = nurbs.merge_stations(u, v, w, tol=0.01)
    assert np.array_equal(mu, u) and np.array_equal(mv, v) and np.array_equal(mw, w)   # bit for bit


def test_an_irregular_scan_takes_the_rules():
    from tests.resample.test_irregular import _make_plans

    spec = dataclasses.replace(_make_plans()["irregular_fabric"], incidents=((25.0, 95.0), (50.0, 140.0)))
    plan = parse_plan(irregular_plan_text(spec), Path("reduced.toml"))
    raw, _ = simulate_raw("cotton_shirt", plan.points, seed=1, defects=Defects(jitter_deg=0.1))
    gates = [_gates(scan) for scan in prepare_scan(raw)]
    assert all(holes > 0 for _, holes, _ in gates), gates          # the plan's holes are filled from neighbours
    assert all(0.05 < clipped < 1.0 for _, _, clipped in gates), gates   # uneven azimuths: the loft is bounded


def test_a_blind_spot_gap_is_bridged_and_a_hole_is_not():
    """A run at theta_i 30 deg with its samples 22.5-37.5 deg missing: on the plane of
    incidence (through the retro-reflection direction) the run's own curve bridges the
    gap; 90 deg away from it, the same gap is a hole (filled from the neighbours)."""
    theta = np.radians(np.arange(0.0, 85.1, 2.5))
    theta = theta[(theta < np.radians(22)) | (theta > np.radians(38))]
    wi = np.array([np.sin(np.radians(30.0)), 0.0, np.cos(np.radians(30.0))])
    gap = int(np.argmax(np.diff(theta)))                           # 20 -> 40 deg
    assert nurbs._blind_spot(theta, 0.0, wi)[gap]                  # phi_o = phi_i: past the retro direction
    assert not nurbs._blind_spot(theta, np.pi / 2, wi)[gap]
    assert not nurbs._blind_spot(theta, 0.0, -wi * [1, 1, -1])[gap]   # theta_i 30 deg the other way: far from it
