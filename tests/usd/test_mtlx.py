"""The published OpenPBR Surface fit: the ``.mtlx`` beside the version layer (validated by
MaterialX, compiled by its OSL, GLSL and MDL generators) and the UsdShade graph."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("MaterialX", reason="materialx is a dependency (pyproject); not installed here")

from usd_brdf.models import get_model                         # noqa: E402
from usd_brdf.models.openpbr import OpenPbrSurface              # noqa: E402
from usd_brdf.table import BrdfTable                            # noqa: E402
from usd_brdf.table.formats import write_table                  # noqa: E402
from usd_brdf.usd import UsdError                               # noqa: E402
from usd_brdf.usd.mtlx import SURFACE_ID, mtlx_text, read_openpbr, shader_code   # noqa: E402
from usd_brdf.usd.publish import publish                        # noqa: E402


@pytest.fixture(scope="module")
def published(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mtlx")
    table = tmp / "silk.exr"
    write_table(BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", (6, 8, 12, 24)), table)
    return publish(table, "silk", tmp / "assets")


def test_the_mtlx_validates_and_every_generator_compiles_it(published):
    import MaterialX as mx

    path = published.version_layer.with_suffix(".mtlx")
    assert path.is_file()
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(path))
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    doc.importLibrary(lib)
    ok, message = doc.validate()
    assert ok, message
    shaders = [n for n in doc.getNodes() if n.getCategory() == "open_pbr_surface"]
    assert len(shaders) == 1 and shaders[0].getNodeDef().getName() == SURFACE_ID
    assert doc.getNodes()[-1].getCategory() == "surfacematerial" or doc.getMaterialNodes()
    for target, marker in (("osl", "shader"), ("glsl", "void main"), ("mdl", "mdl")):
        code = shader_code(str(path), target)
        assert marker in code and len(code) > 5000, target


def test_the_version_layer_carries_a_materialx_graph_in_usdshade(published):
    from pxr import Usd, UsdShade

    stage = Usd.Stage.Open(str(published.root_layer))
    material = UsdShade.Material(stage.GetDefaultPrim())
    source = material.ComputeSurfaceSource("mtlx")[0]
    shader = UsdShade.Shader(source.GetPrim())
    assert shader.GetIdAttr().Get() == SURFACE_ID
    ids = {str(UsdShade.Shader(p).GetIdAttr().Get()) for p in material.GetPrim().GetChildren()}
    assert {"ND_multiply_color3", "ND_multiply_color3FA", "ND_rotate3d_vector3", "ND_tangent_vector3"} <= ids
    base = shader.GetInput("base_color").GetConnectedSources()[0][0].source
    assert UsdShade.Shader(base.GetPrim()).GetIdAttr().Get() == "ND_multiply_color3"
    error = material.GetPrim().GetAttribute("usdBrdf:openPbrFitError").Get()
    assert error == pytest.approx(published.openpbr_fit_error, rel=1e-6)
    assert 0.0 < error < published.preview_fit_error
    assert "OpenPBR fit error" in published.summary()
    graph = read_openpbr(material)
    # silk's warp lobe is narrow along +X: OpenPBR's tangent (its rough direction) turns ~90 degrees
    assert graph.surface.specular_roughness_anisotropy > 0.3
    assert abs(np.cos(graph.surface.specular_rotation)) < 0.3


def test_overrides_on_the_material_reach_the_graph(published):
    """A stronger opinion on tint, scale and tangentRotation changes what the mtlx context reads."""
    from pxr import Gf, Usd, UsdShade

    stage = Usd.Stage.Open(str(published.root_layer))
    material = UsdShade.Material(stage.GetDefaultPrim())
    before = read_openpbr(material).surface
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        material.GetInput("usdBrdf:tint").Set(Gf.Vec3f(0.5, 1.0, 0.25))
        material.GetInput("usdBrdf:scale").Set(2.0)
        material.GetInput("usdBrdf:tangentRotation").Set(30.0)
    after = read_openpbr(material).surface
    factor = np.array([1.0, 2.0, 0.5])
    assert np.allclose(after.base_color, before.base_color * factor, rtol=1e-5)
    assert np.allclose(after.specular_color, before.specular_color * factor, rtol=1e-5)
    assert after.specular_rotation == pytest.approx(before.specular_rotation + np.radians(30.0), abs=1e-5)
    assert after.specular_roughness == pytest.approx(before.specular_roughness)


def test_an_unsupported_node_in_the_graph_is_a_one_line_error(tmp_path):
    from pxr import Gf, Sdf, Usd, UsdShade

    from usd_brdf.usd import register
    from usd_brdf.usd.mtlx import author_openpbr

    register()
    stage = Usd.Stage.CreateInMemory()
    material = UsdShade.Material.Define(stage, "/Look")
    material.CreateInput("usdBrdf:tint", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(1, 1, 1))
    material.CreateInput("usdBrdf:scale", Sdf.ValueTypeNames.Float).Set(1.0)
    material.CreateInput("usdBrdf:tangentRotation", Sdf.ValueTypeNames.Float).Set(0.0)
    author_openpbr(stage, material, OpenPbrSurface())
    UsdShade.Shader(stage.GetPrimAtPath("/Look/tint_scale")).GetIdAttr().Set("ND_image_color3")
    with pytest.raises(UsdError, match="ND_image_color3 is not a node the mtlx render context evaluates"):
        read_openpbr(material)


def test_mtlx_text_round_trips_through_materialx():
    import MaterialX as mx

    surface = OpenPbrSurface(base_color=(0.2, 0.1, 0.05), coat_weight=0.3, coat_rotation=0.2, fuzz_weight=0.4)
    doc = mx.createDocument()
    mx.readFromXmlString(doc, mtlx_text("look", surface))
    node = doc.getNode("look_open_pbr_surface")
    assert node.getInputValue("coat_weight") == pytest.approx(0.3)
    assert node.getInput("base_color").getNodeGraphString() == "NG_look"
