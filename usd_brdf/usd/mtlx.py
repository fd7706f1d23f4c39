"""The OpenPBR fit as MaterialX: a ``.mtlx`` document and a UsdShade node graph (``mtlx`` context).

Both carry the same graph (MaterialX 1.39 standard nodes, ``ND_`` node definitions):

* ``open_pbr_surface`` (``ND_open_pbr_surface_surfaceshader``) with the fitted inputs
  (:func:`usd_brdf.models.openpbr_fit.fit_openpbr`), into a ``surfacematerial``;
* ``base_color``, ``specular_color`` and ``fuzz_color`` are each the fitted colour times
  ``tint * scale`` (``ND_multiply_color3`` after ``ND_multiply_color3FA``): in USD the
  tint and scale are the Material's interface inputs ``inputs:usdBrdf:tint`` and
  ``inputs:usdBrdf:scale`` (the measured shader's), so an override of either reaches the
  OpenPBR graph too; in the ``.mtlx`` they are the node graph's interface inputs;
* ``geometry_tangent`` (and ``geometry_coat_tangent`` with a coat) is the world tangent
  rotated about the world normal (``ND_rotate3d_vector3``) by the fitted rotation plus
  the Material's ``inputs:usdBrdf:tangentRotation``. MaterialX's ``rotate3d`` turns
  clockwise for a positive ``amount`` (its GLSL: ``v cos + (v x axis) sin + ...``), so
  ``amount = -(fitted + tangentRotation)`` degrees turns the tangent counter-clockwise.

Colours are authored as fitted, in the table's linear colour space, as the
UsdPreviewSurface fallback's are (USD colours read as linear Rec.709).
:func:`read_openpbr` evaluates the authored UsdShade graph back (following connections
through the multiply/add/subtract nodes to the Material interface and to constants),
which is what the tracer's ``mtlx`` render context renders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..models.openpbr import OpenPbrSurface
from . import UsdError

SURFACE_ID = "ND_open_pbr_surface_surfaceshader"
TINTED = ("base_color", "specular_color", "fuzz_color")
USD_TYPES = {"float": "Float", "color3": "Color3f", "vector3": "Float3", "boolean": "Bool", "string": "String",
             "surfaceshader": "Token"}


@dataclass(frozen=True)
class Node:
    """One node of the graph: a MaterialX category, its nodedef, output type and inputs.

    An input is a constant (float, tuple or str), ``("node", name)`` (another node's
    output) or ``("interface", name)`` (tint, scale or tangentRotation).
    """

    name: str
    category: str
    nodedef: str
    type: str
    inputs: dict


def graph_nodes(surface: OpenPbrSurface) -> list[Node]:
    """The graph for ``surface``, in dependency order, the ``open_pbr_surface`` node last."""
    nodes = [Node("tint_scale", "multiply", "ND_multiply_color3FA", "color3",
                  {"in1": ("interface", "tint"), "in2": ("interface", "scale")})]
    values = surface.inputs()
    shader_inputs: dict = {}
    for key, value in values.items():
        if not surface.coat_weight and key.startswith("coat_"):
            continue
        if not surface.fuzz_weight and key.startswith("fuzz_"):
            continue
        shader_inputs[key] = value
    for key in TINTED:
        if key in shader_inputs:
            nodes.append(Node(f"{key}_tinted", "multiply", "ND_multiply_color3", "color3",
                              {"in1": shader_inputs[key], "in2": ("node", "tint_scale")}))
            shader_inputs[key] = ("node", f"{key}_tinted")
    tangents = [("geometry_tangent", "specular", surface.specular_rotation)]
    if surface.coat_weight:
        tangents.append(("geometry_coat_tangent", "coat", surface.coat_rotation))
    nodes += [Node("world_tangent", "tangent", "ND_tangent_vector3", "vector3", {"space": "world"}),
              Node("world_normal", "normal", "ND_normal_vector3", "vector3", {"space": "world"})]
    for key, lobe, rotation in tangents:
        nodes.append(Node(f"{lobe}_tangent_angle", "subtract", "ND_subtract_float", "float",
                          {"in1": -float(np.degrees(rotation)), "in2": ("interface", "tangentRotation")}))
        nodes.append(Node(f"{lobe}_tangent", "rotate3d", "ND_rotate3d_vector3", "vector3",
                          {"in": ("node", "world_tangent"), "amount": ("node", f"{lobe}_tangent_angle"),
                           "axis": ("node", "world_normal")}))
        shader_inputs[key] = ("node", f"{lobe}_tangent")
    nodes.append(Node("open_pbr_surface", "open_pbr_surface", SURFACE_ID, "surfaceshader", shader_inputs))
    return nodes


def _input_type(node: Node, name: str, value) -> str:
    """The MaterialX type of an input (from the node's definition)."""
    import MaterialX as mx

    nodedef = _stdlib().getNodeDef(node.nodedef)
    inp = nodedef.getActiveInput(name) if nodedef else None
    if inp is None:
        raise UsdError(f"{node.nodedef}: no input {name!r}")
    return inp.getType() if isinstance(inp, mx.Input) else str(value)


_LIBRARY = None


def _stdlib():
    """MaterialX's standard data libraries (loaded once)."""
    global _LIBRARY
    if _LIBRARY is None:
        import MaterialX as mx

        lib = mx.createDocument()
        mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
        _LIBRARY = lib
    return _LIBRARY


def mtlx_document(name: str, surface: OpenPbrSurface):
    """The MaterialX document (``MaterialX.Document``, libraries not imported) for ``surface``."""
    import MaterialX as mx

    doc = mx.createDocument()
    doc.setColorSpace("lin_rec709")
    graph = doc.addNodeGraph(f"NG_{name}")
    interface = {"tint": graph.addInput("tint", "color3"), "scale": graph.addInput("scale", "float"),
                 "tangentRotation": graph.addInput("tangentRotation", "float")}
    interface["tint"].setValueString("1, 1, 1")
    interface["scale"].setValueString("1")
    interface["tangentRotation"].setValueString("0")
    interface["tangentRotation"].setDocString("degrees, counter-clockwise about the normal (usdBrdf:tangentRotation)")
    nodes = graph_nodes(surface)
    made = {}
    for node in nodes[:-1]:
        made[node.name] = _add_node(graph, node, made)
    shader_node = nodes[-1]
    shader = doc.addNode("open_pbr_surface", f"{name}_open_pbr_surface", "surfaceshader")
    for key, value in shader_node.inputs.items():
        mtype = _input_type(shader_node, key, value)
        inp = shader.addInput(key, mtype)
        if isinstance(value, tuple) and value and value[0] == "node":
            out = graph.addOutput(f"{key}_out", mtype)
            out.setNodeName(value[1])
            inp.setNodeGraphString(graph.getName())
            inp.setOutputString(out.getName())
        else:
            inp.setValueString(_value_string(value))
    material = doc.addMaterialNode(name, shader)
    material.setDocString("usd_brdf OpenPBR Surface fit of a measured BRDF table")
    return doc


def _add_node(graph, node: Node, made: dict):
    out = graph.addNode(node.category, node.name, node.type)
    out.setNodeDefString(node.nodedef)
    for key, value in node.inputs.items():
        inp = out.addInput(key, _input_type(node, key, value))
        if isinstance(value, tuple) and value and value[0] == "node":
            inp.setNodeName(value[1])
        elif isinstance(value, tuple) and value and value[0] == "interface":
            inp.setInterfaceName(value[1])
        else:
            inp.setValueString(_value_string(value))
    return out


def _value_string(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, tuple):
        return ", ".join(f"{float(v):.6g}" for v in value)
    return f"{float(value):.6g}"


def mtlx_text(name: str, surface: OpenPbrSurface) -> str:
    """The ``.mtlx`` file's text; raises :class:`UsdError` when MaterialX finds it invalid."""
    import MaterialX as mx

    doc = mtlx_document(name, surface)
    check = mx.createDocument()
    check.importLibrary(_stdlib())
    check.copyContentFrom(doc)
    ok, message = check.validate()
    if not ok:
        raise UsdError(f"{name}.mtlx: MaterialX validation failed: {message.strip()}")
    return mx.writeToXmlString(doc)


def author_openpbr(stage, material, surface: OpenPbrSurface) -> None:
    """Author the graph's Shaders as children of ``material`` (a UsdShade.Material whose
    ``inputs:usdBrdf:tint``, ``inputs:usdBrdf:scale`` and ``inputs:usdBrdf:tangentRotation``
    exist; children, so their connections to its interface respect UsdShade's
    encapsulation) and connect its ``outputs:mtlx:surface``."""
    from pxr import Sdf, UsdShade

    root = material.GetPath()
    interface = {key: material.GetInput(f"usdBrdf:{key}") for key in ("tint", "scale", "tangentRotation")}
    shaders = {}
    for node in graph_nodes(surface):
        shader = UsdShade.Shader.Define(stage, root.AppendChild(node.name))
        shader.CreateIdAttr(node.nodedef)
        for key, value in node.inputs.items():
            vtype = getattr(Sdf.ValueTypeNames, USD_TYPES[_input_type(node, key, value)])
            inp = shader.CreateInput(key, vtype)
            if isinstance(value, tuple) and value and value[0] == "node":
                inp.ConnectToSource(shaders[value[1]].ConnectableAPI(), "out")
            elif isinstance(value, tuple) and value and value[0] == "interface":
                inp.ConnectToSource(interface[value[1]])
            else:
                inp.Set(_usd_value(value, vtype))
        shader.CreateOutput("out", getattr(Sdf.ValueTypeNames, USD_TYPES[node.type]))
        shaders[node.name] = shader
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shaders["open_pbr_surface"].ConnectableAPI(), "out")


def _usd_value(value, vtype):
    from pxr import Gf, Sdf

    if vtype == Sdf.ValueTypeNames.Color3f:
        return Gf.Vec3f(*map(float, value))
    if vtype == Sdf.ValueTypeNames.String:
        return str(value)
    return float(value)


@dataclass(frozen=True)
class OpenPbrGraph:
    """What :func:`read_openpbr` found: the surface (rotations included) and where from."""

    surface: OpenPbrSurface
    shader_path: str


def read_openpbr(material) -> OpenPbrGraph | None:
    """The Material's ``mtlx`` surface as an :class:`OpenPbrSurface`, its inputs evaluated
    through the graph (composed values: a stronger opinion on the Material's tint wins);
    None when the mtlx surface is not an ``open_pbr_surface``. Unset inputs take the
    nodedef's defaults; the tangent rotations are read from the ``rotate3d`` nodes."""
    from pxr import UsdShade

    source = material.ComputeSurfaceSource("mtlx")[0]
    if not source:
        return None
    shader = UsdShade.Shader(source.GetPrim())
    if shader.GetIdAttr().Get() != SURFACE_ID:
        return None
    values = {}
    names = set(OpenPbrSurface().inputs())
    for inp in shader.GetInputs():
        key = inp.GetBaseName()
        if key in names:
            values[key] = _evaluate(inp)
    for key, lobe in (("geometry_tangent", "specular_rotation"), ("geometry_coat_tangent", "coat_rotation")):
        inp = shader.GetInput(key)
        if inp:
            values[lobe] = _tangent_rotation(inp)
    return OpenPbrGraph(OpenPbrSurface(**values), str(shader.GetPath()))


def _source(inp):
    """The (prim, output name) an input connects to, or None."""
    sources = inp.GetConnectedSources()[0]
    if not sources:
        return None
    return sources[0].source, sources[0].sourceName


def _evaluate(inp, depth: int = 0):
    """An input's value: its constant, the Material interface input's composed value, or
    the connected node evaluated (multiply, add, subtract, constant)."""
    from pxr import UsdShade

    if depth > 32:
        raise UsdError(f"{inp.GetAttr().GetPath()}: the graph is too deep (a cycle?)")
    found = _source(inp)
    if found is None:
        value = inp.Get()
        return _plain(value)
    api, name = found
    prim = api.GetPrim()
    if not prim.IsA(UsdShade.Shader):       # the Material's (or a NodeGraph's) interface input
        return _evaluate(UsdShade.ConnectableAPI(prim).GetInput(name), depth + 1)
    node = UsdShade.Shader(prim)
    node_id = str(node.GetIdAttr().Get())
    args = {i.GetBaseName(): _evaluate(i, depth + 1) for i in node.GetInputs()}
    category = node_id.split("_")[1] if node_id.startswith("ND_") else ""
    if category == "multiply":
        return np.asarray(args.get("in1", 0.0)) * np.asarray(args.get("in2", 1.0))
    if category == "add":
        return np.asarray(args.get("in1", 0.0)) + np.asarray(args.get("in2", 0.0))
    if category == "subtract":
        return np.asarray(args.get("in1", 0.0)) - np.asarray(args.get("in2", 0.0))
    if category == "constant":
        return np.asarray(args.get("value", 0.0))
    raise UsdError(f"{prim.GetPath()}: {node_id} is not a node the mtlx render context evaluates "
                   f"(multiply, add, subtract, constant)")


def _plain(value):
    if value is None:
        return None
    try:
        return np.asarray([float(v) for v in value])
    except TypeError:
        return float(value)


def _tangent_rotation(inp) -> float:
    """Radians counter-clockwise about the normal: minus a ``rotate3d`` node's amount."""
    from pxr import UsdShade

    found = _source(inp)
    if found is None:
        return 0.0
    node = UsdShade.Shader(found[0].GetPrim())
    if str(node.GetIdAttr().Get()) == "ND_tangent_vector3":
        return 0.0
    if str(node.GetIdAttr().Get()) != "ND_rotate3d_vector3":
        raise UsdError(f"{node.GetPath()}: the tangent must be a tangent node or rotate3d of one")
    return -float(np.radians(float(_evaluate(node.GetInput("amount")))))


def shader_code(doc_path: str, target: str) -> str:
    """Generate ``target`` (``osl``, ``glsl`` or ``mdl``) source for the document's material
    with MaterialX's shader generators; raises :class:`UsdError` on failure."""
    import MaterialX as mx
    import MaterialX.PyMaterialXGenShader as mx_gen

    doc = mx.createDocument()
    mx.readFromXmlFile(doc, doc_path)
    doc.importLibrary(_stdlib())
    if target == "osl":
        import MaterialX.PyMaterialXGenOsl as gen_module
        generator = gen_module.OslShaderGenerator.create()
    elif target == "glsl":
        import MaterialX.PyMaterialXGenGlsl as gen_module
        generator = gen_module.GlslShaderGenerator.create()
    elif target == "mdl":
        import MaterialX.PyMaterialXGenMdl as gen_module
        generator = gen_module.MdlShaderGenerator.create()
    else:
        raise UsdError(f"shader target {target!r}: expected osl, glsl or mdl")
    context = mx_gen.GenContext(generator)
    context.registerSourceCodeSearchPath(mx.getDefaultDataSearchPath())
    elements = mx_gen.findRenderableElements(doc)
    if not elements:
        raise UsdError(f"{doc_path}: no renderable element")
    shader = generator.generate(elements[0].getName(), elements[0], context)
    return shader.getSourceCode(mx_gen.PIXEL_STAGE)
