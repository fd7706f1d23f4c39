"""Grid specs and grid files for `usd-brdf resample --grid`."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.resample import GridError, parse_grid


def test_the_issue_grid_spec():
    param, axes = parse_grid("theta_i=0:80:5,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2")
    assert param == "incidentOutgoing"
    assert [a.name for a in axes] == ["theta_i", "phi_i", "theta_o", "phi_o"]
    assert [len(a) for a in axes] == [17, 36, 90, 180]          # stop included, 360 = 0 left out
    assert np.allclose(np.degrees(axes[0].values), np.arange(0, 81, 5))
    assert np.isclose(np.degrees(axes[3].values[-1]), 358.0)
    assert axes[1].period == pytest.approx(2 * np.pi) and axes[0].period is None


def test_isotropic_spec_in_any_order():
    param, axes = parse_grid("delta_phi=0:180:2, theta_o=0:89:1, theta_i=0:85:5")
    assert param == "incidentOutgoingIsotropic"
    assert [a.name for a in axes] == ["theta_i", "theta_o", "delta_phi"]
    assert [len(a) for a in axes] == [18, 90, 91]               # delta_phi is mirrored, 180 included


def test_toml_grid_file_with_tables_and_lists(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text('[grid]\ntheta_i = [0, 10, 40]\nphi_i = "0:360:90"\n'
                    'theta_o = { start = 0, stop = 88, step = 2 }\nphi_o = "0:360:4"\n')
    param, axes = parse_grid(path)
    assert param == "incidentOutgoing"
    assert np.allclose(np.degrees(axes[0].values), [0, 10, 40])
    assert [len(a) for a in axes] == [3, 4, 45, 90]


@pytest.mark.parametrize("spec, message", [
    ("theta_i=0:80:5,phi_i=0:360:10,theta_o=0:89:1", "axes expected one of"),
    ("theta_i=0:80:0,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2", "step expected > 0"),
    ("theta_i=0:95:5,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2", "nodes expected in [0, 90]"),
    ("theta_i=0:80:5,phi_i=0:370:10,theta_o=0:89:1,phi_o=0:360:2", "nodes expected in [0, 360)"),
    ("theta_i=0:80,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2", "expected start:stop:step"),
    ("theta_i=0:80:5,phi_i=0:360:10,theta_o=0:89:0.001,phi_o=0:360:2", "at most 4096 nodes"),
    ("theta_i", "expected name=start:stop:step"),
])
def test_bad_specs_name_the_problem(spec, message):
    with pytest.raises(GridError, match=message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        parse_grid(spec)


def test_bad_grid_file(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text("theta_i = 1\n")
    with pytest.raises(GridError, match=r"g.toml: expected a \[grid\] table"):
        parse_grid(path)
    path.write_text("[grid\n")
    with pytest.raises(GridError, match="cannot read grid file"):
        parse_grid(path)
