"""resample(): determinism, isotropic tables, incident nodes between measured directions."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.errors import ResampleError
from usd_brdf.frames import spherical_to_direction
from usd_brdf.models import get_model
from usd_brdf.raw import Flag
from usd_brdf.resample import accuracy, parse_grid, resample
from tests.resample.helpers import cleaned_scan

INCIDENTS = [(0.0, 0.0), (30.0, 0.0), (30.0, 180.0), (60.0, 0.0), (60.0, 180.0)]


@pytest.fixture(scope="module")
def cotton():
    raw, _ = cleaned_scan("cotton_shirt", INCIDENTS, step=5.0, planes=list(range(0, 360, 20)))
    return raw


def test_results_do_not_depend_on_the_number_of_workers(cotton):
    param, axes = parse_grid("theta_i=0:60:15,phi_i=0:360:90,theta_o=0:88:4,phi_o=0:360:10")
    one = resample(cotton, param, axes, workers=1)
    two = resample(cotton, param, axes, workers=2)
    assert np.array_equal(one.values, two.values) and np.array_equal(one.confidence, two.confidence)


def test_an_isotropic_table_of_an_isotropic_material(cotton):
    param, axes = parse_grid("theta_i=0:60:15,theta_o=0:88:2,delta_phi=0:180:5")
    table = resample(cotton, param, axes)
    assert table.parameterization == "incidentOutgoingIsotropic"
    model = get_model("cotton_shirt")
    # at the measured theta_i (any azimuth: the material is isotropic) and between them
    rng = np.random.default_rng(4)
    for theta in (30.0, 45.0, 60.0):
        wo = accuracy.random_outgoing(rng, 1000)
        wi = np.broadcast_to(spherical_to_direction(np.radians(theta), rng.uniform(0, 2 * np.pi)), wo.shape)
        err = accuracy.relative_error(table.eval(wi, wo), model.eval(wi, wo))
        assert np.median(err) < 0.02, theta


def test_incident_nodes_between_measured_directions_are_interpolated_not_held(cotton):
    param, axes = parse_grid("theta_i=0:60:15,phi_i=0:360:180,theta_o=0:88:2,phi_o=0:360:4")
    table = resample(cotton, param, axes)
    model = get_model("cotton_shirt")
    wo = accuracy.random_outgoing(np.random.default_rng(5), 2000)
    wi = np.broadcast_to(spherical_to_direction(np.radians(45.0), 0.0), wo.shape)   # a node, never measured
    err = accuracy.relative_error(table.eval(wi, wo), model.eval(wi, wo))
    assert np.median(err) < 0.02
    assert table.provenance["resample"]["incident_interpolation"]["correspondence"] in ("mirror", "retro")


def test_everything_flagged_is_a_clear_error(cotton):
    param, axes = parse_grid("theta_i=0:60:30,phi_i=0:360:180,theta_o=0:88:4,phi_o=0:360:10")
    gone = cotton.with_flags(np.full(len(cotton), int(Flag.MANUAL_EXCLUDED), np.uint32))
    with pytest.raises(ResampleError, match="no incident direction has 4 or more valid samples"):
        resample(gone, param, axes, where="clean.npz")
