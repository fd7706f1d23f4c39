"""Energy is checked where tables are written: the directional albedo, its warning, the
clamp, the validate rule, and resample's advice on grids finer than the scan."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.cli import ExitCode
from usd_brdf.device.plan import load_plan
from usd_brdf.device.simulator import simulate_raw
from usd_brdf.models import get_model
from usd_brdf.models.microfacet import GGX
from usd_brdf.raw import write_raw_npz
from usd_brdf.resample import parse_grid
from usd_brdf.resample.advice import grid_advice
from usd_brdf.resample.scan import prepare_scan
from usd_brdf.table import BrdfTable
from usd_brdf.table.energy import TOLERANCE, check_energy, clamp_energy
from usd_brdf.table.formats import read_table, write_table
from tests.conftest import REPO, run_cli

WHITE_GGX = GGX(alpha_x=0.2, alpha_y=0.2, f0=1.0)


@pytest.fixture(scope="module")
def gaining(tmp_path_factory):
    """A white GGX (F = 1, albedo <= 1 analytically) on a coarse 8-node grid: it gains at grazing."""
    path = tmp_path_factory.mktemp("e") / "white.exr"
    write_table(BrdfTable.from_model(WHITE_GGX, "incidentOutgoing", (8, 8, 8, 8)), path)
    return path


def test_a_lambertian_table_conserves_energy():
    check = check_energy(BrdfTable.from_model(get_model("lambert"), "incidentOutgoingIsotropic", (8, 16, 16)))
    assert check.worst == pytest.approx(0.5, abs=0.01) and not check.gains


def test_a_coarse_table_that_gains_energy_is_found_and_clamped(gaining):
    table = read_table(gaining)
    check = check_energy(table)
    assert check.gains and check.worst > 1.0 + TOLERANCE
    assert "theta_i=" in check.where() and "channel" in check.where()
    clamped, rows = clamp_energy(table, check)
    assert rows > 0 and check_energy(clamped).worst <= 1.0 + 1e-3
    assert clamped.provenance["energy"]["clamped_rows"] == rows
    untouched = check.albedo.max(axis=1) <= 1.0
    lead = clamped.values.reshape(-1, *clamped.values.shape[2:])
    assert np.array_equal(lead[untouched], table.values.reshape(lead.shape)[untouched])


def test_convert_warns_in_one_line_and_clamps_on_request(capsys, gaining, tmp_path):
    code, out, err = run_cli(capsys, "table", "convert", gaining, tmp_path / "a.exr")
    assert code == 0 and len(err.splitlines()) == 1 and "directional albedo reaches" in err
    assert "theta_i=" in err and "--energy clamp" in err
    code, out, err = run_cli(capsys, "table", "convert", gaining, tmp_path / "b.exr", "--energy", "clamp")
    assert code == 0 and "scaled to albedo 1" in out and err == ""
    table = read_table(tmp_path / "b.exr")
    assert check_energy(table).worst <= 1.0 + 1e-3 and table.provenance["energy"]["clamped_rows"] > 0


def test_publish_warns_and_validate_reports_a_named_rule(capsys, gaining, tmp_path):
    code, _, err = run_cli(capsys, "publish", gaining, "--name", "white", "--out", tmp_path)
    assert code == 0 and "directional albedo reaches" in err
    code, out, _ = run_cli(capsys, "validate", tmp_path / "white" / "white.usda")
    lines = [line for line in out.splitlines() if "energy-conservation" in line]
    assert code == ExitCode.WARN and len(lines) == 1 and lines[0].startswith("warning:")     # 1: warnings only


def test_resample_advises_a_grid_that_fits_the_scan(capsys, tmp_path):
    raw, _ = simulate_raw("cotton_shirt", load_plan(REPO / "assets" / "plans" / "quick.toml").points, seed=0)
    readme = "theta_i=0:80:5,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2"
    lines = grid_advice(prepare_scan(raw), *parse_grid(readme), 3)
    assert any("much finer than the scan" in line for line in lines)
    assert any("MB uncompressed" in line for line in lines)
    suggestion = lines[-1].split("--grid ", 1)[1].split(" ")[0]
    assert grid_advice(prepare_scan(raw), *parse_grid(suggestion), 3) == []
    write_raw_npz(raw, tmp_path / "raw.npz")
    code, out, _ = run_cli(capsys, "resample", tmp_path / "raw.npz", "--grid",
                           "theta_i=0:45:45,phi_i=0:360:90,theta_o=0:88:1,phi_o=0:360:4", "--out", tmp_path / "t.exr")
    assert code == 0 and "much finer than the scan supports" in out and "a grid that fits" in out


# --- lossy conversions -----------------------------------------------------------------


@pytest.fixture(scope="module")
def silk_exr(tmp_path_factory):
    path = tmp_path_factory.mktemp("s") / "silk.exr"
    write_table(BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", (8, 16, 16, 32)), path)
    return path


@pytest.mark.parametrize("ext, parameterization", [(".binary", "halfDifferenceIsotropic"),
                                                   (".mbsdf", "incidentOutgoingIsotropic")])
def test_an_anisotropic_table_is_not_isotropized_silently(capsys, silk_exr, tmp_path, ext, parameterization):
    out = tmp_path / f"silk{ext}"
    code, _, err = run_cli(capsys, "table", "convert", silk_exr, out)
    assert code == 3 and not out.exists() and len(err.splitlines()) == 1
    assert "anisotropic" in err and "median" in err and "p95" in err and parameterization in err
    code, stdout, err = run_cli(capsys, "table", "convert", silk_exr, out, "--isotropize")
    assert code == 0 and out.exists() and parameterization in stdout and "resampled from incidentOutgoing" in stdout


def test_an_isotropic_material_on_an_anisotropic_grid_converts(capsys, tmp_path):
    src = tmp_path / "cotton.exr"
    write_table(BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoing", (8, 16, 16, 32)), src)
    code, stdout, err = run_cli(capsys, "table", "convert", src, tmp_path / "cotton.mbsdf")
    assert code == 0, err
