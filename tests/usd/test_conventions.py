"""USD asset conventions (issue 19): the model hierarchy in bound shots, assetInfo following
the version variant, the usdz of the root layer, one Sdr source type, checkers with and
without the env, tables stored once by content, identical republishing, the light preview."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile

import pytest

from usd_brdf.cli import EXIT_OK
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from usd_brdf.usd import register
from usd_brdf.usd.bind import bind
from usd_brdf.usd.publish import publish
from usd_brdf.usd.store import file_digest
from tests.conftest import REPO, run_cli

SHOT = REPO / "assets" / "shot" / "shot.usda"
CLOTH = "/Shot/Geo/Cloth"


def _table(path, model="cotton_shirt", shape=(12, 24, 24)):
    write_table(BrdfTable.from_model(get_model(model), "incidentOutgoingIsotropic", shape), path)
    return path


@pytest.fixture(scope="module")
def asset(tmp_path_factory):
    """cotton published twice from two different tables (v001, v002), bound into the shipped shot."""
    tmp = tmp_path_factory.mktemp("conv")
    first, second = _table(tmp / "cotton.exr"), _table(tmp / "cotton_b.exr", "wool_suit")
    publish(first, "cotton", tmp / "assets")
    publish(second, "cotton", tmp / "assets", usdz=True)
    shot = bind(SHOT, tmp / "assets" / "cotton" / "cotton.usda", [CLOTH], tmp / "shot" / "shot_cotton.usda")
    return {"root": tmp / "assets" / "cotton", "tables": (first, second), "shot": shot}


def _open(path, load=True):
    register()
    from pxr import Usd

    return Usd.Stage.Open(str(path), Usd.Stage.LoadAll if load else Usd.Stage.LoadNone)


def test_the_model_hierarchy_is_intact_down_to_the_bound_material(asset):
    stage = _open(asset["shot"])
    prim = stage.GetPrimAtPath("/Shot/Materials/cotton")
    chain = []
    while not prim.IsPseudoRoot():
        chain.append((str(prim.GetPath()), prim.IsModel()))
        prim = prim.GetParent()
    assert chain == [("/Shot/Materials/cotton", True), ("/Shot/Materials", True), ("/Shot", True)]
    from pxr import Usd

    assert Usd.ModelAPI(stage.GetPrimAtPath("/Shot/Materials")).GetKind() == "group"
    assert [p.GetPath().name for p in Usd.PrimRange(stage.GetPseudoRoot(), Usd.PrimIsModel) if p.GetPath().name
            in ("Geo", "cotton")] == ["Geo", "cotton"]          # model traversals reach the material


def test_a_kindless_shot_root_gets_an_assembly_kind_in_the_override(tmp_path, asset):
    shot = tmp_path / "shot.usda"
    shot.write_text(SHOT.read_text().replace('    kind = "assembly"\n', "").replace(
        "@./geo.usda@", f"@{SHOT.parent / 'geo.usda'}@").replace("@../hdri/", f"@{REPO / 'assets' / 'hdri'}/"))
    out = bind(shot, asset["root"] / "cotton.usda", [CLOTH], tmp_path / "bound.usda")
    stage = _open(out)
    assert stage.GetPrimAtPath("/Shot/Materials/cotton").IsModel()
    assert "kind" not in shot.read_text()                   # the shot's own layer is never written


def test_asset_info_version_follows_the_selected_variant(asset):
    from pxr import Usd

    stage = _open(asset["shot"])
    prim = stage.GetPrimAtPath("/Shot/Materials/cotton")
    vset = prim.GetVariantSets().GetVariantSet("version")
    assert vset.GetVariantSelection() == "v002" and Usd.ModelAPI(prim).GetAssetInfo()["version"] == "v002"
    vset.SetVariantSelection("v001")
    info = Usd.ModelAPI(prim).GetAssetInfo()
    assert info["version"] == "v001" and info["name"] == "cotton"
    table = prim.GetAttribute("inputs:usdBrdf:table").Get().resolvedPath
    assert os.path.basename(table) == f"{file_digest(asset['tables'][0])[:16]}.exr"    # v001's table


def test_the_usdz_packs_the_root_layer_and_opens_standalone(asset, tmp_path):
    from pxr import Ar, Usd

    alone = tmp_path / "elsewhere" / "cotton.usdz"
    alone.parent.mkdir()
    shutil.copyfile(asset["root"] / "cotton.usdz", alone)          # nothing beside it
    names = zipfile.ZipFile(alone).namelist()
    assert names[0] == "cotton.usda" and len(names) == len(set(names))
    assert {"v001/cotton.usda", "v002/cotton.usda", "shaders/UsdBrdfMeasured.usda"} <= set(names)
    assert not [n for n in names if n.endswith((".mdl", ".mbsdf"))]       # a usdz admits no MDL files
    stage = _open(alone)
    assert stage.GetCompositionErrors() == []
    prim = stage.GetDefaultPrim()
    model = Usd.ModelAPI(prim)
    assert (model.GetKind(), model.GetAssetInfo()["version"]) == ("component", "v002")
    assert prim.GetVariantSets().GetVariantSet("version").GetVariantNames() == ["v001", "v002"]
    assert not prim.GetAttribute("outputs:mdl:surface")
    for version, source in zip(("v001", "v002"), asset["tables"]):
        prim.GetVariantSets().GetVariantSet("version").SetVariantSelection(version)
        resolved = prim.GetAttribute("inputs:usdBrdf:table").Get().resolvedPath
        assert Ar.IsPackageRelativePath(resolved) and resolved.startswith(str(alone))
        data = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved)).GetBuffer()
        assert bytes(data) == source.read_bytes()                      # the table itself, from the package
    code, out, err = _cli_validate(alone)
    assert code == EXIT_OK, out


def _cli_validate(path):
    out = subprocess.run([sys.executable, "-m", "usd_brdf.cli", "validate", str(path)], capture_output=True,
                         text=True, cwd=REPO)
    return out.returncode, out.stdout, out.stderr


SDR = """
import json, sys
{setup}
from pxr import Sdr, Usd, UsdShade
node = Sdr.Registry().GetShaderNodeByIdentifier("UsdBrdfMeasured")
stage = Usd.Stage.Open(sys.argv[1])
shader = UsdShade.Shader(stage.GetPrimAtPath("/cotton/MeasuredBrdf"))
declared = shader.GetShaderNodeForSourceType("usdBrdf")
print(json.dumps([node.GetSourceType(), sorted(node.GetShaderInputNames()),
                  declared.GetSourceType(), sorted(declared.GetShaderInputNames())]))
"""


def _python(code, *args, env_shell=False):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PXR_", "TF_"))}
    if env_shell:
        cmd = ["bash", "-c", f'eval "$({sys.executable} -m usd_brdf.cli env)" && exec {sys.executable} -c "$0" "$@"',
               code, *map(str, args)]
    else:
        cmd = [sys.executable, "-c", code, *map(str, args)]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_sdr_sees_one_source_type_through_the_env_and_through_register(asset):
    layer = asset["root"] / "cotton.usda"
    through_env = json.loads(_python(SDR.format(setup=""), layer, env_shell=True))
    through_register = json.loads(_python(SDR.format(setup="import usd_brdf.usd as u; u.register()"), layer))
    inputs = ["scale", "table", "tangentRotation", "tint"]
    assert through_env == through_register == ["", inputs, "usdBrdf", inputs]


CHECK = """
import json, sys
from pxr import Usd, UsdValidation
found = []
for path in sys.argv[1:]:
    stage = Usd.Stage.Open(path)
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    for e in UsdValidation.ValidationContext(validators).Validate(stage):
        if e.GetType() in (UsdValidation.ValidationErrorType.Error, UsdValidation.ValidationErrorType.Warn):
            found.append([str(e.GetType()).rsplit(".", 1)[-1], e.GetName(), e.GetMessage()])
print(json.dumps(found))
"""


@pytest.mark.parametrize("env", [False, True], ids=["without-env", "with-env"])
def test_usd_validation_finds_no_error_on_the_measured_shader(asset, env):
    """Raw UsdValidation (every validator) in a fresh process, with `usd-brdf env` in effect or
    nothing at all, on the asset, its usdz and a bound shot. The measured shader is known
    either way (it declares its own definition). With the env, Sdr also knows the mtlx
    context's ND_ nodes (usd_brdf.usd.sdr_mtlx's definitions, from MaterialX's data library),
    their input types included: the one error left is MDL's, which no usd-core can clear (no
    Sdr parser for MDL, and Python cannot add one). Without the env a usd-core process knows
    no ND_ node (an info:id shader cannot carry its own definition): those errors stay, one
    per node; `usd-brdf validate` registers the definitions and reports MDL's as a note."""
    found = json.loads(_python(CHECK, asset["root"] / "cotton.usda", asset["root"] / "cotton.usdz", asset["shot"],
                               env_shell=env))
    left = [f for f in found if not _unknown_here(f[1], f[2])]
    assert left == []
    assert [f for f in found if "'mdl'" in f[2]] and not [f for f in found if "MeasuredBrdf" in f[2]]
    nd = [f for f in found if "shaderId 'ND_" in f[2]]
    if env:
        assert nd == [] and all(f[1] == "MissingSourceTypeInRegistry" and "'mdl'" in f[2] for f in found)
    else:
        assert len(nd) >= 3 * 7                         # at least 7 ND_ shaders in each of the 3 files


def _unknown_here(name, message):
    """A ShaderSdrCompliance finding about a plugin usd-core lacks (MDL's parser, MaterialX's nodes)."""
    return (name == "MissingSourceTypeInRegistry" and "sourceType 'mdl'" in message
            or name == "MissingShaderIdInRegistry" and "shaderId 'ND_" in message)


def test_compliance_checker_where_available(asset):
    try:
        from pxr.UsdUtils.complianceChecker import ComplianceChecker
    except ImportError:
        pytest.skip("this usd-core has no UsdUtils ComplianceChecker (replaced by UsdValidation)")
    checker = ComplianceChecker(rootPackageOnly=False, skipVariants=False, verbose=False)
    checker.CheckCompliance(str(asset["root"] / "cotton.usdz"))
    assert checker.GetErrors() == [] and checker.GetFailedChecks() == []


def test_the_project_validator_is_clean_on_assets_and_shots(asset, capsys):
    for path in (asset["root"] / "cotton.usda", asset["root"] / "v001" / "cotton.usda", asset["root"] / "cotton.usdz",
                 asset["shot"]):
        code, out, err = run_cli(capsys, "validate", path)
        assert code == EXIT_OK, out
        assert "0 error(s), 0 warning(s)" in err
        assert all(line.startswith("note: ") and ("no Sdr parser for MDL" in line or "no MaterialX Sdr plugin" in line)
                   for line in out.splitlines())


def test_identical_tables_are_stored_once(tmp_path):
    table = _table(tmp_path / "silk.exr")
    publish(table, "silk", tmp_path / "assets")
    publish(table, "silk", tmp_path / "assets", force=True)       # identical input, published anyway
    root = tmp_path / "assets" / "silk"
    digest = file_digest(table)[:16]
    assert sorted(p.name for p in (root / "tables").iterdir()) == [
        f"{digest}.exr", f"{digest}.mbsdf", f"{digest}.preview.exr"]
    assert (root / "tables" / f"{digest}.exr").read_bytes() == table.read_bytes()
    assert (root / "v001" / "silk_table.usda").read_text() == (root / "v002" / "silk_table.usda").read_text()
    assert f"@../tables/{digest}.exr@" in (root / "v002" / "silk_table.usda").read_text()
    assert not list(root.glob("v00*/tables"))                     # no per-version copies


def _snapshot(folder):
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.stat().st_size) for p in folder.rglob("*")}


def test_republishing_identical_input_writes_nothing_unless_forced(tmp_path, capsys):
    table = _table(tmp_path / "silk.exr")
    assert run_cli(capsys, "publish", table, "--name", "silk", "--out", tmp_path / "assets")[0] == EXIT_OK
    before = _snapshot(tmp_path / "assets")
    copy = shutil.copyfile(table, tmp_path / "renamed.exr")          # same bytes under another name
    code, out, err = run_cli(capsys, "publish", copy, "--name", "silk", "--out", tmp_path / "assets")
    assert code == EXIT_OK, err
    assert out.startswith("unchanged: ") and "identical to version v001" in out and "--force" in out
    assert _snapshot(tmp_path / "assets") == before
    code, out, _ = run_cli(capsys, "publish", table, "--name", "silk", "--out", tmp_path / "assets", "--force")
    assert code == EXIT_OK and "version v002" in out
    _table(tmp_path / "silk.exr", "wool_suit")                        # a new measurement: a new version
    code, out, _ = run_cli(capsys, "publish", table, "--name", "silk", "--out", tmp_path / "assets")
    assert code == EXIT_OK and "version v003" in out


def _asset_values(stage):
    """Every resolved asset path of every attribute of the composed stage."""
    from pxr import Sdf

    out = set()
    for prim in stage.TraverseAll():
        for attr in prim.GetAttributes():
            if attr.GetTypeName() == Sdf.ValueTypeNames.Asset and attr.Get() is not None:
                out.add(attr.Get().resolvedPath)
    return out


def test_a_layout_stage_resolves_only_the_preview_table(asset):
    from pxr import Sdf, Usd, UsdShade

    from usd_brdf.usd.material import measured_inputs

    full = str(asset["root"] / "tables" / f"{file_digest(asset['tables'][1])[:16]}.exr")
    preview = full.replace(".exr", ".preview.exr")
    for layout in (_open(asset["shot"], load=False),
                   Usd.Stage.OpenMasked(str(asset["shot"]), Usd.StagePopulationMask([Sdf.Path("/Shot/Materials")]),
                                        Usd.Stage.LoadNone)):
        inputs = measured_inputs(UsdShade.Material(layout.GetPrimAtPath("/Shot/Materials/cotton")))
        assert str(inputs.table) == preview
        assert full not in _asset_values(layout)
        assert not [x for x in layout.GetUsedLayers() if x.identifier.endswith("cotton_table.usda")]
    loaded = _open(asset["shot"])
    assert str(measured_inputs(UsdShade.Material(loaded.GetPrimAtPath("/Shot/Materials/cotton"))).table) == full
    coarse, table = (_read(preview), _read(full))
    assert max(coarse.shape) <= 8 < max(table.shape)
    assert os.path.getsize(preview) < os.path.getsize(full) / 5


def _read(path):
    from usd_brdf.table.formats import read_table

    return read_table(path)


def test_the_renderer_reads_the_full_table_by_default(asset, monkeypatch):
    from usd_brdf.render import scene_materials
    from usd_brdf.render.scene import load_scene

    read = []
    original = scene_materials.read_resolved_table
    monkeypatch.setattr(scene_materials, "read_resolved_table", lambda p: read.append(p) or original(p))
    scene = load_scene(asset["shot"], working_space="Linear Rec.709 (sRGB)")
    assert [m.kind for m in scene.materials if m.path == "/Shot/Materials/cotton"] == ["measured"]
    assert read == [str(asset["root"] / "tables" / f"{file_digest(asset['tables'][1])[:16]}.exr")]
