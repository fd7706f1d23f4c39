"""What a TD does in usdview with a bound shot, done in another process that knows the schema
only through the `usd-brdf env` variables: unload and load the geometry payload, switch the
material's version variant (in the session layer, as usdview does), follow the binding to
the measured shader and its resolved table."""

from __future__ import annotations

import json
import subprocess
import sys

from usd_brdf.cli import EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from usd_brdf.usd.store import file_digest
from tests.conftest import REPO, run_cli
from tests.usd.test_bind import GEO, SHOT

run = run_cli

SESSION = r"""
import json, sys
from pxr import Usd, UsdShade

def state(stage):
    cloth = stage.GetPrimAtPath("/Shot/Geo/Cloth")
    mat_prim = stage.GetPrimAtPath("/Shot/Materials/cotton")
    mat = UsdShade.Material(mat_prim)
    bound = UsdShade.MaterialBindingAPI(cloth).ComputeBoundMaterial()[0] if cloth.IsDefined() else None
    measured = mat.ComputeSurfaceSource("usdBrdf")[0]
    preview = mat.ComputeSurfaceSource("glslfx")[0]
    return {
        "cloth_defined": cloth.IsValid() and cloth.IsDefined(),
        "bound": str(bound.GetPath()) if bound else None,
        "kind": Usd.ModelAPI(mat_prim).GetKind(),
        "apis": list(mat_prim.GetAppliedSchemas()),
        "version": mat_prim.GetVariantSets().GetVariantSet("version").GetVariantSelection(),
        "versions": mat_prim.GetVariantSets().GetVariantSet("version").GetVariantNames(),
        "scale_fallback": Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("MeasuredBrdfAPI")
                              .GetAttributeFallbackValue("inputs:usdBrdf:scale"),
        "measured": str(measured.GetPath()) if measured else None,
        "measured_id": UsdShade.Shader(measured.GetPrim()).GetSourceAssetSubIdentifier("usdBrdf") if measured else None,
        "preview_id": UsdShade.Shader(preview.GetPrim()).GetIdAttr().Get() if preview else None,
        "roughness": UsdShade.Shader(preview.GetPrim()).GetInput("roughness").Get() if preview else None,
        "table": mat_prim.GetAttribute("inputs:usdBrdf:table").Get().resolvedPath,
        "errors": [str(e) for e in stage.GetCompositionErrors()],
    }

stage = Usd.Stage.Open(sys.argv[1], Usd.Stage.LoadAll)
states = {"loaded": state(stage)}
stage.Unload("/Shot/Geo")
states["unloaded"] = state(stage)
stage.Load("/Shot/Geo")
states["reloaded"] = state(stage)
with Usd.EditContext(stage, stage.GetSessionLayer()):
    stage.GetPrimAtPath("/Shot/Materials/cotton").GetVariantSets().GetVariantSet("version").SetVariantSelection("v001")
states["v001"] = state(stage)
states["session_dirty_only"] = [l.identifier for l in stage.GetUsedLayers() if l.dirty] == [
    stage.GetSessionLayer().identifier]
print(json.dumps(states))
"""


def _usdview_session(layer, tmp_path):
    script = tmp_path / "session.py"
    script.write_text(SESSION)
    command = f'eval "$({sys.executable} -m usd_brdf.cli env)" && {sys.executable} {script} {layer}'
    out = subprocess.run(["bash", "-c", command], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout)


def test_payload_unload_load_and_version_switching(capsys, tmp_path):
    (tmp_path / "shot").mkdir()
    (tmp_path / "shot" / "geo.usda").write_text(GEO)
    (tmp_path / "shot" / "shot.usda").write_text(SHOT)
    for version, roughness_model in ((1, "cotton_shirt"), (2, "silk_lining")):
        table = tmp_path / f"t{version}" / "cotton.exr"
        table.parent.mkdir()
        write_table(BrdfTable.from_model(get_model(roughness_model), "incidentOutgoingIsotropic", (8, 16, 16)), table)
        assert run(capsys, "publish", table, "--name", "cotton", "--out", tmp_path / "assets")[0] == EXIT_OK
    out = tmp_path / "bind.usda"
    assert run(capsys, "bind", "--shot", tmp_path / "shot" / "shot.usda", "--material",
               tmp_path / "assets" / "cotton" / "cotton.usda", "--prim", "/Shot/Geo/Cloth", "--out", out)[0] == EXIT_OK
    states = _usdview_session(out, tmp_path)
    loaded = states["loaded"]
    assert loaded["errors"] == []
    assert loaded["cloth_defined"] and loaded["bound"] == "/Shot/Materials/cotton"
    assert loaded["kind"] == "component" and loaded["apis"] == ["MeasuredBrdfAPI"]
    assert loaded["scale_fallback"] == 1.0
    assert loaded["measured"] == "/Shot/Materials/cotton/MeasuredBrdf" and loaded["measured_id"] == "UsdBrdfMeasured"
    assert loaded["preview_id"] == "UsdPreviewSurface"
    assert loaded["version"] == "v002" and loaded["versions"] == ["v001", "v002"]
    stored = {v: tmp_path / "assets" / "cotton" / "tables" / f"{file_digest(tmp_path / f't{v}' / 'cotton.exr')[:16]}.exr"
              for v in (1, 2)}                  # each version's table, stored once by content
    assert loaded["table"] == str(stored[2])

    assert not states["unloaded"]["cloth_defined"] and states["unloaded"]["bound"] is None
    assert states["unloaded"]["measured"] == loaded["measured"]          # the material is not in the payload
    assert states["reloaded"] == loaded

    v1 = states["v001"]
    assert v1["version"] == "v001" and v1["bound"] == "/Shot/Materials/cotton"
    assert v1["table"] == str(stored[1])
    assert v1["roughness"] != loaded["roughness"]              # each version carries its own preview fit
    assert states["session_dirty_only"]                        # nothing but the session layer was edited
