"""The usd-brdf command: table info / convert / eval, exit codes, one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_USAGE, main
from usd_brdf.frames import spherical_to_direction
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import read_table, write_table
from tests.conftest import REPO, run_cli

SHIPPED = REPO / "assets" / "tables" / "carpaint_red.mbsdf"


run = run_cli


def test_info_on_the_shipped_measured_table(capsys):
    code, out, err = run(capsys, "table", "info", SHIPPED)
    assert code == EXIT_OK
    for expected in ("incidentOutgoingIsotropic", "theta_i", "45 nodes", "delta_phi", "90 nodes",
                     "Linear Rec.709 (sRGB)", "1/sr", "directional albedo", "reciprocity error",
                     "negative values    68340", "clamped to 0", "peak"):
        assert expected in out, expected
    assert "68340 negative values" in err  # the import warning, one line
    assert len(err.strip().splitlines()) == 1


def test_info_json(capsys, tmp_path):
    table = BrdfTable.from_model(get_model("lambert"), "incidentOutgoingIsotropic", (8, 8, 6))
    write_table(table, tmp_path / "l.exr")
    code, out, _ = run(capsys, "table", "info", tmp_path / "l.exr", "--json")
    s = json.loads(out)
    assert code == EXIT_OK and s["format"] == "exr" and s["cells"] == 384
    assert np.allclose(s["albedo_range"], 0.5, rtol=1e-4)
    assert s["reciprocity_error"] < 1e-6


def test_convert_chain_and_eval(capsys, tmp_path):
    exr, merl = tmp_path / "c.exr", tmp_path / "c.binary"
    assert run(capsys, "table", "convert", SHIPPED, exr)[0] == EXIT_OK
    assert run(capsys, "table", "convert", exr, merl)[0] == EXIT_OK
    assert read_table(merl).shape == (90, 90, 180)
    code, out, _ = run(capsys, "table", "eval", exr, "--wi", "30,0", "--wo", "30,180")
    assert code == EXIT_OK
    table = read_table(exr)
    f = table.eval(spherical_to_direction(np.radians(30), 0.0), spherical_to_direction(np.radians(30), np.pi))[0]
    assert out.startswith("f = R ") and f"{f[0]:.6g}" in out and "1/sr" in out


@pytest.mark.parametrize("argv, code, message", [
    (["table", "info", "missing.exr"], EXIT_BAD_INPUT, "missing.exr: no such file"),
    (["table", "info", "x.txt"], EXIT_BAD_INPUT, "unknown table extension '.txt'"),
    (["table", "convert", SHIPPED, "out.png"], EXIT_BAD_INPUT, "out.png: unknown table extension"),
    (["table", "eval", SHIPPED, "--wi", "95,0", "--wo", "0,0"], EXIT_USAGE, "theta = 95.0 deg outside [0, 90]"),
    (["table", "eval", SHIPPED, "--wi", "30", "--wo", "0,0"], EXIT_USAGE, "expected THETA,PHI"),
])
def test_bad_input_gives_one_line_and_an_exit_code(argv, code, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        got = main([str(a) for a in argv])
    except SystemExit as e:  # argparse usage errors
        got = e.code
    _, err = capsys.readouterr()
    assert got == code
    assert message in err and "Traceback" not in err


def test_corrupt_file_fails_without_output(capsys, tmp_path):
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"\x76\x2f\x31\x01" + bytes(100))
    out_path = tmp_path / "out.binary"
    code, _, err = run(capsys, "table", "convert", bad, out_path)
    assert code == EXIT_BAD_INPUT and "bad.exr" in err
    assert not out_path.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.exr"]


def test_console_script_exit_codes_and_debug(tmp_path):
    exe = shutil.which("usd-brdf")
    cmd = [exe] if exe else [sys.executable, "-m", "usd_brdf.cli"]
    ok = subprocess.run(cmd + ["table", "info", str(SHIPPED), "--no-albedo"], capture_output=True, text=True)
    assert ok.returncode == 0 and "incidentOutgoingIsotropic" in ok.stdout
    bad = subprocess.run(cmd + ["table", "info", str(tmp_path / "none.exr")], capture_output=True, text=True)
    assert bad.returncode == EXIT_BAD_INPUT
    assert bad.stderr.strip().splitlines() == [f"usd-brdf: error: {tmp_path / 'none.exr'}: no such file (table file)"]
    dbg = subprocess.run(cmd + ["--debug", "table", "info", str(tmp_path / "none.exr")], capture_output=True, text=True)
    assert dbg.returncode != 0 and "Traceback" in dbg.stderr


_NESTED_INTERRUPT = """
import ctypes, sys
from usd_brdf.cli import table
from usd_brdf.cli.main import main

def interrupted_in_nested_pyrun(args):  # a Ctrl-C inside code that usd-core runs through PyRun_String
    run = ctypes.pythonapi.PyRun_String
    run.restype, run.argtypes = ctypes.py_object, [ctypes.c_char_p, ctypes.c_int, ctypes.py_object, ctypes.py_object]
    run(b"raise KeyboardInterrupt", 257, {}, {})

table.cmd_info = interrupted_in_nested_pyrun
sys.exit(main(["table", "info", "x.exr"]))
"""


def test_an_interrupt_caught_after_nested_python_exits_with_code_4_not_by_sigint(tmp_path):
    """CPython kills a ``python -m`` process with SIGINT at exit when a KeyboardInterrupt once
    left ``PyRun_String``-run code, even though ``main`` caught it (the demo exited -2 instead of 4
    about half the time). ``main`` clears that flag whenever it returns the interrupted code."""
    (tmp_path / "nested_interrupt.py").write_text(_NESTED_INTERRUPT)
    env = dict(__import__("os").environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "nested_interrupt"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 4, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines() == [
        "usd-brdf: interrupted; nothing half-written is left under the output's name"]


# --- resample ------------------------------------------------------------------------


def _small_raw(tmp_path):
    from usd_brdf.raw import write_raw_npz
    from tests.resample.helpers import cleaned_scan

    raw, _ = cleaned_scan("cotton_shirt", [(0.0, 0.0), (30.0, 0.0), (30.0, 180.0)], step=5.0, planes=list(range(0, 360, 30)))
    path = tmp_path / "clean.npz"
    write_raw_npz(raw, path)
    return path


def test_resample_writes_a_table_with_its_diagnostics(capsys, tmp_path):
    raw = _small_raw(tmp_path)
    out = tmp_path / "t.exr"
    code, text, err = run(capsys, "resample", raw, "--grid", "theta_i=0:30:30,phi_i=0:360:180,theta_o=0:88:2,"
                          "phi_o=0:360:6", "--out", out, "--workers", "2")
    assert code == EXIT_OK, err
    assert "2 x 2 x 45 x 60 incidentOutgoing table" in text
    table = read_table(out)
    r = table.provenance["resample"]
    assert r["method"] == "nurbs" and r["raw_file"] == "clean.npz" and len(r["raw_sha256"]) == 64
    code, text, _ = run(capsys, "table", "info", out, "--no-albedo")
    for expected in ("resampled          nurbs", "measured", "filled", "residual vs raw", "albedo per wi",
                     "correspondence"):
        assert expected in text, expected


def test_resample_isotropic_and_scattered(capsys, tmp_path):
    raw = _small_raw(tmp_path)
    out = tmp_path / "iso.exr"
    code, _, err = run(capsys, "resample", raw, "--grid", "theta_i=0:30:15,theta_o=0:88:4,delta_phi=0:180:10",
                       "--out", out, "--method", "scattered")
    assert code == EXIT_OK, err
    table = read_table(out)
    assert table.parameterization == "incidentOutgoingIsotropic" and table.shape == (3, 23, 19)
    assert table.provenance["resample"]["method"] == "scattered"


def test_resample_bad_input_is_one_line_and_writes_nothing(capsys, tmp_path):
    raw = _small_raw(tmp_path)
    out = tmp_path / "t.exr"
    code, _, err = run(capsys, "resample", raw, "--grid", "theta_i=0:30:30,phi_i=0:360:180", "--out", out)
    assert code == EXIT_BAD_INPUT and "axes expected one of" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    code, _, err = run(capsys, "resample", bad, "--grid", "theta_i=0:30:30,phi_i=0:360:180,theta_o=0:88:2,"
                       "phi_o=0:360:6", "--out", out)
    assert code == EXIT_BAD_INPUT and "bad.npz" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == sorted(tmp_path.iterdir()) and \
        {p.name for p in tmp_path.iterdir()} == {"clean.npz", "bad.npz"}


def test_table_eval_takes_a_file_of_pairs_and_signed_values_reach_their_checks(capsys, tmp_path):
    points = tmp_path / "pairs.csv"
    points.write_text("theta_i,phi_i,theta_o,phi_o\n30,0,30,180  # the mirror direction\n45 0 10 90\n")
    code = main(["table", "eval", str(SHIPPED), "--points", str(points)])
    out = capsys.readouterr().out.splitlines()
    assert code == EXIT_OK and out[0].startswith("theta_i,phi_i,theta_o,phi_o,R,G,B") and len(out) == 3
    single = main(["table", "eval", str(SHIPPED), "--wi", "30,0", "--wo", "30,180"])
    line = capsys.readouterr().out
    assert single == EXIT_OK and f"R {float(out[1].split(',')[4]):.6g}" in line
    points.write_text("30,0,95,0\n")
    assert main(["table", "eval", str(SHIPPED), "--points", str(points)]) == EXIT_BAD_INPUT
    assert "pair 1: theta must lie in [0, 90]" in capsys.readouterr().err
    with pytest.raises(SystemExit) as usage:
        main(["table", "eval", str(SHIPPED), "--wi", "30,0", "--wo", "-10,0"])
    assert usage.value.code == EXIT_USAGE and "theta = -10.0 deg outside [0, 90]" in capsys.readouterr().err
