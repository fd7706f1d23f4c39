"""Resampling scans shaped like real instrument logs (issue 16's bars, at reduced size).

Uneven azimuths chosen per incident direction, holes of 10-50 deg of theta_o, 0.1 deg
positioning jitter, sparse incident directions, and a coating measured over one half
of the outgoing hemisphere. The bars: NURBS held-out median <= 2% and p95 <= 10%,
neither worse than the scattered baseline's by more than 10% relative, and a median
<= 3% at the scan's last theta_o station. benchmarks/bench_resample.py runs the full
shipped plans for docs/resampling.md.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.device.irregular import irregular_plan_text
from usd_brdf.device.plan import load_plan, parse_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.edit.outliers import detect_outliers
from usd_brdf.models import get_model
from usd_brdf.raw import Flag
from usd_brdf.resample import accuracy, resample
from usd_brdf.resample.grid import build_grid
from usd_brdf.resample.scan import prepare_scan
from tests.conftest import REPO

MEDIAN_MAX, P95_MAX, LAST_STATION_MEDIAN_MAX = 0.02, 0.10, 0.03
WORSE_THAN_BASELINE_MAX = 1.10        # NURBS / scattered, in each figure
JITTER_DEG = 0.1


def _make_plans():
    spec = importlib.util.spec_from_file_location("make_plans", REPO / "tools" / "make_plans.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return {p.name: p for p in module.PLANS}


def _cleaned(material, plan, seed=1):
    raw, _ = simulate_raw(material, plan.points, seed=seed, defects=Defects(jitter_deg=JITTER_DEG))
    hit = detect_outliers(raw)
    return raw.with_flags(raw.flags | np.where(hit, int(Flag.AUTO_OUTLIER), 0).astype(np.uint32))


def _grid(plan, isotropic):
    theta = sorted({round(float(np.degrees(p.theta_i)), 3) for p in plan.points})
    phi = sorted({round(float(np.degrees(p.phi_i)), 3) % 360.0 for p in plan.points})
    if isotropic:
        return build_grid({"theta_i": theta, "theta_o": "0:89:1", "delta_phi": "0:180:2"})
    return build_grid({"theta_i": theta, "phi_i": phi, "theta_o": "0:89:1", "phi_o": "0:360:2"})


def _figures(material, plan, isotropic, direct=False):
    """The NURBS table's held-out and last-station figures, and the held-out figures of both
    methods for their comparison (``compare``): of their tables, or with ``direct`` read at
    the held-out directions without a table (accuracy.DirectAtIncidents, as test_accuracy
    does: the scattered baseline's RBF then evaluates 1,200 directions per incident
    direction instead of a table's 16,200; the grid lookup, common to both, is left out)."""
    raw = _cleaned(material, plan)
    model = get_model(material)
    param, axes = _grid(plan, isotropic)
    scans = prepare_scan(raw)
    incidents = [(s.theta_i, s.phi_i) for s in scans]
    held_out = lambda f: accuracy.summary(accuracy.held_out_error(f, model, incidents, n=1200, seed=5))  # noqa: E731
    table = resample(raw, param, axes, method="nurbs", workers=2)
    out = {"nurbs": {"held_out": held_out(table), "last": accuracy.summary(accuracy.last_station_error(table, model, raw)),
                     "info": table.provenance["resample"]}}
    if direct:
        out["compare"] = {m: held_out(accuracy.DirectAtIncidents(scans, m)) for m in ("nurbs", "scattered")}
    else:
        out["compare"] = {"nurbs": out["nurbs"]["held_out"],
                          "scattered": held_out(resample(raw, param, axes, method="scattered", workers=2))}
    return out


@pytest.fixture(scope="module")
def coating():
    """The shipped half-hemisphere coating plan, whole (8 directions, ~1,900 samples)."""
    return _figures("coating", load_plan(REPO / "assets" / "plans" / "irregular_coating.toml"), isotropic=True)


@pytest.fixture(scope="module")
def fabrics():
    """The shipped fabric plan's density and irregularity on 3 of its 9 incident directions."""
    spec = _make_plans()["irregular_fabric"]
    spec = dataclasses.replace(spec, incidents=((25.0, 95.0), (50.0, 140.0), (70.0, 0.0)))
    plan = parse_plan(irregular_plan_text(spec), Path("reduced.toml"))
    return {m: _figures(m, plan, isotropic=False, direct=True) for m in ("silk_lining", "cotton_shirt", "wool_suit")}


def _check(fig):
    n, c = fig["nurbs"], fig["compare"]
    assert n["held_out"]["median"] <= MEDIAN_MAX, n["held_out"]
    assert n["held_out"]["p95"] <= P95_MAX, n["held_out"]
    for q in ("median", "p95"):
        assert c["nurbs"][q] <= WORSE_THAN_BASELINE_MAX * c["scattered"][q], (q, c)
    assert n["last"]["median"] <= LAST_STATION_MEDIAN_MAX, n["last"]
    assert n["info"]["fallback"] == [], n["info"]["fallback"]


def test_the_half_hemisphere_coating_meets_the_bars_and_is_found_isotropic(coating):
    _check(coating)
    iso = coating["nurbs"]["info"]["isotropy"]
    assert iso["isotropic"] and iso["half_hemisphere"] and iso["mirrored_samples"] > 1000


@pytest.mark.parametrize("material", ["silk_lining", "cotton_shirt", "wool_suit"])
def test_irregular_holed_fabric_scans_meet_the_bars(fabrics, material):
    _check(fabrics[material])
    assert not fabrics[material]["nurbs"]["info"]["isotropy"]["isotropic"]


def test_without_the_mirror_image_a_half_scan_is_far_off(coating):
    """The other half of the hemisphere is what --isotropic completes: without it the held-out
    p95 (over the whole hemisphere) is many times the bar."""
    plan = load_plan(REPO / "assets" / "plans" / "irregular_coating.toml")
    raw = _cleaned("coating", plan)
    param, axes = _grid(plan, isotropic=False)
    table = resample(raw, param, axes, workers=2, isotropic="no")
    incidents = [(s.theta_i, s.phi_i) for s in prepare_scan(raw)]
    err = accuracy.summary(accuracy.held_out_error(table, get_model("coating"), incidents, n=1200, seed=5))
    assert err["p95"] > 5 * coating["nurbs"]["held_out"]["p95"], err


def test_a_spectral_coating_scan_resamples_within_the_bars():
    """A 7-band instrument on the shipped coating plan: the bars hold per band, and the
    spectral table folds to the RGB of the spectral truth (issue 16: real data are spectral)."""
    from usd_brdf.color.spectral import spectral_to_rgb
    from usd_brdf.models.spectral import SpectralModel

    lam = (400.0, 450.0, 500.0, 550.0, 600.0, 650.0, 700.0)

    plan = load_plan(REPO / "assets" / "plans" / "irregular_coating.toml")
    raw, _ = simulate_raw("coating", plan.points, seed=1, defects=Defects(jitter_deg=JITTER_DEG, outlier_rate=0.0),
                          wavelengths_nm=lam)
    param, axes = _grid(plan, isotropic=True)
    table = resample(raw, param, axes, method="nurbs", workers=2)
    assert table.channels == raw.channels and table.color_space == "spectral"
    model = SpectralModel(get_model("coating"), lam)
    incidents = [(s.theta_i, s.phi_i) for s in prepare_scan(raw)]
    held = accuracy.summary(accuracy.held_out_error(table, model, incidents, n=600, seed=5))
    last = accuracy.summary(accuracy.last_station_error(table, model, raw))
    assert held["median"] <= MEDIAN_MAX and held["p95"] <= P95_MAX and last["median"] <= LAST_STATION_MEDIAN_MAX, \
        (held, last)
    wi, wo = np.array([[0.5, 0.0, 0.866]]), np.array([[-0.5, 0.0, 0.866]])
    rgb_table = spectral_to_rgb(table.eval(wi, wo), lam, "Linear Rec.709 (sRGB)")
    rgb_truth = spectral_to_rgb(model.eval(wi, wo), lam, "Linear Rec.709 (sRGB)")
    np.testing.assert_allclose(rgb_table, rgb_truth, rtol=0.05)
