"""The NURBS method on one incident direction: fits, pole, holes, flags, noise."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.device.simulator import Defects
from usd_brdf.errors import ResampleError
from usd_brdf.frames import spherical_to_direction
from usd_brdf.models import get_model
from usd_brdf.raw import Flag
from usd_brdf.resample import nurbs
from usd_brdf.resample.scan import prepare_scan
from tests.resample.helpers import cleaned_scan

CLEAN = Defects(noise=0.0, outlier_rate=0.0, blind_spot_deg=5.0)


def _grid(step_theta=1.0, step_phi=2.0):
    t, p = np.meshgrid(np.radians(np.arange(0, 90, step_theta)), np.radians(np.arange(0, 360, step_phi)),
                       indexing="ij")
    return spherical_to_direction(t.ravel(), p.ravel()), t.shape


def test_a_lambertian_scan_resamples_to_its_constant_everywhere_including_pole_and_grazing():
    raw, _ = cleaned_scan("lambert", [(0.0, 0.0), (40.0, 30.0)], defects=CLEAN)
    wo, _ = _grid()
    rho = get_model("lambert").eval(np.array([[0, 0, 1.0]]), np.array([[0, 0, 1.0]]))[0]
    for scan in prepare_scan(raw):
        f, diag = nurbs.resample_incident(scan, wo)
        assert np.abs(f / rho - 1).max() < 3e-3          # sigma is floored at 0.1 %: s = m allows that much
        assert min(diag["converged"]) == 1.0


def test_the_surface_is_closed_and_single_valued_at_the_pole():
    # theta_i = 0: the blind spot hides the pole; all runs must still meet in one value
    raw, _ = cleaned_scan("silk_lining", [(0.0, 0.0)])
    scan = prepare_scan(raw)[0]
    wo = spherical_to_direction(np.full(180, 1e-7), np.radians(np.arange(0, 360, 2.0)))
    f, _ = nurbs.resample_incident(scan, wo)
    assert (np.ptp(f, axis=0) / f.mean(axis=0)).max() < 1e-5
    # and across the seam of the periodic loft (phi_o 0 = 360) values are continuous
    wo = spherical_to_direction(np.full(2, np.radians(50.0)), np.array([1e-9, 2 * np.pi - 1e-9]))
    f, _ = nurbs.resample_incident(scan, wo)
    assert np.abs(f[0] - f[1]).max() < 1e-6 * f.max()


def test_flagged_samples_are_left_out():
    raw, truth = cleaned_scan("cotton_shirt", [(30.0, 0.0)], defects=CLEAN)
    wo, _ = _grid(3.0, 6.0)
    base, _ = nurbs.resample_incident(prepare_scan(raw)[0], wo)
    # a gross spike on one sample at theta_o = 40 deg in the phi_o = 90 plane
    k = int(np.argmin(np.abs(raw.theta_o - np.radians(40)) + np.abs(raw.phi_o - np.radians(90))))
    values = raw.values.copy()
    values[k] *= 20.0
    spiked = raw.replace(values=values) if hasattr(raw, "replace") else type(raw)(
        raw.theta_i, raw.phi_i, raw.theta_o, raw.phi_o, values, raw.channels, raw.color_space, raw.sigma,
        raw.ids, raw.flags, raw.provenance)
    hurt, _ = nurbs.resample_incident(prepare_scan(spiked)[0], wo)
    flags = spiked.flags.copy()
    flags[k] |= int(Flag.MANUAL_EXCLUDED)
    healed, _ = nurbs.resample_incident(prepare_scan(spiked.with_flags(flags))[0], wo)
    assert np.abs(hurt / base - 1).max() > 0.5
    assert np.abs(healed / base - 1).max() < 0.02


def test_confidence_marks_the_blind_spot_missing_runs_and_grazing_angles():
    raw, _ = cleaned_scan("silk_lining", [(40.0, 0.0)], planes=[p for p in range(0, 360, 10) if not 120 <= p <= 150])
    scan = prepare_scan(raw)[0]
    at = lambda t, p: scan.confidence(spherical_to_direction(np.radians([t]), np.radians([p])))[0]
    assert at(40.0, 0.0) < 0.7           # the retro-reflection blind spot
    assert at(50.0, 135.0) < 0.5         # four missing runs
    assert at(89.0, 200.0) < 1.0         # beyond the last sample (85 deg)
    assert at(40.0, 200.0) == 1.0 and at(20.0, 255.0) == 1.0



def test_holes_in_a_smooth_material_are_bridged_smoothly():
    # four missing runs and the blind spot: the fill of a smooth lobe stays close to the truth
    # (a highlight the scan never saw cannot be filled in: that is what confidence < 1 says)
    raw, _ = cleaned_scan("cotton_shirt", [(40.0, 0.0)], planes=[p for p in range(0, 360, 10) if not 120 <= p <= 150])
    scan = prepare_scan(raw)[0]
    wo = spherical_to_direction(np.radians([50.0, 60.0, 40.0, 38.0]), np.radians([135.0, 140.0, 0.0, 3.0]))
    f, _ = nurbs.resample_incident(scan, wo)
    truth = get_model("cotton_shirt").eval(np.broadcast_to(scan.wi, wo.shape), wo)
    assert np.abs(f / truth - 1).max() < 0.05


def test_smoothing_follows_the_noise_level():
    # FITPACK's residual with s = m: chi^2 per point ~ 1 for 1% noise; and the curve averages noise away
    raw, truth = cleaned_scan("cotton_shirt", [(30.0, 90.0)], defects=Defects(noise=0.01, outlier_rate=0.0))
    scan = prepare_scan(raw)[0]
    f, diag = nurbs.resample_incident(scan, scan.wo)
    assert 0.8 < np.mean(diag["fit_chi2"]) < 1.2
    err_fit = np.abs(f / truth["f_true"] - 1)
    err_raw = np.abs(raw.values / truth["f_true"] - 1)
    assert np.median(err_fit) < 0.6 * np.median(err_raw)


def test_noise_is_estimated_when_the_device_gave_no_sigma():
    raw, _ = cleaned_scan("wool_suit", [(30.0, 0.0)], defects=Defects(noise=0.02, outlier_rate=0.0))
    from usd_brdf.resample.scan import estimate_relative_noise

    no_sigma = type(raw)(raw.theta_i, raw.phi_i, raw.theta_o, raw.phi_o, raw.values, raw.channels,
                         raw.color_space, None, raw.ids, raw.flags, raw.provenance)
    assert estimate_relative_noise(no_sigma, np.ones(len(raw), bool)) == pytest.approx(0.02, rel=0.2)
    scan = prepare_scan(no_sigma)[0]
    assert np.median(scan.sigma / scan.values) == pytest.approx(0.02, rel=0.2)


def test_linear_radius_is_the_seed_method_and_exact_for_smooth_lobes():
    raw, _ = cleaned_scan("cotton_shirt", [(20.0, 0.0)], defects=CLEAN)
    scan = prepare_scan(raw)[0]
    wo, _ = _grid(5.0, 10.0)
    keep = wo[:, 2] > np.cos(np.radians(80))
    truth = get_model("cotton_shirt").eval(np.broadcast_to(scan.wi, wo.shape), wo)
    for radius in ("linear", "log"):
        f, _ = nurbs.resample_incident(scan, wo, radius=radius)
        assert np.median(np.abs(f[keep] / truth[keep] - 1)) < 0.01, radius


def test_too_few_runs_is_a_clear_error():
    raw, _ = cleaned_scan("lambert", [(20.0, 0.0)], defects=CLEAN, planes=[0.0, 180.0])
    with pytest.raises(ResampleError, match=r"theta_i=20.0 .* needs 3 runs .* found 2"):
        nurbs.resample_incident(prepare_scan(raw)[0], np.array([[0, 0, 1.0]]))


def test_runs_of_different_lengths():
    # half the runs stop at 55 deg (excluded by hand beyond): the fit uses what each run has
    raw, _ = cleaned_scan("wool_suit", [(30.0, 0.0)], defects=Defects(noise=0.01, outlier_rate=0.0))
    short = (np.round(np.degrees(raw.phi_o)) % 20 == 10) & (raw.theta_o > np.radians(55.0))
    scan = prepare_scan(raw.with_flags(raw.flags | np.where(short, int(Flag.MANUAL_EXCLUDED), 0).astype(np.uint32)))[0]
    lengths = {len(run.index) for run in scan.runs}
    assert min(lengths) <= 23 and max(lengths) == 35          # 0-55 deg against 0-85 deg, 2.5 deg steps
    wo, _ = _grid(2.0, 5.0)
    f, diag = nurbs.resample_incident(scan, wo)
    assert np.all(np.isfinite(f)) and min(diag["converged"]) == 1.0
    truth = get_model("wool_suit").eval(np.broadcast_to(scan.wi, wo.shape), wo)
    keep = wo[:, 2] > np.cos(np.radians(80))
    err = np.abs(f[keep] / truth[keep] - 1)
    assert np.median(err) < 0.01 and np.percentile(err, 95) < 0.05
