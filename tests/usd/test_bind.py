"""usd-brdf bind: a new override layer binds a published material; the shot is never modified."""

from __future__ import annotations

import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import run_cli

GEO = """#usda 1.0
(
    defaultPrim = "Geo"
)

def Xform "Geo"
{
    def Mesh "Cloth"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    }
    def Mesh "Button"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0)]
    }
}
"""

SHOT = """#usda 1.0
(
    defaultPrim = "Shot"
)

def Xform "Shot" (
    kind = "assembly"
)
{
    def Xform "Geo" (
        prepend payload = @./geo.usda@
    )
    {
    }
}
"""


run = run_cli


@pytest.fixture
def scene(tmp_path, capsys):
    (tmp_path / "shot").mkdir()
    (tmp_path / "shot" / "geo.usda").write_text(GEO)
    (tmp_path / "shot" / "shot.usda").write_text(SHOT)
    table = tmp_path / "cotton.exr"
    write_table(BrdfTable.from_model(get_model("cotton_shirt"), "incidentOutgoingIsotropic", (8, 16, 16)), table)
    assert run(capsys, "publish", table, "--name", "cotton", "--out", tmp_path / "assets")[0] == EXIT_OK
    return tmp_path


def _bound(layer, path, purpose=""):
    from usd_brdf.usd import register

    register()
    from pxr import Usd, UsdShade

    stage = Usd.Stage.Open(str(layer))
    assert not stage.GetCompositionErrors()
    mat, rel = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(path)).ComputeBoundMaterial(purpose)
    return stage, mat, rel


def test_bind_into_geometry_behind_a_payload_without_touching_the_shot(capsys, scene):
    shot_files = {p: p.read_bytes() for p in (scene / "shot").iterdir()}
    out = scene / "overrides" / "cotton_bind.usda"
    code, text, err = run(capsys, "bind", "--shot", scene / "shot" / "shot.usda", "--material",
                          scene / "assets" / "cotton" / "cotton.usda", "--prim", "/Shot/Geo/Cloth",
                          "--prim", "/Shot/Geo/Button", "--out", out, "--strength", "strongerThanDescendants")
    assert code == EXIT_OK, err
    assert {p: p.read_bytes() for p in (scene / "shot").iterdir()} == shot_files
    stage, mat, rel = _bound(out, "/Shot/Geo/Cloth")
    assert mat and mat.GetPath() == "/Shot/Materials/cotton"
    assert mat.GetPrim().HasAPI("MeasuredBrdfAPI")                       # the asset came through the reference
    assert mat.ComputeSurfaceSource("usdBrdf")[0].GetPath() == "/Shot/Materials/cotton/MeasuredBrdf"
    from pxr import UsdShade

    assert UsdShade.MaterialBindingAPI.GetMaterialBindingStrength(rel) == "strongerThanDescendants"
    assert _bound(out, "/Shot/Geo/Button")[1].GetPath() == "/Shot/Materials/cotton"
    text = out.read_text()
    assert "@../shot/shot.usda@" in text and "@../assets/cotton/cotton.usda@" in text   # relative paths


def test_purpose_and_unloaded_payloads(capsys, scene):
    out = scene / "bind.usda"
    assert run(capsys, "bind", "--shot", scene / "shot" / "shot.usda", "--material",
               scene / "assets" / "cotton" / "cotton.usda", "--prim", "/Shot/Geo/Cloth", "--out", out,
               "--purpose", "preview")[0] == EXIT_OK
    stage, mat, _ = _bound(out, "/Shot/Geo/Cloth", "preview")
    assert mat.GetPath() == "/Shot/Materials/cotton"
    assert not _bound(out, "/Shot/Geo/Cloth", "full")[1]                # bound for preview only
    from pxr import Usd

    unloaded = Usd.Stage.Open(str(out), Usd.Stage.LoadNone)
    cloth = unloaded.GetPrimAtPath("/Shot/Geo/Cloth")
    assert not cloth.IsDefined()                       # only the override's `over`: the mesh is in the payload
    unloaded.Load("/Shot/Geo")
    cloth = unloaded.GetPrimAtPath("/Shot/Geo/Cloth")
    assert cloth.IsDefined() and cloth.GetTypeName() == "Mesh" and cloth.HasAPI("MaterialBindingAPI")


def test_bad_prims_and_files_are_one_line_errors(capsys, scene):
    out = scene / "bind.usda"
    args = ["bind", "--shot", scene / "shot" / "shot.usda", "--material", scene / "assets" / "cotton" / "cotton.usda",
            "--out", out]
    code, _, err = run(capsys, *args, "--prim", "/Shot/Geo/Nope")
    assert code == EXIT_BAD_INPUT and "--prim /Shot/Geo/Nope: no such prim" in err
    code, _, err = run(capsys, "bind", "--shot", scene / "missing.usda", "--material", scene / "x.usda",
                       "--prim", "/Shot", "--out", out)
    assert code == EXIT_BAD_INPUT and "missing.usda: shot layer not found" in err
    (scene / "broken.usda").write_text("#usda 1.0\ndef Xform \"A\" {\n")
    code, _, err = run(capsys, "bind", "--shot", scene / "broken.usda", "--material", scene / "x.usda",
                       "--prim", "/A", "--out", out)
    assert code == EXIT_BAD_INPUT and "broken.usda" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bind_all_binds_several_materials_in_one_override(capsys, scene):
    from usd_brdf.usd import UsdError
    from usd_brdf.usd.bind import bind_all

    table = scene / "wool.exr"
    write_table(BrdfTable.from_model(get_model("wool_suit"), "incidentOutgoingIsotropic", (4, 8, 8)), table)
    assert run(capsys, "publish", table, "--name", "wool", "--out", scene / "assets")[0] == EXIT_OK
    cotton, wool = scene / "assets" / "cotton" / "cotton.usda", scene / "assets" / "wool" / "wool.usda"
    out = scene / "bind.usda"
    bind_all(scene / "shot" / "shot.usda", [(cotton, ["/Shot/Geo/Cloth"]), (wool, ["/Shot/Geo/Button"])], out)
    assert _bound(out, "/Shot/Geo/Cloth")[1].GetPath() == "/Shot/Materials/cotton"
    assert _bound(out, "/Shot/Geo/Button")[1].GetPath() == "/Shot/Materials/wool"
    out.unlink()
    with pytest.raises(UsdError, match="a material named cotton is already bound"):
        bind_all(scene / "shot" / "shot.usda", [(cotton, ["/Shot/Geo/Cloth"]), (cotton, ["/Shot/Geo/Button"])], out)
    assert not out.exists()
