"""The UsdPreviewSurface fallback in USD: authoring its inputs, reading them back, and the
override ``bind`` writes for a tint and scale.

The inputs are :func:`usd_brdf.models.preview.encoding`'s: the metallic workflow with
metallic 0 and ``ior`` carrying a white specular level, which Blender's importer and the
spec read alike (docs/usd-assets.md, "The UsdPreviewSurface fallback"). ``specularColor``
is never authored for it: an importer that ignores the workflow puts it somewhere else.
Colours are linear Rec.709, as UsdPreviewSurface's are.
"""

from __future__ import annotations

import numpy as np

from ..models.preview import PreviewSurface, encoding, from_inputs, tinted
from . import UsdError

#: Input name -> Sdf value type name of every input the encoding can author.
INPUT_TYPES = {"diffuseColor": "Color3f", "roughness": "Float", "useSpecularWorkflow": "Int",
               "specularColor": "Color3f", "metallic": "Float", "ior": "Float"}


def _value(name: str, value):
    from pxr import Gf

    return Gf.Vec3f(*value) if INPUT_TYPES[name] == "Color3f" else value


def author_preview(shader, surface: PreviewSurface) -> None:
    """Author ``surface``'s encoding on a ``UsdShade.Shader`` (a UsdPreviewSurface)."""
    from pxr import Sdf

    for name, value in encoding(surface).items():
        shader.CreateInput(name, getattr(Sdf.ValueTypeNames, INPUT_TYPES[name])).Set(_value(name, value))


def read_preview(shader) -> PreviewSurface:
    """The surface a ``UsdShade.Shader``'s UsdPreviewSurface inputs mean (unauthored inputs
    take the spec's defaults); an input driven by a connection is refused (bind cannot
    recompute a texture)."""
    values = {}
    for name in INPUT_TYPES:
        shader_input = shader.GetInput(name)
        if not shader_input:
            continue
        if shader_input.HasConnectedSource():
            raise UsdError(f"{shader.GetPath()}: inputs:{name} is connected; the fallback cannot be recomputed "
                           f"for a tint or scale")
        value = shader_input.Get()
        if value is not None:
            values[name] = tuple(float(c) for c in value) if INPUT_TYPES[name] == "Color3f" else value
    return from_inputs(values.get("diffuseColor", (0.18, 0.18, 0.18)), float(values.get("roughness", 0.5)),
                       int(values.get("useSpecularWorkflow", 0)), values.get("specularColor", (0.0, 0.0, 0.0)),
                       float(values.get("metallic", 0.0)), float(values.get("ior", 1.5)))


def override_values(shader, factor) -> dict[str, object]:
    """The inputs (name -> value) to author over ``shader`` for a measured BSDF multiplied by
    ``factor`` (RGB, tint x scale; :func:`usd_brdf.models.preview.tinted`), in the shader's
    own workflow: the diffuse colour, and ``ior`` (metallic 0) or ``specularColor``. With
    metallic above 0 (not what publish writes) the diffuse colour is the metal's F0 as well,
    and is scaled alone."""
    surface = read_preview(shader)
    workflow, metallic = shader.GetInput("useSpecularWorkflow"), shader.GetInput("metallic")
    specular_workflow = bool(workflow and int(workflow.Get() or 0))
    if not specular_workflow and metallic and float(metallic.Get() or 0.0) > 0.0:
        diffuse = shader.GetInput("diffuseColor").Get() if shader.GetInput("diffuseColor") else None
        diffuse = np.asarray(diffuse if diffuse is not None else (0.18, 0.18, 0.18), dtype=np.float64)
        return {"diffuseColor": tuple(float(c) for c in diffuse * np.asarray(factor, dtype=np.float64))}
    inputs = encoding(tinted(surface, factor))
    if specular_workflow and inputs["useSpecularWorkflow"] == 0:     # a white F0 authored as specularColor
        inputs = {**inputs, "specularColor": tuple(float(c) for c in tinted(surface, factor).specular_color)}
    keep = ("diffuseColor", "specularColor") if specular_workflow else ("diffuseColor", "ior")
    return {name: inputs[name] for name in keep}


def author_override(prim_spec, values: dict[str, object]) -> None:
    """Author ``values`` (from :func:`override_values`) as input attributes on an Sdf prim spec."""
    from pxr import Sdf

    for name, value in values.items():
        attr = Sdf.AttributeSpec(prim_spec, f"inputs:{name}", getattr(Sdf.ValueTypeNames, INPUT_TYPES[name]))
        attr.default = _value(name, value)
