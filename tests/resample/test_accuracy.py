"""The issue's accuracy claims on simulated scans (1% noise, outliers cleaned, 5 deg blind spot).

A reduced scan (9 incident directions, 36 planes, theta_o every 2.5 deg) keeps CI
fast; benchmarks/bench_resample.py runs the full 41-direction scan for docs/.
"""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.models import get_model
from usd_brdf.resample import accuracy, parse_grid, resample
from usd_brdf.resample.scan import prepare_scan
from tests.resample.helpers import SMALL_GRID, SMALL_INCIDENTS, cleaned_scan

MEDIAN_MAX, P95_MAX = 0.02, 0.08
MATERIALS = ["silk_lining", "cotton_shirt", "wool_suit", "ggx_alpha_0.1"]


@pytest.fixture(scope="module")
def results():
    param, axes = parse_grid(SMALL_GRID)
    out = {}
    for material in MATERIALS:
        raw, _ = cleaned_scan(material, SMALL_INCIDENTS, seed=3)
        incidents = [(s.theta_i, s.phi_i) for s in prepare_scan(raw)]
        model = get_model(material)
        for method in ("nurbs", "scattered"):
            table = resample(raw, param, axes, method=method, workers=2)
            err = accuracy.held_out_error(table, model, incidents, n=1500, seed=11)
            out[material, method] = (accuracy.summary(err), table)
    return out


@pytest.mark.parametrize("material", MATERIALS)
def test_nurbs_meets_the_accuracy_bounds_on_held_out_directions(results, material):
    s, _ = results[material, "nurbs"]
    assert s["median"] <= MEDIAN_MAX, s
    assert s["p95"] <= P95_MAX, s


@pytest.mark.parametrize("material", MATERIALS)
def test_nurbs_is_at_least_as_accurate_as_the_scattered_baseline(results, material):
    nurbs, _ = results[material, "nurbs"]
    scattered, _ = results[material, "scattered"]
    assert nurbs["median"] <= scattered["median"], (nurbs, scattered)
    assert nurbs["p95"] <= scattered["p95"], (nurbs, scattered)


def test_diagnostics_are_stored_with_the_table(results):
    _, table = results["silk_lining", "nurbs"]
    r = table.provenance["resample"]
    assert r["method"] == "nurbs" and r["incident_directions"] == 9
    assert len(r["albedo_per_incident"]) == 9
    # silk's albedo at normal incidence (the model integrated by quadrature) within 3%
    from usd_brdf.hemisphere import directional_albedo

    rho = directional_albedo(get_model("silk_lining").eval, np.array([[0.0, 0.0, 1.0]]))[0]
    assert np.allclose(r["albedo_per_incident"][0]["albedo"], rho, rtol=0.03)
    assert 0.5 < r["cells_measured_fraction"] < 1.0
    assert r["cells_measured_fraction"] + r["cells_filled_fraction"] == pytest.approx(1.0)
    assert r["residual_vs_samples"]["median"] < 0.02      # about the 1% noise: the grid holds the samples
    assert r["reciprocity_error"] == pytest.approx(table.reciprocity_error())
    assert table.confidence.min() < 1.0 and table.confidence.max() == 1.0
