"""The Sdr definitions of the mtlx context's MaterialX nodes (usd_brdf.usd.sdr_mtlx)."""

from __future__ import annotations

import pytest

from usd_brdf.models.openpbr import OpenPbrSurface
from usd_brdf.usd import plugin_dir, register
from usd_brdf.usd.mtlx import graph_nodes
from usd_brdf.usd.sdr_mtlx import NODE_IDS, definitions_dir, generated, sdf_type

pytest.importorskip("MaterialX")


def test_the_shipped_definitions_are_what_this_materialx_generates():
    shipped = {p.name: p.read_text() for p in definitions_dir(plugin_dir()).glob("*.usda")}
    assert shipped == generated(), "run tools/gen_mtlx_sdr.py"


def test_every_node_the_graph_authors_has_a_definition():
    coated = OpenPbrSurface(coat_weight=0.5, fuzz_weight=0.3)
    assert {n.nodedef for n in graph_nodes(coated)} <= set(NODE_IDS)


def test_sdr_knows_the_nodes_with_materialx_types_after_register():
    register()
    from pxr import Sdr

    registry = Sdr.Registry()
    node = registry.GetShaderNodeByIdentifier("ND_open_pbr_surface_surfaceshader")
    assert node is not None and node.GetSourceType() == ""      # an interface, never a renderer's mtlx node
    tangent = node.GetShaderInput("geometry_tangent")
    assert str(tangent.GetTypeAsSdfType().GetSdfType()) == "float3"         # usdMtlx's vector3
    assert str(node.GetShaderInput("base_color").GetTypeAsSdfType().GetSdfType()) == "color3f"
    assert len(node.GetShaderInputNames()) > 40 and list(node.GetShaderOutputNames()) == ["out"]
    for node_id in NODE_IDS:
        assert registry.GetShaderNodeByIdentifier(node_id) is not None, node_id


def test_types_follow_usdmtlx():
    assert sdf_type("vector3") == "float3" and sdf_type("color3") == "color3f" and sdf_type("surfaceshader") == "token"
    with pytest.raises(ValueError, match="no USD type"):
        sdf_type("thinfilm")
