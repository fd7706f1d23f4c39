"""Interpolation across incident directions: weights, correspondences, a moving highlight."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.frames import spherical_to_direction
from usd_brdf.models import get_model
from usd_brdf.resample import accuracy
from usd_brdf.resample.incident import (CORRESPONDENCES, IncidentInterpolator, MeasuredIncident,
                                        choose_correspondence)

THETA_O = np.radians(np.arange(90.0))
PHI_O = np.radians(np.arange(0.0, 360.0, 2.0))
RINGS = [(0, 0)] + [(t, p) for t in (15, 30, 45, 60, 75) for p in range(0, 360, 45)]


def exact_incidents(model, incidents=RINGS):
    """Measured incident directions holding the model's exact values on the outgoing grid."""
    t, p = np.meshgrid(THETA_O, PHI_O, indexing="ij")
    wo = spherical_to_direction(t.ravel(), p.ravel())
    out = []
    for ti, pi in incidents:
        wi = np.broadcast_to(spherical_to_direction(np.radians(ti), np.radians(pi)), wo.shape)
        out.append(MeasuredIncident(np.radians(ti), np.radians(pi), THETA_O, PHI_O,
                                    model.eval(wi, wo).reshape(len(THETA_O), len(PHI_O), -1),
                                    np.ones((len(THETA_O), len(PHI_O)))))
    return out


def test_weights_are_bilinear_and_sum_to_one():
    interp = IncidentInterpolator(exact_incidents(get_model("lambert")))
    w = dict(interp.weights(np.radians(37.5), np.radians(20.0)))
    assert sum(w.values()) == pytest.approx(1.0)
    assert len(w) == 4 and max(w.values()) == pytest.approx(0.5 * (1 - 20 / 45))
    assert interp.weights(np.radians(30.0), np.radians(45.0)) == [(10, 1.0)]       # a measured direction
    assert [k for k, _ in interp.weights(np.radians(5.0), np.radians(10.0))][0] == 0  # the pole ring
    assert sum(w for _, w in interp.weights(np.radians(85.0), 1.0)) == pytest.approx(1.0)  # held beyond 75


@pytest.mark.parametrize("name", sorted(CORRESPONDENCES))
def test_correspondences_are_exact_for_a_lambertian_and_at_measured_directions(name, rng):
    lam = IncidentInterpolator(exact_incidents(get_model("lambert")), name)
    wo = accuracy.random_outgoing(rng, 500)
    f, conf = lam.eval(np.radians(33.0), np.radians(71.0), wo)
    if name != "microfacet":          # its foreshortening factor is for microfacet lobes, not constants
        assert np.allclose(f, get_model("lambert").eval(wo, wo))
    assert np.allclose(conf, 1.0)
    silk = get_model("silk_lining")
    interp = IncidentInterpolator(exact_incidents(silk), name)
    theta, phi = np.radians(45.0), np.radians(135.0)
    f, _ = interp.eval(theta, phi, wo)
    grid_truth = _on_grid(silk, theta, phi, wo)
    assert np.abs(f / grid_truth - 1).max() < 1e-9          # exactly the measured grid's bilinear values


def _on_grid(model, theta, phi, wo):
    """Bilinear interpolation of the model's grid values (what a measured direction holds)."""
    inc = exact_incidents(model, [(np.degrees(theta), np.degrees(phi))])
    return IncidentInterpolator(inc, "mirror").eval(theta, phi, wo)[0]


def test_the_highlight_moves_with_the_incident_direction():
    # halfway between two rings, the GGX peak sits at the mirror direction of the new wi,
    # not at two half-bright places (what plain cross-fading of the neighbours gives)
    model = get_model("ggx_alpha_0.1")
    interp = IncidentInterpolator(exact_incidents(model), "microfacet")
    theta, phi = np.radians(37.5), 0.0
    t, p = np.meshgrid(np.radians(np.arange(0, 89, 0.5)), np.radians([180.0]), indexing="ij")
    wo = spherical_to_direction(t.ravel(), p.ravel())
    f, _ = interp.eval(theta, phi, wo)
    peak = np.degrees(t.ravel()[np.argmax(f[:, 0])])
    assert peak == pytest.approx(37.5, abs=1.0)
    truth = model.eval(np.broadcast_to(spherical_to_direction(theta, phi), wo.shape), wo)
    assert f[:, 0].max() == pytest.approx(truth[:, 0].max(), rel=0.1)
    crossfade = 0.5 * (_on_grid(model, np.radians(30), 0.0, wo) + _on_grid(model, np.radians(45), 0.0, wo))
    assert crossfade[:, 0].max() < 0.75 * truth[:, 0].max()     # the ghosting this avoids


@pytest.mark.parametrize("material, expected", [("cotton_shirt", "mirror"), ("wool_suit", "retro"),
                                                ("ggx_alpha_0.1", "microfacet"), ("silk_lining", "microfacet")])
def test_the_correspondence_is_chosen_from_the_data(material, expected):
    model = get_model(material)
    measured = exact_incidents(model)
    chosen, scores = choose_correspondence(measured)
    assert chosen == expected and set(scores) == set(CORRESPONDENCES)
    # and the choice is the one with the lowest error at random, never-measured incident directions
    errs = {name: np.median(accuracy.random_incident_error(IncidentInterpolator(measured, name), model,
                                                           n_wi=12, n_wo=600)) for name in CORRESPONDENCES}
    assert errs[chosen] == min(errs.values())


def test_confidence_falls_beyond_the_measured_incident_range():
    interp = IncidentInterpolator(exact_incidents(get_model("lambert")))
    assert interp.incident_confidence(np.radians(37.0), 0.3) == 1.0
    assert interp.incident_confidence(np.radians(89.0), 0.0) < 1.0
