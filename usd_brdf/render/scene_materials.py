"""Bound USD Materials as tracer materials, colours converted into the working space.

A Material is read by render-context priority: the ``usdBrdf`` measured shader (its
table, scale, tint and tangent rotation; :mod:`usd_brdf.usd.material`), else the
universal UsdPreviewSurface (metallic workflow converted; a UsdUVTexture may drive
``diffuseColor``), else a grey 0.18 diffuse. With ``measured=False`` (the universal
render context) the measured shader is skipped; with ``mtlx=True`` (the mtlx render
context, what a MaterialX renderer sees) the Material's ``outputs:mtlx:surface``
``open_pbr_surface`` graph is rendered (:func:`usd_brdf.usd.mtlx.read_openpbr`,
:func:`.openpbr_bsdf.openpbr_bsdf`), else the universal surface. ``overrides`` maps a Material's path
to an analytic model from :mod:`usd_brdf.models`. BSDFs are in 1/sr without the cosine;
USD colours are linear Rec.709.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, replace

import numpy as np

from ..color.names import LINEAR_REC709
from ..errors import SceneError, TableError
from ..models.preview import PreviewSurface, from_inputs
from ..table.formats import read_table
from ..usd.material import measured_inputs
from ..usd.mtlx import read_openpbr
from ..usd.shading import input_value
from .bsdf import Bsdf, model_bsdf, preview_bsdf, textured_preview_bsdf
from .measured import table_bsdf
from .openpbr_bsdf import openpbr_bsdf
from .texture import WRAPS, Texture, read_texture

GREY = 0.18


@dataclass(frozen=True)
class Material:
    """What a surface does with light: a BSDF and the rotation of its tangent about the normal."""

    bsdf: Bsdf
    tangent_rotation: float = 0.0       # radians, counter-clockwise about the normal from the mesh tangent
    name: str = "material"
    kind: str = "preview"               # measured | openpbr | preview | model | default
    emission: tuple[float, float, float] = (0.0, 0.0, 0.0)   # emitted radiance, W/(m^2 sr) (emissiveColor)
    texture: object = None              # a :class:`.texture.Texture` giving diffuseColor per hit, or None
    path: str = ""                      # the bound USD Material's prim path ("" for no binding)

    def bsdf_at(self, st: np.ndarray) -> Bsdf:
        """The BSDF for hits at texture coordinates ``st`` (N, 2)."""
        return self.bsdf if self.texture is None else self.bsdf.bind(self.texture.lookup(st))


class ColorConverter:
    """Conversions from an input's colour space into the working space (3x3 matrices, row vectors)."""

    def __init__(self, working: str, ocio: str | None):
        self.working, self.ocio = working, ocio

    def matrix(self, space: str) -> np.ndarray | None:
        """The matrix from ``space`` to the working space, or None when they are the same."""
        from ..color.ocio import matrix

        return None if space == self.working else matrix(space, self.working, self.ocio)

    def rgb(self, values: np.ndarray, space: str) -> np.ndarray:
        """``values`` (..., 3) in ``space`` converted, negatives (outside the gamut) clipped to 0."""
        m = self.matrix(space)
        return values if m is None else np.maximum(values @ m.T, 0.0)

    def bsdf(self, bsdf: Bsdf, space: str) -> Bsdf:
        """``bsdf`` (values in ``space``) with its values converted, negatives clipped to 0."""
        m = self.matrix(space)
        if m is None:
            return bsdf
        inner = bsdf.f
        spec = None if bsdf.kernel is None or bsdf.kernel.matrix is not None else replace(bsdf.kernel, matrix=m)
        return Bsdf(lambda wi, wo: np.maximum(inner(wi, wo) @ m.T, 0.0), bsdf.lobes, bsdf.name, kernel=spec)

    def preview(self, surface: PreviewSurface) -> PreviewSurface:
        """A preview surface whose colours are in the working space (USD colours: linear Rec.709)."""
        return PreviewSurface(self.rgb(surface.diffuse_color, LINEAR_REC709),
                              np.clip(self.rgb(surface.specular_color, LINEAR_REC709), 0.0, 1.0), surface.roughness,
                              specular_90=np.clip(self.rgb(surface.specular_90, LINEAR_REC709), 0.0, 1.0))


class MaterialLoader:
    """One :class:`Material` per bound USD Material (tables read once per file)."""

    def __init__(self, overrides: dict, source: str, colors: ColorConverter, measured: bool = True,
                 mtlx: bool = False):
        self.overrides = {str(k): v for k, v in overrides.items()}
        self.measured = measured          # False: the universal render context (UsdPreviewSurface only)
        self.mtlx = mtlx                  # True: the mtlx render context (OpenPBR graph, else universal)
        self.source = source
        self.colors = colors
        self.materials: list[Material] = []
        self._index: dict[str, int] = {}
        self._tables: dict[str, object] = {}

    def material_for(self, prim) -> int:
        """The index in :attr:`materials` of the Material bound to ``prim`` (full purpose)."""
        from pxr import UsdShade

        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.full)
        key = str(material.GetPath()) if material else ""
        if key not in self._index:
            self._index[key] = len(self.materials)
            self.materials.append(replace(self._build(material, key), path=key))
        return self._index[key]

    def _build(self, material, key: str) -> Material:
        if key in self.overrides:
            model = self.overrides[key]
            bsdf = self.colors.bsdf(model_bsdf(model), model.color_space)
            return Material(bsdf, 0.0, f"{key} (model {getattr(model, 'name', 'model')})", "model")
        if not material:
            return Material(preview_bsdf(self.colors.preview(_grey())), 0.0, "default grey", "default")
        graph = read_openpbr(material) if self.mtlx else None
        if graph is not None:
            bsdf = self.colors.bsdf(openpbr_bsdf(graph.surface), LINEAR_REC709)
            return Material(bsdf, 0.0, key, "openpbr")
        inputs = measured_inputs(material) if self.measured else None
        if inputs is not None:
            return self._measured(inputs, key)
        preview = preview_surface(material)
        if preview is not None:
            return self._preview(*preview, key)
        return Material(preview_bsdf(self.colors.preview(_grey())), 0.0, f"{key} (no supported surface: grey)",
                        "default")

    def _preview(self, surface: PreviewSurface, emission, texture: Texture | None, key: str) -> Material:
        emission = tuple(float(c) for c in self.colors.rgb(np.asarray(emission), LINEAR_REC709))
        surface = self.colors.preview(surface)
        if texture is None:
            return Material(preview_bsdf(surface), 0.0, key, "preview", emission)
        m = self.colors.matrix(LINEAR_REC709)
        if m is not None:
            texture = replace(texture, texels=np.maximum(texture.texels @ m.T.astype(np.float32), 0.0))
        return Material(textured_preview_bsdf(surface, texture.mean()), 0.0, key, "preview", emission, texture)

    def _measured(self, inputs, key: str) -> Material:
        if inputs.table is None:
            raise SceneError(f"{inputs.material}: table @{inputs.table_authored}@ does not resolve")
        resolved = str(inputs.table)
        if resolved not in self._tables:
            self._tables[resolved] = read_resolved_table(resolved)
        table = self._tables[resolved]
        factor = inputs.scale * np.asarray(inputs.tint, dtype=np.float64)
        bsdf = self.colors.bsdf(table_bsdf(table, factor), table.color_space)
        return Material(bsdf, np.radians(inputs.tangent_rotation_deg), key, "measured")


def _grey() -> PreviewSurface:
    return PreviewSurface(diffuse_color=GREY, specular_color=0.0, roughness=1.0)


def read_resolved_table(resolved: str):
    """The table at a resolved asset path. A table inside a usdz (a package-relative path)
    is copied into a temporary folder, read into memory, and the folder removed: nothing
    is left behind. Errors name the package-relative path."""
    from pxr import Ar

    if not Ar.IsPackageRelativePath(resolved):
        return read_table(resolved)
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        raise SceneError(f"{resolved}: cannot be opened")
    inner = Ar.SplitPackageRelativePathInner(resolved)[1]
    with tempfile.TemporaryDirectory(prefix="usd_brdf_table_") as folder:
        out = os.path.join(folder, os.path.basename(inner))
        with open(out, "wb") as fh:
            fh.write(bytes(asset.GetBuffer()))
        try:
            return read_table(out)
        except TableError as exc:
            raise type(exc)(str(exc).replace(out, resolved)) from None


def preview_surface(material) -> tuple[PreviewSurface, tuple[float, float, float], Texture | None] | None:
    """The Material's universal UsdPreviewSurface as a :class:`PreviewSurface` (``d, F0, F90``
    by workflow as the spec's glslfx computes them, :func:`usd_brdf.models.preview.from_inputs`;
    colours linear Rec.709), its emissiveColor (W/(m^2 sr)) and the
    UsdUVTexture driving diffuseColor (or None); None when the universal surface is not a
    UsdPreviewSurface."""
    from pxr import UsdShade

    source = material.ComputeSurfaceSource("")[0]
    if not source or UsdShade.Shader(source.GetPrim()).GetIdAttr().Get() != "UsdPreviewSurface":
        return None
    shader = UsdShade.Shader(source.GetPrim())

    def value(name, fallback):
        return input_value(shader.GetInput(name), fallback)

    metallic_workflow = not int(value("useSpecularWorkflow", 0))
    surface = from_inputs(value("diffuseColor", (0.18, 0.18, 0.18)), float(value("roughness", 0.5)),
                          0 if metallic_workflow else 1, value("specularColor", (0.0, 0.0, 0.0)),
                          float(value("metallic", 0.0)), float(value("ior", 1.5)))
    emission = tuple(float(c) for c in value("emissiveColor", (0.0, 0.0, 0.0)))
    texture = uv_texture(shader.GetInput("diffuseColor"))
    if texture is not None and metallic_workflow:
        keep = 1.0 - float(value("metallic", 0.0))
        texture = replace(texture, scale=tuple(np.asarray(texture.scale) * keep),
                          bias=tuple(np.asarray(texture.bias) * keep))
    return surface, emission, texture


def uv_texture(shader_input) -> Texture | None:
    """The UsdUVTexture driving ``shader_input`` (its rgb output), read (linear, Rec.709 as
    authored) and ready, or None."""
    from pxr import UsdShade

    if not shader_input or not shader_input.HasConnectedSource():
        return None
    tex = UsdShade.Shader(shader_input.GetConnectedSources()[0][0].source.GetPrim())
    if tex.GetIdAttr().Get() != "UsdUVTexture":
        return None

    def get(name, fallback):
        return input_value(tex.GetInput(name), fallback)

    asset = get("file", None)
    if asset is None or not asset.path:
        return None
    if not asset.resolvedPath:
        raise SceneError(f"{tex.GetPath()}: inputs:file @{asset.path}@ does not resolve")
    texels = read_texture(asset.resolvedPath, str(get("sourceColorSpace", "auto")))
    wrap = [str(get(k, "useMetadata")) for k in ("wrapS", "wrapT")]
    wrap = [w if w in WRAPS else "repeat" for w in wrap]
    scale, bias = get("scale", (1.0, 1.0, 1.0, 1.0)), get("bias", (0.0, 0.0, 0.0, 0.0))
    return Texture(texels, wrap[0], wrap[1], tuple(float(c) for c in scale)[:3], tuple(float(c) for c in bias)[:3],
                   _st_varname(tex), str(tex.GetPath()))


def _st_varname(tex) -> str:
    """The primvar the texture's ``st`` reads (its UsdPrimvarReader's varname), default ``st``."""
    from pxr import UsdShade

    st = tex.GetInput("st")
    if not (st and st.HasConnectedSource()):
        return "st"
    reader = UsdShade.Shader(st.GetConnectedSources()[0][0].source.GetPrim())
    name = reader.GetInput("varname").Get() if reader.GetInput("varname") else None
    return str(name) if name else "st"
