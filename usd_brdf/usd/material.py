"""Reading a measured material off a composed stage, the way a renderer does.

The UsdBrdfMeasured shader's inputs are normally connected to the Material's
interface inputs (``inputs:usdBrdf:*``), so their values are found by following the
connections (:func:`.shading.input_value`), falling back to the
schema's fallbacks. Stronger opinions on the interface (a shot overriding ``tint``)
therefore reach the shader.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from . import SHADER_ID, SOURCE_TYPE, UsdError
from .shading import input_value

FALLBACKS = {"scale": 1.0, "tint": (1.0, 1.0, 1.0), "tangentRotation": 0.0}


@dataclass(frozen=True)
class MeasuredInputs:
    """The measured shader's inputs, resolved."""

    material: str               # the Material's prim path
    shader: str                 # the UsdBrdfMeasured shader's prim path
    table_authored: str         # the asset path as authored
    table: Path | None          # the resolved file (None when it does not resolve); may be package-relative
    scale: float                # multiplies the table; dimensionless
    tint: tuple[float, float, float]   # per-channel multiplier, linear in the table's colour space
    tangent_rotation_deg: float  # rotation of the table's tangent about the normal, from UV u, degrees


def measured_shader(material):
    """The UsdBrdfMeasured shader the Material's ``usdBrdf`` surface output reaches, or None."""
    from pxr import UsdShade

    source = material.ComputeSurfaceSource("usdBrdf")[0]     # falls back to universal
    if source and is_measured_shader(UsdShade.Shader(source.GetPrim())):
        return source
    return None


def is_measured_shader(shader) -> bool:
    """Whether a UsdShade.Shader is UsdBrdfMeasured: declared by its source asset (source type
    ``usdBrdf``, sub-identifier ``UsdBrdfMeasured``: what publish authors) or by ``info:id``
    (assets published before the shader carried its definition)."""
    from pxr import UsdShade

    if shader.GetImplementationSource() == UsdShade.Tokens.sourceAsset:
        asset = shader.GetSourceAsset(SOURCE_TYPE)
        return bool(asset and asset.path) and shader.GetSourceAssetSubIdentifier(SOURCE_TYPE) == SHADER_ID
    return shader.GetShaderId() == SHADER_ID


def measured_inputs(material) -> MeasuredInputs | None:
    """The resolved inputs of ``material``'s measured shader (a UsdShade.Material), or None if it has none."""
    shader = measured_shader(material)
    if shader is None:
        return None
    values = {}
    for name in ("table", *FALLBACKS):
        values[name] = _value(shader, name)
    table = values["table"]
    if table is None or not table.path:
        raise UsdError(f"{shader.GetPath()}: inputs:table has no value")
    return MeasuredInputs(
        material=str(material.GetPath()), shader=str(shader.GetPath()), table_authored=table.path,
        table=Path(table.resolvedPath) if table.resolvedPath else None,
        scale=float(values["scale"] if values["scale"] is not None else FALLBACKS["scale"]),
        tint=tuple(float(c) for c in (values["tint"] if values["tint"] is not None else FALLBACKS["tint"])),
        tangent_rotation_deg=float(values["tangentRotation"] if values["tangentRotation"] is not None
                                   else FALLBACKS["tangentRotation"]))


def _value(shader, name: str):
    """The value an input receives: through its connections, else its own, else None."""
    shader_input = shader.GetInput(name)
    return input_value(shader_input, shader_input.Get()) if shader_input else None
