"""usd-brdf validate: a published asset is clean; each broken rule is found, one line each."""

from __future__ import annotations

import os
import re

import pytest

from usd_brdf.cli import ExitCode, EXIT_BAD_INPUT, EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import run_cli


run = run_cli


@pytest.fixture
def asset(tmp_path, capsys):
    table = tmp_path / "cotton.exr"
    write_table(BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoingIsotropic", (8, 16, 16)), table)
    assert run(capsys, "publish", table, "--name", "cotton", "--out", tmp_path / "assets")[0] == EXIT_OK
    return tmp_path / "assets" / "cotton"


def _table_path(asset):
    """The full table's path as the version's payload layer authors it (``../tables/<digest>.exr``)."""
    return re.search(r"@(\.\./tables/\w+\.exr)@", (asset / "v001" / "cotton_table.usda").read_text()).group(1)


def _table_file(asset):
    return asset / "v001" / _table_path(asset)


def _edit_table_path(asset, new_path):
    layer = asset / "v001" / "cotton_table.usda"
    layer.write_text(layer.read_text().replace(f"@{_table_path(asset)}@", f"@{new_path}@"))


def _notes_only(out):
    """Nothing but notes (checks this USD build cannot make, such as MDL's Sdr lookup)."""
    return all(line.startswith("note: ") for line in out.splitlines())


def test_a_published_asset_is_clean(capsys, asset):
    for layer in (asset / "cotton.usda", asset / "v001" / "cotton.usda"):
        code, out, err = run(capsys, "validate", layer)
        assert code == EXIT_OK, out
        assert _notes_only(out) and "0 error(s), 0 warning(s)" in err


def test_a_missing_table_is_an_error(capsys, asset):
    authored = _table_path(asset)
    os.remove(_table_file(asset))
    code, out, _ = run(capsys, "validate", asset / "cotton.usda")
    assert code == ExitCode.FAIL
    assert f"error: /cotton: table-resolves: @{authored}@ does not resolve to a file" in out


@pytest.mark.parametrize("path", ["../../../etc/passwd", "/etc/passwd", "file:///etc/passwd"])
def test_paths_that_escape_the_asset_are_errors(capsys, asset, path):
    _edit_table_path(asset, path)
    code, out, _ = run(capsys, "validate", asset / "cotton.usda")
    assert code == ExitCode.FAIL and "asset-inside-root" in out and path in out     # found before composing


def test_a_symlink_pointing_outside_is_an_error(capsys, asset, tmp_path):
    outside = tmp_path / "elsewhere.exr"
    table = _table_file(asset)
    os.replace(table, outside)
    os.symlink(outside, table)
    code, out, _ = run(capsys, "validate", asset / "cotton.usda")
    assert code == ExitCode.FAIL and "asset-inside-root" in out and str(outside) in out     # found before composing


def test_a_corrupt_table_and_a_missing_api(capsys, asset):
    _table_file(asset).write_bytes(b"not an exr")
    code, out, _ = run(capsys, "validate", asset / "cotton.usda")
    assert code == ExitCode.FAIL and "table-header" in out
    layer = asset / "v001" / "cotton.usda"
    layer.write_text(layer.read_text().replace('prepend apiSchemas = ["MeasuredBrdfAPI"]', ""))
    code, out, _ = run(capsys, "validate", asset / "cotton.usda")
    assert code == ExitCode.FAIL and "schema-applied" in out


def test_a_missing_file_is_bad_input(capsys, tmp_path):
    code, _, err = run(capsys, "validate", tmp_path / "nope.usda")
    assert code == EXIT_BAD_INPUT and "nope.usda: not found" in err


def test_the_usdz_package_passes_the_usdz_validators_and_the_table_rules(capsys, tmp_path):
    table = tmp_path / "cotton.exr"
    write_table(BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoingIsotropic", (8, 16, 16)), table)
    assert run(capsys, "publish", table, "--name", "cotton", "--out", tmp_path / "assets", "--usdz")[0] == EXIT_OK
    from pxr import UsdValidation

    names = {v.GetMetadata().name for v in UsdValidation.ValidationRegistry().GetOrLoadAllValidators()}
    assert {"usdUtilsValidators:UsdzPackageValidator", "usdUtilsValidators:PackageEncapsulationValidator"} <= names
    code, out, err = run(capsys, "validate", tmp_path / "assets" / "cotton" / "cotton.usdz")
    assert code == EXIT_OK and _notes_only(out), out
    assert "'mdl'" not in out                         # the usdz leaves the mdl context out


def test_validate_prints_no_usd_noise(asset):
    """Sdr's parse of the measured shader's definition made USD warn "Invalid prim name
    '<hash><UsdBrdfMeasured><usdBrdf>'" straight to file descriptor 2 on every validate (and so
    on every publish and in the demo); the line is filtered, other USD diagnostics pass."""
    import subprocess
    import sys

    from tests.conftest import REPO

    out = subprocess.run([sys.executable, "-m", "usd_brdf.cli", "validate", str(asset / "cotton.usda")],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert out.returncode in (EXIT_OK, ExitCode.WARN), out.stderr
    assert "Invalid prim name" not in out.stderr + out.stdout
    assert "Warning: in" not in out.stderr


def test_the_noise_filter_passes_other_diagnostics(capfd):
    from pxr import Tf

    from usd_brdf.usd.validate import _without_usd_noise

    with _without_usd_noise():
        Tf.Warn("Invalid prim name '123<UsdBrdfMeasured><usdBrdf>'")
        Tf.Warn("a real problem")
    err = capfd.readouterr().err
    assert "a real problem" in err and "UsdBrdfMeasured" not in err
