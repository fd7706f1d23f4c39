"""Binding a published material into a shot, non-destructively.

``bind`` writes one new layer, the override: it sublayers the shot (so the override
opens as the shot plus the binding), references the material asset under the shot's
materials scope (``<defaultPrim>/Materials``, or an existing ``Looks``/``Materials``
scope), and binds it to each given prim the way ``UsdShade.MaterialBindingAPI`` does
(the applied schema and a ``material:binding[:purpose]`` relationship with its
``bindMaterialAs`` strength), authored with the Sdf API so nothing is composed
while writing. The shot's own layers are never written: every opinion
is an ``over`` in the new layer, and an ``out`` that is any layer the shot or a material
composes is refused before anything is written. Prims inside a payload are found by opening the shot
with payloads loaded; the bindings are authored whether the payload is loaded or not.
Asset paths in the override are relative to it.

A ``tint`` (RGB) and ``scale`` override reaches every render context from the same layer:
they are authored on the bound Material's interface (``inputs:usdBrdf:tint``,
``inputs:usdBrdf:scale``), which the measured shader and the OpenPBR graph read by
connection, and the universal UsdPreviewSurface's values are recomputed for them
(:func:`usd_brdf.usd.fallback.override_values`) and authored over its shader, since no
importer follows a tint it does not know.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import math

from ..atomic import write_bytes_atomic
from . import UsdError, open_stage, register, set_stage_metrics
from .paths import URL

STRENGTHS = ("weakerThanDescendants", "strongerThanDescendants")
PURPOSES = ("full", "preview")
SCOPE_NAMES = ("Looks", "Materials")


@dataclass(frozen=True)
class Bound:
    """What :func:`bind_file` wrote: the override layer binding ``material`` to ``prims``."""

    out: Path
    material: Path
    prims: tuple[str, ...]
    look: str = ""              # the tint/scale override, as said in the summary ("" for none)

    def summary(self) -> str:
        look = f"; {self.look}, the UsdPreviewSurface fallback recomputed for it" if self.look else ""
        return (f"wrote {self.out}: {self.material.stem} bound to {len(self.prims)} prim(s){look}; open {self.out} "
                "for the shot with the binding")


def bind_file(shot: str | os.PathLike, material: str | os.PathLike, prims: list[str], out: str | os.PathLike,
              strength: str = "weakerThanDescendants", purpose: str | None = None,
              tint: tuple[float, float, float] | None = None, scale: float | None = None) -> Bound:
    """:func:`bind`, as a stage result."""
    look = ", ".join(([f"tint {','.join(f'{c:g}' for c in tint)}"] if tint is not None else [])
                     + ([f"scale {scale:g}"] if scale is not None else []))
    return Bound(bind(shot, material, prims, out, strength, purpose, tint, scale), Path(material), tuple(prims), look)


def bind(shot: str | os.PathLike, material: str | os.PathLike, prims: list[str], out: str | os.PathLike,
         strength: str = "weakerThanDescendants", purpose: str | None = None,
         tint: tuple[float, float, float] | None = None, scale: float | None = None) -> Path:
    """Write the override layer ``out`` binding ``material``'s asset to ``prims`` of ``shot``.

    ``purpose`` None binds for all purposes; "full" or "preview" binds for that one.
    ``tint`` (linear RGB in the table's colour space, each >= 0) and ``scale`` (>= 0), when
    given, override the Material's own in every render context (module docstring).
    """
    return bind_all(shot, [(material, prims)], out, strength, purpose, tint, scale)


def bind_all(shot: str | os.PathLike, bindings: list[tuple[str | os.PathLike, list[str]]], out: str | os.PathLike,
             strength: str = "weakerThanDescendants", purpose: str | None = None,
             tint: tuple[float, float, float] | None = None, scale: float | None = None) -> Path:
    """One override layer ``out`` binding each ``(material, prims)`` pair: the shot is composed
    once; each material asset's root layer is read with Sdf (never composed) and checked to
    be self-contained. ``tint`` and ``scale`` apply to every bound material."""
    register()
    from pxr import Sdf, UsdGeom

    shot, out = Path(shot), Path(out)
    _check_look(tint, scale)
    if strength not in STRENGTHS:
        raise UsdError(f"--strength: expected one of {STRENGTHS}, found {strength!r}")
    if purpose is not None and purpose not in PURPOSES:
        raise UsdError(f"--purpose: expected one of {PURPOSES}, found {purpose!r}")
    _check_shot(shot)
    shot_stage = open_stage(shot, "shot")
    root = shot_stage.GetDefaultPrim()
    if not root:
        raise UsdError(f"{shot}: defaultPrim expected, found none")
    scope = next((root.GetPath().AppendChild(n) for n in SCOPE_NAMES if root.GetChild(n)),
                 root.GetPath().AppendChild("Materials"))

    layer = Sdf.Layer.CreateAnonymous("override.usda")
    set_stage_metrics(layer, UsdGeom.GetStageUpAxis(shot_stage), UsdGeom.GetStageMetersPerUnit(shot_stage))
    layer.subLayerPaths.append(_relative(shot, out))
    layer.defaultPrim = root.GetName()
    # Authored with the Sdf API: every ancestor is an `over`, nothing is composed in memory.
    scope_spec = Sdf.CreatePrimInLayer(layer, scope)
    if not shot_stage.GetPrimAtPath(scope):
        scope_spec.specifier, scope_spec.typeName = Sdf.SpecifierDef, "Scope"
    _model_kinds(layer, shot_stage, root.GetPath(), scope)
    rel_name = "material:binding" + (f":{purpose}" if purpose else "")
    for material, prims in bindings:
        material = Path(material)
        name = _material_name(material)
        for path in prims:
            target = shot_stage.GetPrimAtPath(path) if Sdf.Path.IsValidPathString(path) else None
            if not target:
                raise UsdError(f"{shot}: --prim {path}: no such prim (payloads loaded)")
        mat_path = scope.AppendChild(name)
        if layer.GetPrimAtPath(mat_path):
            raise UsdError(f"{material}: a material named {name} is already bound in this override")
        mat_spec = Sdf.CreatePrimInLayer(layer, mat_path)
        mat_spec.specifier, mat_spec.typeName = Sdf.SpecifierDef, "Material"
        mat_spec.referenceList.Prepend(Sdf.Reference(_relative(material, out)))
        if tint is not None or scale is not None:
            _author_look(layer, mat_spec, material, tint, scale)
        for path in prims:
            _author_binding(Sdf.CreatePrimInLayer(layer, path), rel_name, mat_path, strength)
    _refuse_stack_layers(out, shot_stage, [material for material, _ in bindings])
    write_bytes_atomic(out, layer.ExportToString().encode())
    return out


def _check_look(tint, scale) -> None:
    if tint is not None and (len(tint) != 3 or not all(math.isfinite(c) and c >= 0.0 for c in tint)):
        raise UsdError(f"--tint: expected three finite values >= 0 (R,G,B), found {tuple(tint)}")
    if scale is not None and not (math.isfinite(scale) and scale >= 0.0):
        raise UsdError(f"--scale: expected a finite value >= 0, found {scale}")


def _author_look(layer, mat_spec, material: Path, tint, scale) -> None:
    """The tint and scale on the Material's interface, and the universal UsdPreviewSurface's
    values recomputed for them, as opinions in ``layer`` (the asset itself is composed alone
    to read them). The asset's fallback was fitted at its own tint and scale (1 and 1 from
    publish), so it is multiplied by the ratio of the new tint x scale to the asset's."""
    import numpy as np
    from pxr import Gf, Sdf, Usd, UsdShade

    from .fallback import author_override, override_values

    stage = Usd.Stage.Open(str(material), Usd.Stage.LoadNone)
    asset = UsdShade.Material(stage.GetDefaultPrim())

    def authored(name, fallback):
        value = asset.GetInput(name).Get() if asset.GetInput(name) else None
        return fallback if value is None else value

    old_tint = np.asarray(authored("usdBrdf:tint", (1.0, 1.0, 1.0)), dtype=np.float64)
    old_scale = float(authored("usdBrdf:scale", 1.0))
    new_tint = np.asarray(tint if tint is not None else old_tint, dtype=np.float64)
    new_scale = float(scale if scale is not None else old_scale)
    if tint is not None:
        attr = Sdf.AttributeSpec(mat_spec, "inputs:usdBrdf:tint", Sdf.ValueTypeNames.Color3f)
        attr.default = Gf.Vec3f(*map(float, new_tint))
    if scale is not None:
        Sdf.AttributeSpec(mat_spec, "inputs:usdBrdf:scale", Sdf.ValueTypeNames.Float).default = new_scale
    source = asset.ComputeSurfaceSource("")[0]
    if not source or UsdShade.Shader(source.GetPrim()).GetIdAttr().Get() != "UsdPreviewSurface":
        return                                  # no universal fallback to recompute
    old = old_tint * old_scale
    if np.any(old <= 0.0):
        raise UsdError(f"{material}: its own tint x scale is {tuple(old)}; the fallback cannot be recomputed "
                       f"from a zero")
    shader_path = source.GetPath().MakeRelativePath(asset.GetPath())
    shader_spec = Sdf.CreatePrimInLayer(layer, mat_spec.path.AppendPath(shader_path))
    author_override(shader_spec, override_values(UsdShade.Shader(source.GetPrim()), new_tint * new_scale / old))


def _refuse_stack_layers(out: Path, shot_stage, materials: list) -> None:
    """Raise when ``out`` is a layer the shot or a material composes (its root layer, a
    sublayer, a payload, a reference...): writing it would replace that layer."""
    from pxr import Usd

    layers = [(layer.realPath, "the shot") for layer in shot_stage.GetUsedLayers()]
    for material in materials:
        stage = Usd.Stage.Open(str(material), Usd.Stage.LoadAll)
        layers += [(layer.realPath, f"the material {material}") for layer in stage.GetUsedLayers()]
    if out.is_dir():
        raise UsdError(f"{out}: --out is a folder; expected the override layer's file name")
    for real, whose in layers:
        if real and (os.path.realpath(out) == os.path.realpath(real)
                     or out.exists() and os.path.samefile(out, real)):
            raise UsdError(f"{out}: --out is a layer of {whose} ({real}); bind never writes the shot's or "
                           f"the material's layers; choose a new file")


def _check_shot(shot: Path) -> None:
    """The shot's layers read from their files before it is composed: each a readable regular
    file, no layer naming itself or closing a cycle (:func:`usd_brdf.usd.layers.walk`)."""
    from .layers import walk

    if not shot.exists():
        raise UsdError(f"{shot}: shot layer not found")
    problems = walk(shot).layer_problems
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise UsdError(f"shot: {problems[0].line()}{more}")


def _material_name(material: Path) -> str:
    """The asset's defaultPrim name, after checking, from its files and before anything is
    composed, that it is a self-contained Material asset: a readable, non-empty regular file
    whose defaultPrim is a Material, every layer and file it names inside its folder
    (:func:`usd_brdf.usd.layers.walk`), no cycle of layers."""
    from .layers import walk

    if URL.match(str(material)):
        raise UsdError(f"{material}: --material expected a file path, found a URL")
    if not material.exists():
        raise UsdError(f"{material}: material layer not found")
    result = walk(material, [material.resolve().parent], relative_only=True)
    asset = result.root_layer
    spec = asset.GetPrimAtPath(f"/{asset.defaultPrim}") if asset.defaultPrim else None
    if spec is None or spec.typeName != "Material":
        raise UsdError(f"{material}: defaultPrim expected a Material, found "
                       f"{spec.typeName or 'an untyped prim' if spec else 'none'}")
    result.require_clean()      # the asset must stand alone: nothing it uses lies outside its folder
    return spec.name


def _author_binding(spec, rel_name: str, mat_path, strength: str) -> None:
    """What UsdShade.MaterialBindingAPI.Bind authors, on an Sdf prim spec."""
    from pxr import Sdf

    schemas = spec.GetInfo("apiSchemas")
    items = list(schemas.prependedItems)
    if "MaterialBindingAPI" not in items:
        schemas.prependedItems = items + ["MaterialBindingAPI"]
        spec.SetInfo("apiSchemas", schemas)
    rel = Sdf.RelationshipSpec(spec, rel_name, custom=False)
    rel.targetPathList.explicitItems = [mat_path]
    rel.SetInfo("bindMaterialAs", strength)


def _model_kinds(layer, shot_stage, root_path, scope) -> None:
    """Keep the model hierarchy intact down to the bound materials (components): a shot root
    without a kind becomes an ``assembly`` and a materials scope without one a ``group``, in
    the override layer (a kind the shot authors is left alone)."""
    from pxr import Kind, Usd

    for path, kind in ((root_path, Kind.Tokens.assembly), (scope, Kind.Tokens.group)):
        prim = shot_stage.GetPrimAtPath(path)
        if not (prim and Usd.ModelAPI(prim).GetKind()):
            layer.GetPrimAtPath(path).kind = kind


def _relative(target: Path, layer: Path) -> str:
    rel = os.path.relpath(target.resolve(), layer.resolve().parent)
    return rel if rel.startswith(".") else f"./{rel}"
