"""Reading a measured material the way a renderer does: through the interface connections."""

from __future__ import annotations

from usd_brdf.cli import EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from usd_brdf.usd import register
from usd_brdf.usd.material import measured_inputs
from usd_brdf.usd.store import file_digest
from tests.conftest import run_cli


def test_inputs_follow_the_interface_and_stronger_opinions(capsys, tmp_path):
    table = tmp_path / "wool.exr"
    write_table(BrdfTable.from_model(get_model("wool_suit"), "incidentOutgoingIsotropic", (4, 8, 8)), table)
    assert run_cli(capsys, "publish", table, "--name", "wool", "--out", tmp_path / "assets")[0] == EXIT_OK
    register()
    from pxr import Gf, Usd, UsdShade

    root = tmp_path / "assets" / "wool" / "wool.usda"
    stage = Usd.Stage.Open(str(root))
    inputs = measured_inputs(UsdShade.Material(stage.GetDefaultPrim()))
    stored = f"{file_digest(table)[:16]}.exr"          # content-addressed, shared by the versions
    assert inputs.shader == "/wool/MeasuredBrdf" and inputs.table_authored == f"../tables/{stored}"
    assert inputs.table == tmp_path / "assets" / "wool" / "tables" / stored
    assert (inputs.scale, inputs.tint, inputs.tangent_rotation_deg) == (1.0, (1.0, 1.0, 1.0), 0.0)

    # A shot's opinion on the Material's interface reaches the shader (session layer here).
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        material = UsdShade.Material(stage.GetDefaultPrim())
        material.GetInput("usdBrdf:tint").Set(Gf.Vec3f(0.5, 0.25, 1.0))
        material.GetInput("usdBrdf:tangentRotation").Set(30.0)
    inputs = measured_inputs(material)
    assert inputs.tint == (0.5, 0.25, 1.0) and inputs.tangent_rotation_deg == 30.0


def test_a_material_without_the_measured_shader_has_no_inputs(tmp_path):
    register()
    from pxr import Usd, UsdShade

    stage = Usd.Stage.CreateInMemory()
    material = UsdShade.Material.Define(stage, "/M")
    preview = UsdShade.Shader.Define(stage, "/M/P")
    preview.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(preview.ConnectableAPI(), "surface")
    assert measured_inputs(material) is None
