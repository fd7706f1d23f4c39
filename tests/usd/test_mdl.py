"""The mdl render context (issue 19 item 6): the USD structure and the generated module's text.

No MDL compiler or SDK is installed here, so the module is checked at the syntax level
(usd_brdf.usd.mdl.check_module) and its resource is read back with the project's own
.mbsdf reader; compiling it is left to an MDL renderer (docs/usd-assets.md says so).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import read_table, write_table
from usd_brdf.usd import register
from usd_brdf.usd.mdl import check_module, mdl_identifier, module_text
from usd_brdf.usd.publish import publish
from usd_brdf.usd.store import file_digest


@pytest.fixture(scope="module")
def published(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mdl")
    table = BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoingIsotropic", (10, 20, 20))
    write_table(table, tmp / "silk.exr")
    result = publish(tmp / "silk.exr", "silk", tmp / "assets")
    return tmp, table, result


def _material(published):
    register()
    from pxr import Usd, UsdShade

    stage = Usd.Stage.Open(str(published[2].root_layer))
    return stage, UsdShade.Material(stage.GetDefaultPrim())


def test_the_mdl_surface_is_a_source_asset_shader_on_the_generated_module(published):
    from pxr import UsdShade

    tmp, _, result = published
    stage, material = _material(published)
    assert stage.GetCompositionErrors() == []
    output = material.GetSurfaceOutput("mdl")
    source = output.GetConnectedSources()[0][0]
    shader = UsdShade.Shader(source.source.GetPrim())
    assert (str(shader.GetPath()), source.sourceName) == ("/silk/MdlSurface", "out")
    assert shader.GetImplementationSource() == "sourceAsset"
    assert shader.GetSourceTypes() == ["mdl"]
    asset = shader.GetSourceAsset("mdl")
    assert asset.path == "./silk.mdl" and asset.resolvedPath == str(result.version_layer.parent / "silk.mdl")
    assert shader.GetSourceAssetSubIdentifier("mdl") == "silk"
    for name, interface in (("tint", "usdBrdf:tint"), ("scale", "usdBrdf:scale")):
        connected = shader.GetInput(name).GetConnectedSources()[0][0]
        assert connected.source.GetPath() == material.GetPath() and connected.sourceName == interface
    # the other contexts are untouched: usdBrdf and universal still reach their own shaders
    assert material.ComputeSurfaceSource("usdBrdf")[0].GetPath().name == "MeasuredBrdf"
    assert material.ComputeSurfaceSource("")[0].GetPath().name == "PreviewSurface"


def test_the_module_text_declares_imports_and_exports_the_material(published):
    module = published[2].version_layer.parent / "silk.mdl"
    text = module.read_text()
    assert text.startswith("mdl 1.6;\n")
    assert re.search(r"^import ::df::\*;$", text, re.M) and re.search(r"^import ::anno::\*;$", text, re.M)
    signature = re.search(r"export material silk\(\s*color tint = color\(1\.0, 1\.0, 1\.0\)\s*\[\[.*?\]\],\s*"
                          r"float scale = 1\.0", text, re.S)
    assert signature, text
    assert "df::measured_bsdf(" in text and "mode: df::scatter_reflect" in text and "df::tint(" in text
    check = check_module(module, "silk")
    assert check.problems == () and check.version == "1.6" and check.materials == ("silk",)


def test_the_measurement_resource_is_relative_resolves_and_holds_the_table(published):
    tmp, table, result = published
    module = result.version_layer.parent / "silk.mdl"
    (resource,) = check_module(module).resources
    digest = file_digest(tmp / "silk.exr")[:16]
    assert resource == f"../tables/{digest}.mbsdf"                       # strict relative, inside the asset
    mbsdf = (module.parent / resource).resolve()
    assert mbsdf == (tmp / "assets" / "silk" / "tables" / f"{digest}.mbsdf").resolve()
    back = read_table(mbsdf)                                             # the .mbsdf reads as the same BRDF
    rng = np.random.default_rng(3)
    wi, wo = _directions(rng, 400), _directions(rng, 400)
    expected, found = table.eval(wi, wo), back.eval(wi, wo)
    assert np.median(np.abs(found - expected) / np.maximum(expected, 1e-3)) < 0.1


def _directions(rng, n):
    mu = rng.uniform(0.2, 0.95, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    s = np.sqrt(1 - mu * mu)
    return np.stack([s * np.cos(phi), s * np.sin(phi), mu], axis=1)


def test_the_module_checker_finds_broken_modules(tmp_path):
    (tmp_path / "m.mbsdf").write_bytes(b"x")
    good = module_text("m", "./m.mbsdf")
    cases = {
        "version": good.replace("mdl 1.6;", ""),
        "::df is not imported": good.replace("import ::df::*;", ""),
        "exports no material 'm'": good.replace("export material m(", "export material n("),
        "does not resolve": good.replace("./m.mbsdf", "./missing.mbsdf"),
        "not a strict relative path": good.replace("./m.mbsdf", "m.mbsdf"),
        "unbalanced ()": good.replace("mode: df::scatter_reflect\n", "mode: df::scatter_reflect(\n"),
    }
    assert check_module(_write(tmp_path, "m.mdl", good), "m").problems == ()
    for i, (problem, text) in enumerate(cases.items()):
        found = check_module(_write(tmp_path, f"c{i}.mdl", text), "m").problems
        assert len(found) >= 1 and any(problem in f for f in found), (problem, found)


def _write(folder, name, text):
    (folder / name).write_text(text)
    return folder / name


def test_mdl_names_avoid_reserved_words():
    assert mdl_identifier("silk") == "silk"
    assert mdl_identifier("material") == "m_material" and mdl_identifier("color") == "m_color"
    assert mdl_identifier("_wool") == "m_wool" and mdl_identifier("a__b") == "m_a_b"
    with pytest.raises(ValueError):
        module_text("material", "./x.mbsdf")
    with pytest.raises(ValueError):
        module_text("m", "/abs/x.mbsdf")


def test_the_project_validator_checks_the_module(published, capsys):
    from tests.conftest import run_cli

    tmp, _, result = published
    module = result.version_layer.parent / "silk.mdl"
    text = module.read_text()
    try:
        module.write_text(text.replace("import ::df::*;", ""))
        code, out, _ = run_cli(capsys, "validate", result.root_layer)
        assert code == 11 and "error: /silk/MdlSurface: mdl-module:" in out and "::df is not imported" in out
    finally:
        module.write_text(text)
    assert run_cli(capsys, "validate", result.root_layer)[0] == 0


def test_an_anisotropic_table_takes_the_openpbr_graph_s_mdl_from_materialx(tmp_path):
    """The .mbsdf is isotropic; an anisotropic table's mdl context is MaterialX's MDL of the
    OpenPBR graph, its tint, scale and tangent rotation parameters connected to the Material."""
    pytest.importorskip("MaterialX.PyMaterialXGenMdl", reason="needs the materialx package's MDL generator")
    table = BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", (4, 8, 6, 12))
    write_table(table, tmp_path / "aniso.exr")
    result = publish(tmp_path / "aniso.exr", "aniso", tmp_path / "assets")
    register()
    from pxr import Usd, UsdShade

    stage = Usd.Stage.Open(str(result.root_layer))
    material = UsdShade.Material(stage.GetDefaultPrim())
    shader = UsdShade.Shader(material.GetSurfaceOutput("mdl").GetConnectedSources()[0][0].source.GetPrim())
    module = result.version_layer.parent / "aniso.mdl"
    assert shader.GetSourceAsset("mdl").resolvedPath == str(module)
    assert not list((tmp_path / "assets" / "aniso" / "tables").glob("*.mbsdf"))   # no isotropized export
    check = check_module(module, shader.GetSourceAssetSubIdentifier("mdl"))
    assert check.problems == () and check.resources == ()
    assert "::materialx::pbrlib_1_10" in module.read_text() and "open_pbr" in module.read_text()
    connected = {i.GetBaseName(): i.GetConnectedSources()[0][0].sourceName for i in shader.GetInputs()}
    assert sorted(connected.values()) == ["usdBrdf:scale", "usdBrdf:tangentRotation", "usdBrdf:tint"]
    for parameter in connected:                              # each is a parameter of the exported material
        assert re.search(rf"\b{parameter}\s*=", module.read_text())
