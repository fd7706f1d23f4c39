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
    """Per material: the NURBS table's held-out errors (the table a user gets), and both
    methods read directly at the same held-out directions (accuracy.DirectAtIncidents:
    the reading the tables are made from, without the grid lookup common to both), so
    that the scattered baseline's RBF evaluates 1,500 directions per incident direction
    instead of a table's 16,200 (it was 3/4 of this module's time)."""
    param, axes = parse_grid(SMALL_GRID)
    out = {}
    for material in MATERIALS:
        raw, _ = cleaned_scan(material, SMALL_INCIDENTS, seed=3)
        scans = prepare_scan(raw)
        incidents = [(s.theta_i, s.phi_i) for s in scans]
        model = get_model(material)
        table = resample(raw, param, axes, method="nurbs", workers=2)
        out[material, "table"] = (accuracy.summary(accuracy.held_out_error(table, model, incidents, n=1500, seed=11)),
                                  table)
        for method in ("nurbs", "scattered"):
            direct = accuracy.DirectAtIncidents(scans, method)
            out[material, method] = accuracy.summary(accuracy.held_out_error(direct, model, incidents, n=1500, seed=11))
    return out


@pytest.mark.parametrize("material", MATERIALS)
def test_nurbs_meets_the_accuracy_bounds_on_held_out_directions(results, material):
    s, _ = results[material, "table"]
    assert s["median"] <= MEDIAN_MAX, s
    assert s["p95"] <= P95_MAX, s


@pytest.mark.parametrize("material", MATERIALS)
def test_nurbs_is_at_least_as_accurate_as_the_scattered_baseline(results, material):
    nurbs, scattered = results[material, "nurbs"], results[material, "scattered"]
    assert nurbs["median"] <= scattered["median"], (nurbs, scattered)
    assert nurbs["p95"] <= scattered["p95"], (nurbs, scattered)


#: The NURBS table's held-out (median, p95) on this module's scans, measured with the code
#: before the irregular-scan rules (the parent of commit 1128c10): tidy scans must not do worse.
BEFORE_IRREGULAR_RULES = {"silk_lining": (0.006628331, 0.053532351), "cotton_shirt": (0.003059360, 0.008775112),
                          "wool_suit": (0.003601970, 0.011039768), "ggx_alpha_0.1": (0.004120860, 0.028117655)}
#: The grazing rule changes a run's stations beyond its last sample; the interpolating cubic along
#: theta_o carries ~1e-3 of that change 5 stations in, to the 80 deg held-out limit (ggx p95: +4e-7).
TIDY_SLACK = 1e-5


@pytest.mark.parametrize("material", MATERIALS)
def test_tidy_scan_figures_are_no_worse_than_before_the_irregular_scan_rules(results, material):
    s, _ = results[material, "table"]
    median, p95 = BEFORE_IRREGULAR_RULES[material]
    assert s["median"] <= median * (1 + TIDY_SLACK) and s["p95"] <= p95 * (1 + TIDY_SLACK), (s, median, p95)


def test_diagnostics_are_stored_with_the_table(results):
    _, table = results["silk_lining", "table"]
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
