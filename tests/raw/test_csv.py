"""CSV import/export, spectral channels, and `usd-brdf raw import|export|info`."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK, main
from usd_brdf.raw import RawError
from usd_brdf.raw.csv_io import read_raw_csv, write_raw_csv
from usd_brdf.raw.spectral import samples_to_rgb
from usd_brdf.raw.summary import summarize_raw
from tests.conftest import plan_text

RGB = "theta_i,phi_i,theta_o,phi_o,R,G,B\n30,0,30,180,0.5,0.4,0.3\n30,0,45,180,0.2,0.1,0.05\n30,0,45,-90,0.1,0.1,0.1\n"


def test_rgb_import_in_degrees(tmp_path):
    (tmp_path / "s.csv").write_text(RGB)
    s = read_raw_csv(tmp_path / "s.csv", color_space="ACEScg", material="silk")
    assert len(s) == 3 and s.channels == ("R", "G", "B") and s.color_space == "ACEScg"
    assert np.allclose(np.degrees(s.theta_o), [30, 45, 45]) and np.allclose(np.degrees(s.phi_o), [180, 180, 270])
    assert s.provenance["material"] == "silk"


def test_export_import_round_trip(tmp_path):
    (tmp_path / "s.csv").write_text(RGB)
    s = read_raw_csv(tmp_path / "s.csv")
    write_raw_csv(s, tmp_path / "r.csv", radians=True)
    back = read_raw_csv(tmp_path / "r.csv", radians=True)
    for k in ("theta_i", "phi_i", "theta_o", "phi_o", "values", "ids", "flags"):
        assert np.array_equal(getattr(s, k), getattr(back, k)), k
    write_raw_csv(s, tmp_path / "d.csv")  # degrees: equal to an ulp or two
    assert np.allclose(read_raw_csv(tmp_path / "d.csv").theta_o, s.theta_o, rtol=1e-15)


@pytest.mark.parametrize("text, match", [
    ("theta_i,phi_i,theta_o,R,G,B\n", "header lacks phi_o"),
    ("theta_i,phi_i,theta_o,phi_o\n", "no channel columns"),
    ("theta_i,phi_i,theta_o,phi_o,X,Y\n", "channels must be R, G, B or wavelengths"),
    ("theta_i,phi_i,theta_o,phi_o,R,G,B\n95,0,30,0,1,1,1\n", r"s.csv:2: theta_i = 95.0 deg outside \[0, 90\]"),
    ("theta_i,phi_i,theta_o,phi_o,R,G,B\n30,0,30,0,1,x,1\n", "s.csv:2: G = 'x' is not a number"),
    ("theta_i,phi_i,theta_o,phi_o,R,G,B\n30,0,30,0,1,1\n", "s.csv:2: 6 cells, the header has 7"),
    ("theta_i,phi_i,theta_o,phi_o,500nm,400nm\n", "wavelength columns must increase"),
])
def test_bad_csv_names_line_and_column(text, match, tmp_path):
    (tmp_path / "s.csv").write_text(text)
    with pytest.raises(RawError, match=match):
        read_raw_csv(tmp_path / "s.csv")


def test_spectral_keeps_wavelengths_and_converts_on_request(tmp_path):
    lam = np.arange(400, 701, 10)
    header = "theta_i,phi_i,theta_o,phi_o," + ",".join(f"{w}nm" for w in lam)
    row = "30,0,30,180," + ",".join(["0.2"] * len(lam))
    (tmp_path / "sp.csv").write_text(header + "\n" + row + "\n")
    s = read_raw_csv(tmp_path / "sp.csv")
    assert s.color_space == "spectral" and s.channels[0] == "400nm" and len(s.channels) == len(lam)
    rgb = samples_to_rgb(s, "Linear Rec.709 (sRGB)")
    assert np.allclose(rgb.values, 0.2, rtol=1e-9)  # a flat spectrum is grey of the same level
    assert rgb.provenance["spectral_source"]["wavelengths_nm"][0] == 400.0
    with pytest.raises(RawError, match="keep their wavelengths"):
        read_raw_csv(tmp_path / "sp.csv", color_space="ACEScg")


def test_cli_import_info_export(tmp_path, capsys):
    (tmp_path / "s.csv").write_text(RGB)
    assert main(["raw", "import", str(tmp_path / "s.csv"), "--out", str(tmp_path / "s.npz"), "--material", "m"]) == EXIT_OK
    assert main(["raw", "info", str(tmp_path / "s.npz")]) == EXIT_OK
    out = capsys.readouterr().out
    assert "samples            3" in out and "incident dirs      1" in out and "3 planes" not in out
    assert main(["raw", "export", str(tmp_path / "s.npz"), "--out", str(tmp_path / "e.csv")]) == EXIT_OK
    assert len((tmp_path / "e.csv").read_text().splitlines()) == 4
    assert main(["raw", "import", str(tmp_path / "none.csv"), "--out", str(tmp_path / "n.npz")]) == EXIT_BAD_INPUT


def test_info_finds_incidents_planes_and_holes(tmp_path):
    from usd_brdf.device.plan import parse_plan
    from usd_brdf.device.simulator import Defects, simulate_raw

    plan = parse_plan(plan_text([(30, 0, [0, 90, 180, 355]), (60, 45, [0, 180])], step=5.0), tmp_path / "p.toml")
    raw, _ = simulate_raw("lambert", plan.points, defects=Defects(outlier_rate=0.0))
    drop = (np.abs(np.degrees(raw.theta_o) - 40) < 6) & (np.abs(np.degrees(raw.theta_i) - 60) < 1) \
        & (np.abs(np.degrees(raw.phi_o) - 180) < 1)
    keep = ~drop
    from usd_brdf.raw import RawSamples
    raw = RawSamples(raw.theta_i[keep], raw.phi_i[keep], raw.theta_o[keep], raw.phi_o[keep], raw.values[keep])
    s = summarize_raw(raw)
    inc = s["incident_directions"]
    assert [round(g["theta_i_deg"]) for g in inc] == [30, 60]
    assert len(inc[0]["planes"]) == 4  # 355 deg is its own plane, not merged with 0 deg
    holes = [h for p in inc[1]["planes"] for h in p["holes_deg"]]
    assert len(holes) == 1 and round(holes[0][0]) == 30 and round(holes[0][1]) == 50
