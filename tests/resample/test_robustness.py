"""The NURBS method on imperfect scans: isotropic completion, near-duplicate samples,
holes and short runs, grazing last stations, fallbacks that are recorded, never a
non-finite value."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.device.plan import load_plan
from usd_brdf.device.simulator import simulate_raw
from usd_brdf.models import get_model
from usd_brdf.raw import RawSamples
from usd_brdf.resample import accuracy, parse_grid, resample
from usd_brdf.resample.grid import build_grid
from usd_brdf.resample.nurbs import merge_stations
from usd_brdf.resample.pipeline import read_incident
from usd_brdf.resample.scan import prepare_scan
from usd_brdf.resample.symmetry import half_hemisphere, mirror_isotropic
from tests.conftest import REPO, run_cli
from tests.resample.helpers import cleaned_scan


def _half_scan(theta_i_deg=40.0, phi_i_deg=30.0):
    rng = np.random.default_rng(2)
    planes = phi_i_deg + 180.0 + np.sort(rng.uniform(0.0, 180.0, 12))
    theta = np.arange(5.0, 81.0, 5.0)
    t, p = np.meshgrid(theta, planes, indexing="ij")
    n = t.size
    return RawSamples(np.full(n, np.radians(theta_i_deg)), np.full(n, np.radians(phi_i_deg)), np.radians(t.ravel()),
                      np.mod(np.radians(p.ravel()), 2 * np.pi), rng.uniform(0.1, 1.0, (n, 3)))


def test_a_half_scan_is_detected_and_mirrored_about_the_plane_of_incidence():
    raw = _half_scan()
    assert half_hemisphere(raw)
    full, added = mirror_isotropic(raw)
    assert added == len(raw) and len(full) == 2 * len(raw)
    mirrored = full.phi_o[len(raw):]
    expected = np.mod(2 * raw.phi_i - raw.phi_o, 2 * np.pi)
    assert np.allclose(mirrored, expected) and np.array_equal(full.values[len(raw):], raw.values)
    assert len(np.unique(full.ids)) == len(full) and full.provenance["mirrored_samples"] == added
    assert not half_hemisphere(full)
    again, more = mirror_isotropic(full)            # a full scan: nothing left to complete
    assert more == 0 and again is full


def test_merge_stations_takes_the_weighted_mean_of_near_duplicates():
    u = np.array([0.10, 0.1001, 0.30, 0.50, 0.5002])
    v = np.array([[1.0], [3.0], [5.0], [7.0], [9.0]])
    w = np.array([1.0, 1.0, 2.0, 1.0, 3.0])
    mu, mv, mw = merge_stations(u, v, w, tol=0.01)
    assert len(mu) == 3
    assert mv[:, 0] == pytest.approx([2.0, 5.0, (7 + 81) / 10])
    assert mw == pytest.approx([np.sqrt(2.0), 2.0, np.sqrt(10.0)])


def test_planes_a_fraction_of_a_degree_apart_do_not_make_the_loft_ring():
    """Runs merged from planes 0.6 deg apart hold near-duplicate theta_o readings; a spline
    forced through each of them rang to radii of 1,700 (f off by e^1700) before they were merged."""
    planes = sorted({p for q in range(0, 360, 12) for p in (q, q + 0.6)})
    raw, _ = cleaned_scan("cotton_shirt", [(30.0, 0.0)], planes=[float(p) for p in planes], step=2.5)
    param, axes = parse_grid("theta_i=30:30:1,phi_i=0:360:90,theta_o=0:88:2,phi_o=0:360:4")
    table = resample(raw, param, axes, workers=2)
    err = accuracy.summary(accuracy.held_out_error(table, get_model("cotton_shirt"), [(np.radians(30), 0.0)],
                                                   n=1500, seed=1))
    assert err["median"] < 0.01 and err["p95"] < 0.03, err


def test_the_table_passes_through_jittered_last_stations():
    """The demo's own silk scan, where jitter leaves some runs' last sample a few hundredths of
    a degree short of 85: the table once read 9x the measured value there (0.118 for 1.015)."""
    plan = load_plan(REPO / "assets" / "plans" / "demo_quick.toml")
    points = [p for p in plan.points if abs(np.degrees(p.theta_i) - 45.0) < 1 and
              round(np.degrees(p.phi_i)) in (225, 315)]
    raw, _ = simulate_raw("silk_lining", points, seed=0)
    param, axes = build_grid({"theta_i": [45.0], "phi_i": [225.0, 315.0], "theta_o": "0:89:1", "phi_o": "0:360:2"})
    table = resample(raw, param, axes, workers=2)
    err = accuracy.last_station_error(table, get_model("silk_lining"), raw)
    assert np.median(err) <= 0.03 and np.percentile(err, 95) <= 0.10, (np.median(err), np.percentile(err, 95))


def test_a_direction_the_nurbs_method_cannot_loft_falls_back_and_says_so(capsys, tmp_path):
    raw, _ = cleaned_scan("cotton_shirt", [(30.0, 0.0), (50.0, 0.0)], planes=[0.0, 90.0, 180.0, 270.0], step=5.0)
    keep = ~((np.abs(np.degrees(raw.theta_i) - 50.0) < 1) & (np.degrees(raw.phi_o) > 100))   # 50 deg: 2 runs left
    sub = RawSamples(raw.theta_i[keep], raw.phi_i[keep], raw.theta_o[keep], raw.phi_o[keep], raw.values[keep],
                     sigma=raw.sigma[keep], ids=raw.ids[keep], flags=raw.flags[keep])
    scans = prepare_scan(sub)
    wo = accuracy.random_outgoing(np.random.default_rng(0), 500)
    f, diag = read_incident(scans[1], wo, "nurbs", "log")
    assert np.all(np.isfinite(f)) and np.all(f >= 0)
    assert diag["fallback"]["fraction"] == 1.0 and "needs 3 runs" in diag["fallback"]["reason"]

    from usd_brdf.raw import write_raw_npz

    write_raw_npz(sub, tmp_path / "raw.npz")
    code, out, err = run_cli(capsys, "resample", tmp_path / "raw.npz", "--grid",
                             "theta_i=30:50:20,phi_i=0:360:90,theta_o=0:88:4,phi_o=0:360:8",
                             "--out", tmp_path / "t.exr", "--isotropic", "no")
    assert code == 0, err
    lines = [line for line in out.splitlines() if "fell back" in line]
    assert len(lines) == 1 and "1 of 2 incident directions" in lines[0] and "theta_i=50.0" in lines[0]


def test_no_method_ever_writes_a_non_finite_or_runaway_value():
    """Five decades of values on four samples per run (the shape of the real scans that made
    `nurbs produced non-finite values`): every value finite, >= 0, bounded by the samples."""
    rng = np.random.default_rng(7)
    planes = np.sort(rng.uniform(180, 360, 9))
    theta = np.array([5.0, 30.0, 55.0, 80.0])
    t, p = np.meshgrid(theta, planes, indexing="ij")
    n = t.size
    values = 10.0 ** rng.uniform(-3, 2, (n, 3))
    raw = RawSamples(np.full(n, np.radians(60.0)), np.zeros(n), np.radians(t.ravel()), np.radians(p.ravel()), values)
    param, axes = parse_grid("theta_i=60:60:1,theta_o=0:89:1,delta_phi=0:180:2")
    for method in ("nurbs", "scattered"):
        table = resample(raw, param, axes, method=method, workers=2)
        assert np.all(np.isfinite(table.values)) and np.all(table.values >= 0), method
        assert table.values.max() <= 10.0 * values.max() * (1 + 1e-6), method     # float32 rounding
