"""usd-brdf publish: the asset folder, the Material and its contexts, versions, refusals."""

from __future__ import annotations

import subprocess
import sys

import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from usd_brdf.usd.store import file_digest
from tests.conftest import REPO, run_cli


@pytest.fixture(scope="module")
def table_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("t") / "cotton.exr"
    table = BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoingIsotropic", (12, 24, 24))
    write_table(table, path)
    return path


run = run_cli


INSPECT = """
import sys
from pxr import Sdf, Usd, UsdShade
stage = Usd.Stage.Open(sys.argv[1])
assert not stage.GetCompositionErrors(), stage.GetCompositionErrors()
prim = stage.GetDefaultPrim()
model = Usd.ModelAPI(prim)
m = UsdShade.Material(prim)
print(prim.GetName(), model.GetKind(), model.GetAssetInfo()["version"],
      ",".join(prim.GetVariantSets().GetVariantSet("version").GetVariantNames()), prim.HasAPI("MeasuredBrdfAPI"),
      m.ComputeSurfaceSource("")[0].GetPath(), m.ComputeSurfaceSource("glslfx")[0].GetPath(),
      m.ComputeSurfaceSource("usdBrdf")[0].GetPath(),
      prim.GetAttribute("inputs:usdBrdf:table").Get().resolvedPath,
      prim.GetAttribute("usdBrdf:provenance:resampleMethod").Get())
"""


def _inspect(root_layer):
    """Open the asset as usdview would: another process, only `usd-brdf env` set up."""
    script = f'eval "$({sys.executable} -m usd_brdf.cli env)" && {sys.executable} -c \'{INSPECT}\' {root_layer}'
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.split()


def test_publish_two_versions_side_by_side(capsys, tmp_path, table_file):
    code, out, err = run(capsys, "publish", table_file, "--name", "cotton", "--out", tmp_path)
    assert code == EXIT_OK, err
    code, out, err = run(capsys, "publish", table_file, "--name", "cotton", "--out", tmp_path, "--usdz", "--force")
    assert code == EXIT_OK, err and "version v002" in out
    root = tmp_path / "cotton"
    assert sorted(p.name for p in root.iterdir()) == ["cotton.usda", "cotton.usdz", "shaders", "tables", "v001", "v002"]
    stored = root / "tables" / f"{file_digest(table_file)[:16]}.exr"
    assert stored.read_bytes() == table_file.read_bytes()
    assert sorted(p.name for p in (root / "v002").iterdir()) == [".usd-brdf-output", "cotton.mdl", "cotton.mtlx",
                                                                 "cotton.usda", "cotton_table.usda"]
    fields = _inspect(root / "cotton.usda")
    assert fields[:5] == ["cotton", "component", "v002", "v001,v002", "True"]
    assert fields[5:8] == ["/cotton/PreviewSurface", "/cotton/PreviewSurface", "/cotton/MeasuredBrdf"]
    assert fields[8] == str(stored)
    assert fields[9] == "analytic"              # tabulated from the cotton_shirt model


def test_an_existing_version_is_refused_without_force(capsys, tmp_path, table_file):
    assert run(capsys, "publish", table_file, "--name", "cotton", "--out", tmp_path)[0] == EXIT_OK
    before = (tmp_path / "cotton" / "v001" / "cotton.usda").read_bytes()
    code, _, err = run(capsys, "publish", table_file, "--name", "cotton", "--out", tmp_path, "--version", "1")
    assert code == EXIT_BAD_INPUT and "version 1 of cotton exists; pass --force" in err
    assert len(err.strip().splitlines()) == 1
    assert (tmp_path / "cotton" / "v001" / "cotton.usda").read_bytes() == before
    code, _, err = run(capsys, "publish", table_file, "--name", "cotton", "--out", tmp_path, "--version", "1", "--force")
    assert code == EXIT_OK, err
    assert sorted(p.name for p in (tmp_path / "cotton").iterdir()) == ["cotton.usda", "shaders", "tables", "v001"]
    assert len(list((tmp_path / "cotton" / "tables").iterdir())) == 3     # the table, its preview, its .mbsdf


def test_the_material_carries_the_fit_and_its_error(tmp_path, table_file):
    from usd_brdf.usd import register
    from usd_brdf.usd.publish import publish

    register()
    from pxr import Usd, UsdShade

    r = publish(table_file, "cotton", tmp_path)
    stage = Usd.Stage.Open(str(r.version_layer))
    prim = stage.GetDefaultPrim()
    assert prim.GetAttribute("usdBrdf:previewFitError").Get() == pytest.approx(r.preview_fit_error, rel=1e-6)
    assert 0.0 < r.preview_fit_error < 0.5
    preview = UsdShade.Shader(stage.GetPrimAtPath("/cotton/PreviewSurface"))
    assert preview.GetIdAttr().Get() == "UsdPreviewSurface"
    assert 0.0 <= preview.GetInput("roughness").Get() <= 1.0
    measured = UsdShade.Shader(stage.GetPrimAtPath("/cotton/MeasuredBrdf"))
    source = measured.GetInput("table").GetConnectedSources()[0][0]
    assert source.source.GetPath() == prim.GetPath() and source.sourceName == "usdBrdf:table"


@pytest.mark.parametrize("name", ["1cotton", "cot ton", "../x", ""])
def test_bad_names_are_refused(capsys, tmp_path, table_file, name):
    code, _, err = run(capsys, "publish", table_file, "--name", name, "--out", tmp_path)
    assert code == EXIT_BAD_INPUT and "expected a USD identifier" in err
    assert list(tmp_path.iterdir()) == []


def test_a_resampled_table_carries_its_provenance_into_the_asset(capsys, tmp_path):
    import hashlib

    from usd_brdf.raw import write_raw_npz
    from tests.resample.helpers import cleaned_scan

    raw, _ = cleaned_scan("cotton_shirt", [(0.0, 0.0), (30.0, 0.0), (30.0, 180.0)], step=5.0,
                          planes=list(range(0, 360, 30)))
    write_raw_npz(raw, tmp_path / "clean.npz")
    grid = "theta_i=0:30:30,phi_i=0:360:180,theta_o=0:88:4,phi_o=0:360:10"
    assert run(capsys, "resample", tmp_path / "clean.npz", "--grid", grid, "--out", tmp_path / "t.exr")[0] == EXIT_OK
    assert run(capsys, "publish", tmp_path / "t.exr", "--name", "cotton", "--out", tmp_path / "assets")[0] == EXIT_OK
    from usd_brdf.usd import register

    register()
    from pxr import Usd

    stage = Usd.Stage.Open(str(tmp_path / "assets" / "cotton" / "cotton.usda"))
    prim = stage.GetDefaultPrim()
    digest = hashlib.sha256((tmp_path / "clean.npz").read_bytes()).hexdigest()
    assert prim.GetAttribute("usdBrdf:provenance:rawDigest").Get() == digest
    assert prim.GetAttribute("usdBrdf:provenance:resampleMethod").Get() == "nurbs"
    assert prim.GetAttribute("usdBrdf:provenance:sampleName").Get() == "cotton_shirt"
    assert 0.0 < prim.GetAttribute("usdBrdf:provenance:resampleError").Get() < 0.05
