"""Loading a USD stage into what the tracer needs: triangles, shading data, materials,
lights and a camera, all in world space.

* ``UsdGeom.Mesh`` (instance proxies included, so instances are flattened): polygons
  fan-triangulated, ``orientation`` honoured, world transforms applied (normals by the
  inverse transpose). Normals: ``primvars:normals`` or ``normals`` at any
  interpolation; otherwise smooth (area-weighted) for subdivision surfaces and flat
  for ``subdivisionScheme = "none"``. ``primvars:st`` gives UVs. The tangent is
  ``primvars:tangents`` where authored, else dP/du from the UVs, else any
  perpendicular. Invisible prims and guide/proxy purposes are skipped.
* ``UsdGeom.Camera``: the one named, else the first found.
* ``UsdLux`` DomeLight (lat-long texture read with OIIO), DistantLight, SphereLight,
  RectLight; intensity, exposure, color and normalize as :mod:`.lights` describes.
* Materials by render-context priority: the ``usdBrdf`` measured shader (its table,
  scale, tint and tangent rotation), else the universal UsdPreviewSurface, else a
  grey 0.18 diffuse. ``render_context="universal"`` skips the measured shader and
  renders what a renderer without usd_brdf sees: every Material by its
  UsdPreviewSurface fallback. ``overrides`` maps a Material's path to an analytic model
  from :mod:`usd_brdf.models` (reference renders).

Other prim types that would contribute to an image (curves, points, point
instancers, other lights) are skipped with one warning per type.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field, replace

import numpy as np

from ..color.names import LINEAR_REC709
from ..errors import UsdBrdfError
from .bsdf import Bsdf, model_bsdf, preview_bsdf, textured_preview_bsdf
from .camera import Camera
from .environment import Environment
from .lights import DistantLight, DomeLight, RectLight, SphereLight

log = logging.getLogger(__name__)

GREY = 0.18
RENDER_CONTEXTS = ("usdBrdf", "universal")   # measured shader first, or UsdPreviewSurface only
SKIPPED_TYPES = ("BasisCurves", "NurbsCurves", "Points", "PointInstancer", "NurbsPatch", "CylinderLight",
                 "DiskLight", "GeometryLight", "PortalLight", "Sphere", "Cube", "Cylinder", "Cone", "Capsule", "Plane")


class SceneError(UsdBrdfError):
    """A USD stage cannot be rendered as it is."""


@dataclass(frozen=True)
class Material:
    """What a surface does with light: a BSDF and the rotation of its tangent about the normal."""

    bsdf: Bsdf
    tangent_rotation: float = 0.0       # radians, counter-clockwise about the normal from the mesh tangent
    name: str = "material"
    kind: str = "preview"               # measured | preview | model | default
    emission: tuple[float, float, float] = (0.0, 0.0, 0.0)   # emitted radiance, W/(m^2 sr) (emissiveColor)
    texture: object = None              # a :class:`.texture.Texture` giving diffuseColor per hit, or None
    path: str = ""                      # the bound USD Material's prim path ("" for no binding)

    def bsdf_at(self, st: np.ndarray) -> Bsdf:
        """The BSDF for hits at texture coordinates ``st`` (N, 2)."""
        return self.bsdf if self.texture is None else self.bsdf.bind(self.texture.lookup(st))


@dataclass
class Scene:
    """Triangle soup in world space with per-corner shading data."""

    positions: np.ndarray               # (T, 3, 3) float64 corners
    normals: np.ndarray                 # (T, 3, 3) per-corner shading normals (unit)
    uvs: np.ndarray                     # (T, 3, 2) (zeros where the mesh has none)
    tangents: np.ndarray                # (T, 3) per-triangle tangent (unit, not yet orthogonalised)
    material_ids: np.ndarray            # (T,) int32 into ``materials``
    materials: list[Material]
    lights: list
    camera: Camera | None
    source: str = ""
    warnings: list[str] = field(default_factory=list)
    working_space: str = ""             # the OCIO colour space of every radiance and colour here

    @property
    def n_triangles(self) -> int:
        return int(self.positions.shape[0])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        if self.n_triangles == 0:
            return np.zeros(3), np.zeros(3)
        flat = self.positions.reshape(-1, 3)
        return flat.min(axis=0), flat.max(axis=0)

    def geometric_normals(self) -> np.ndarray:
        e1 = self.positions[:, 1] - self.positions[:, 0]
        e2 = self.positions[:, 2] - self.positions[:, 0]
        n = np.cross(e1, e2)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def load_scene(path: str | os.PathLike, camera: str | None = None, overrides: dict | None = None,
               time=None, working_space: str | None = None, ocio: str | None = None,
               render_context: str = "usdBrdf") -> Scene:
    """Open ``path`` (payloads loaded) and load it for rendering; see the module docstring.

    Every colour (dome textures, material colours, tables, models) is converted into
    ``working_space`` (default: the OCIO config's ``scene_linear`` role), the space the
    rendered radiance is in.
    """
    from ..usd import open_stage

    stage = open_stage(path, None, SceneError)
    return stage_to_scene(stage, camera, overrides, time, str(path), working_space, ocio, render_context)


def stage_to_scene(stage, camera: str | None = None, overrides: dict | None = None, time=None,
                   source: str = "", working_space: str | None = None, ocio: str | None = None,
                   render_context: str = "usdBrdf") -> Scene:
    from pxr import Usd, UsdGeom, UsdLux

    from ..color.ocio import working_space as default_working

    time = Usd.TimeCode.Default() if time is None else time
    working = working_space or default_working(ocio)
    xforms = UsdGeom.XformCache(time)
    colors = _ColorConverter(working, ocio)
    if render_context not in RENDER_CONTEXTS:
        raise SceneError(f"render context {render_context!r}: expected one of {', '.join(RENDER_CONTEXTS)}")
    loader = _MaterialLoader(overrides or {}, source, colors, measured=render_context == "usdBrdf")
    parts, lights, cameras, skipped = [], [], [], {}
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Imageable):
            img = UsdGeom.Imageable(prim)
            if img.ComputeVisibility(time) == UsdGeom.Tokens.invisible or \
                    img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                continue
        if prim.IsA(UsdGeom.Mesh):
            part = _mesh(prim, xforms, time, loader)
            if part is not None:
                parts.append(part)
        elif prim.IsA(UsdGeom.Camera):
            cameras.append(prim)
        elif prim.IsA(UsdLux.DomeLight) or prim.IsA(UsdLux.DistantLight) or prim.IsA(UsdLux.SphereLight) \
                or prim.IsA(UsdLux.RectLight) or prim.GetTypeName() == "DomeLight_1":
            lights.append(_light(prim, xforms, time, colors))
        elif prim.GetTypeName() in SKIPPED_TYPES:
            skipped.setdefault(prim.GetTypeName(), prim.GetPath())
    warnings = [f"{source}: {kind} prims are not rendered (first: {where})" for kind, where in skipped.items()]
    for w in warnings:
        log.warning(w)
    cam = _camera(stage, cameras, camera, xforms, time, source)
    if parts:
        positions, normals, uvs, tangents, mids = (np.concatenate(x) for x in zip(*parts))
    else:
        positions = normals = np.zeros((0, 3, 3))
        uvs, tangents, mids = np.zeros((0, 3, 2)), np.zeros((0, 3)), np.zeros(0, np.int32)
    return Scene(positions, normals, uvs, tangents, mids.astype(np.int32), loader.materials, lights, cam, source,
                 warnings, working)


# --- meshes -------------------------------------------------------------------------


def _mesh(prim, xforms, time, loader):
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(prim)
    points = np.asarray(mesh.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if len(points) == 0 or len(counts) == 0:
        return None
    if counts.sum() != len(indices) or (len(indices) and (indices.min() < 0 or indices.max() >= len(points))):
        raise SceneError(f"{prim.GetPath()}: faceVertexCounts sum to {counts.sum()} and indices reach "
                         f"{indices.max() if len(indices) else -1}; expected {len(indices)} indices below "
                         f"{len(points)} points")
    tri_corners, tri_faces = _fan(counts)                        # corner indices (T, 3), face of each triangle
    if mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded:
        tri_corners = tri_corners[:, [0, 2, 1]]
    m = np.array(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
    world = points @ m[:3, :3] + m[3, :3]
    positions = world[indices[tri_corners]]
    normal_matrix = np.linalg.inv(m[:3, :3]).T
    normals = _normals(mesh, prim, time, indices, counts, tri_corners, tri_faces, positions, normal_matrix)
    material_id = loader.material_for(prim)
    texture = loader.materials[material_id].texture
    uvs = _primvar_corners(prim, texture.varname if texture is not None else "st", time, indices, counts,
                           tri_corners, tri_faces, 2)
    has_uv = uvs is not None
    uvs = uvs if has_uv else np.zeros((len(tri_corners), 3, 2))
    tangents = _primvar_corners(prim, "tangents", time, indices, counts, tri_corners, tri_faces, 3)
    if tangents is not None:
        tangents = tangents.mean(axis=1) @ m[:3, :3]
        tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-300)
    elif has_uv:
        tangents = _uv_tangents(positions, uvs)
    else:
        tangents = np.zeros((len(tri_corners), 3))
    return positions, normals, uvs, tangents, np.full(len(tri_corners), material_id, np.int32)


def _fan(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangulation: corner indices (T, 3) into faceVertexIndices, and each triangle's face."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tris = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tris)
    k = np.arange(n_tris.sum()) - np.repeat(np.cumsum(n_tris) - n_tris, n_tris)
    first = starts[face]
    return np.stack([first, first + k + 1, first + k + 2], axis=1), face


def _expand(values: np.ndarray, interpolation: str, indices, counts, tri_corners, tri_faces) -> np.ndarray | None:
    """Per-triangle-corner values (T, 3, C) from a flattened primvar of any interpolation."""
    if interpolation == "constant":
        return np.broadcast_to(values[0], (len(tri_corners), 3, values.shape[1])).copy()
    if interpolation == "uniform" and len(values) >= len(counts):
        return np.repeat(values[tri_faces][:, None, :], 3, axis=1)
    if interpolation in ("vertex", "varying") and len(values) > indices.max():
        return values[indices[tri_corners]]
    if interpolation == "faceVarying" and len(values) >= len(indices):
        return values[tri_corners]
    return None


def _primvar_corners(prim, name, time, indices, counts, tri_corners, tri_faces, width):
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not pv or not pv.HasValue():
        return None
    values = pv.ComputeFlattened(time)
    if values is None or len(values) == 0:
        return None
    values = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    if values.shape[1] != width:
        return None
    return _expand(values, pv.GetInterpolation(), indices, counts, tri_corners, tri_faces)


def _normals(mesh, prim, time, indices, counts, tri_corners, tri_faces, positions, normal_matrix):
    from pxr import UsdGeom

    local = _primvar_corners(prim, "normals", time, indices, counts, tri_corners, tri_faces, 3)
    if local is None and mesh.GetNormalsAttr().HasAuthoredValue():
        values = np.asarray(mesh.GetNormalsAttr().Get(time), dtype=np.float64).reshape(-1, 3)
        local = _expand(values, mesh.GetNormalsInterpolation(), indices, counts, tri_corners, tri_faces)
    if local is not None:
        n = local @ normal_matrix.T
    else:
        face_n = np.cross(positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0])   # area-weighted
        if mesh.GetSubdivisionSchemeAttr().Get(time) == UsdGeom.Tokens.none:
            n = np.repeat(face_n[:, None, :], 3, axis=1)
        else:
            point_ids = indices[tri_corners]
            acc = np.zeros((int(indices.max()) + 1, 3))
            for c in range(3):
                np.add.at(acc, point_ids[:, c], face_n)
            n = acc[point_ids]
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)


def _uv_tangents(positions: np.ndarray, uvs: np.ndarray) -> np.ndarray:
    """dP/du per triangle (the direction of increasing u on the surface), unit length."""
    e1, e2 = positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0]
    d1, d2 = uvs[:, 1] - uvs[:, 0], uvs[:, 2] - uvs[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    t = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / np.where(np.abs(det) > 1e-20, det, np.inf)[:, None]
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)


# --- materials ----------------------------------------------------------------------


class _MaterialLoader:
    """One :class:`Material` per bound USD Material (tables read once per file)."""

    def __init__(self, overrides: dict, source: str, colors: "_ColorConverter", measured: bool = True):
        self.overrides = {str(k): v for k, v in overrides.items()}
        self.measured = measured          # False: the universal render context (UsdPreviewSurface only)
        self.source = source
        self.colors = colors
        self.materials: list[Material] = []
        self._index: dict[str, int] = {}
        self._tables: dict[str, object] = {}

    def material_for(self, prim) -> int:
        from pxr import UsdShade

        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.full)
        key = str(material.GetPath()) if material else ""
        if key not in self._index:
            self._index[key] = len(self.materials)
            self.materials.append(replace(self._build(material, key), path=key))
        return self._index[key]

    def _build(self, material, key: str) -> Material:
        from ..usd.material import measured_inputs

        if key in self.overrides:
            model = self.overrides[key]
            bsdf = self.colors.bsdf(model_bsdf(model), model.color_space)
            return Material(bsdf, 0.0, f"{key} (model {getattr(model, 'name', 'model')})", "model")
        if not material:
            return Material(preview_bsdf(self.colors.preview(_grey())), 0.0, "default grey", "default")
        inputs = measured_inputs(material) if self.measured else None
        if inputs is not None:
            return self._measured(inputs, key)
        preview = _preview_surface(material)
        if preview is not None:
            surface, emission, texture = preview
            emission = tuple(float(c) for c in self.colors.rgb(np.asarray(emission), LINEAR_REC709))
            surface = self.colors.preview(surface)
            if texture is None:
                return Material(preview_bsdf(surface), 0.0, key, "preview", emission)
            m = self.colors.matrix(LINEAR_REC709)
            if m is not None:
                texture = replace(texture, texels=np.maximum(texture.texels @ m.T.astype(np.float32), 0.0))
            return Material(textured_preview_bsdf(surface, texture.mean()), 0.0, key, "preview", emission, texture)
        return Material(preview_bsdf(self.colors.preview(_grey())), 0.0, f"{key} (no supported surface: grey)",
                        "default")

    def _measured(self, inputs, key: str) -> Material:
        from ..table.formats import read_table
        from .measured import table_bsdf

        if inputs.table is None:
            raise SceneError(f"{inputs.material}: table @{inputs.table_authored}@ does not resolve")
        resolved = str(inputs.table)
        if resolved not in self._tables:
            self._tables[resolved] = read_table(_local_copy(resolved))
        table = self._tables[resolved]
        factor = inputs.scale * np.asarray(inputs.tint, dtype=np.float64)
        bsdf = self.colors.bsdf(table_bsdf(table, factor), table.color_space)
        return Material(bsdf, np.radians(inputs.tangent_rotation_deg), key, "measured")


class _ColorConverter:
    """Conversions from an input's colour space into the working space (3x3 matrices)."""

    def __init__(self, working: str, ocio: str | None):
        self.working, self.ocio = working, ocio

    def matrix(self, space: str) -> np.ndarray | None:
        from ..color.ocio import matrix

        return None if space == self.working else matrix(space, self.working, self.ocio)

    def rgb(self, values: np.ndarray, space: str) -> np.ndarray:
        m = self.matrix(space)
        return values if m is None else np.maximum(values @ m.T, 0.0)

    def bsdf(self, bsdf: Bsdf, space: str) -> Bsdf:
        m = self.matrix(space)
        if m is None:
            return bsdf
        inner = bsdf.f
        return Bsdf(lambda wi, wo: np.maximum(inner(wi, wo) @ m.T, 0.0), bsdf.lobes, bsdf.name)

    def preview(self, surface):
        """A preview surface whose colours are in the working space (USD colours: linear Rec.709)."""
        from ..models.preview import PreviewSurface

        return PreviewSurface(self.rgb(surface.diffuse_color, LINEAR_REC709),
                              np.clip(self.rgb(surface.specular_color, LINEAR_REC709), 0.0, 1.0), surface.roughness)


def _grey():
    from ..models.preview import PreviewSurface

    return PreviewSurface(diffuse_color=GREY, specular_color=0.0, roughness=1.0)


def _local_copy(resolved: str) -> str:
    """A filesystem path for a resolved asset (a table inside a usdz is copied out once)."""
    from pxr import Ar

    if not Ar.IsPackageRelativePath(resolved):
        return resolved
    import tempfile

    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        raise SceneError(f"{resolved}: cannot be opened")
    inner = Ar.SplitPackageRelativePathInner(resolved)[1]
    folder = tempfile.mkdtemp(prefix="usd_brdf_table_")
    out = os.path.join(folder, os.path.basename(inner))
    with open(out, "wb") as fh:
        fh.write(bytes(asset.GetBuffer()))
    return out


def _preview_surface(material):
    """The universal surface as a :class:`PreviewSurface` (metallic workflow converted) and its
    emissiveColor, or None."""
    from pxr import UsdShade

    from ..models.preview import PreviewSurface

    source = material.ComputeSurfaceSource("")[0]
    if not source or UsdShade.Shader(source.GetPrim()).GetIdAttr().Get() != "UsdPreviewSurface":
        return None
    shader = UsdShade.Shader(source.GetPrim())

    def value(name, fallback):
        # Follows connections (to the Material's interface, say); a texture output has no value.
        shader_input = shader.GetInput(name)
        if shader_input:
            for attr in shader_input.GetValueProducingAttributes():
                v = attr.Get()
                if v is not None:
                    return v
        return fallback

    diffuse = np.asarray(value("diffuseColor", (0.18, 0.18, 0.18)), dtype=np.float64)
    roughness = float(value("roughness", 0.5))
    if int(value("useSpecularWorkflow", 0)):
        specular = np.asarray(value("specularColor", (0.0, 0.0, 0.0)), dtype=np.float64)
    else:
        metallic = float(value("metallic", 0.0))
        ior = float(value("ior", 1.5))
        r0 = ((1.0 - ior) / (1.0 + ior)) ** 2
        specular = (1.0 - metallic) * r0 + metallic * diffuse
        diffuse = diffuse * (1.0 - metallic)
    emission = tuple(float(c) for c in value("emissiveColor", (0.0, 0.0, 0.0)))
    texture = _uv_texture(shader.GetInput("diffuseColor"))
    if texture is not None and not int(value("useSpecularWorkflow", 0)):
        texture = replace(texture, scale=tuple(np.asarray(texture.scale) * (1.0 - float(value("metallic", 0.0)))),
                          bias=tuple(np.asarray(texture.bias) * (1.0 - float(value("metallic", 0.0)))))
    return PreviewSurface(diffuse_color=diffuse, specular_color=specular, roughness=roughness), emission, texture


def _uv_texture(shader_input):
    """The UsdUVTexture driving ``shader_input`` (its rgb output), read and ready, or None."""
    from pxr import UsdShade

    from .texture import WRAPS, Texture, read_texture

    if not shader_input or not shader_input.HasConnectedSource():
        return None
    source = shader_input.GetConnectedSources()[0][0].source
    tex = UsdShade.Shader(source.GetPrim())
    if tex.GetIdAttr().Get() != "UsdUVTexture":
        return None

    def get(name, fallback):
        i = tex.GetInput(name)
        for attr in (i.GetValueProducingAttributes() if i else []):
            v = attr.Get()
            if v is not None:
                return v
        return fallback

    asset = get("file", None)
    if asset is None or not asset.path:
        return None
    if not asset.resolvedPath:
        raise SceneError(f"{tex.GetPath()}: inputs:file @{asset.path}@ does not resolve")
    varname = "st"
    st = tex.GetInput("st")
    if st and st.HasConnectedSource():
        reader = UsdShade.Shader(st.GetConnectedSources()[0][0].source.GetPrim())
        name = reader.GetInput("varname").Get() if reader.GetInput("varname") else None
        varname = str(name) if name else "st"
    texels = read_texture(asset.resolvedPath, str(get("sourceColorSpace", "auto")))
    wrap = [str(get(k, "useMetadata")) for k in ("wrapS", "wrapT")]
    wrap = [w if w in WRAPS else "repeat" for w in wrap]
    scale, bias = get("scale", (1.0, 1.0, 1.0, 1.0)), get("bias", (0.0, 0.0, 0.0, 0.0))
    return Texture(texels, wrap[0], wrap[1], tuple(float(c) for c in scale)[:3], tuple(float(c) for c in bias)[:3],
                   varname, str(tex.GetPath()))


# --- lights and camera ----------------------------------------------------------------


def _light(prim, xforms, time, colors):
    from pxr import UsdLux

    api = UsdLux.LightAPI(prim)
    intensity = float(api.GetIntensityAttr().Get(time))
    exposure = float(api.GetExposureAttr().Get(time))
    color = np.asarray(api.GetColorAttr().Get(time), dtype=np.float64)
    normalize = bool(api.GetNormalizeAttr().Get(time))
    radiance = colors.rgb(intensity * 2.0 ** exposure * color, LINEAR_REC709)
    m = np.array(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=1, keepdims=True)
    name = str(prim.GetPath())
    if prim.IsA(UsdLux.DomeLight) or prim.GetTypeName() == "DomeLight_1":
        file_attr = prim.GetAttribute("inputs:texture:file")
        asset = file_attr.Get(time) if file_attr else None
        if asset is not None and asset.path:
            if not asset.resolvedPath:
                raise SceneError(f"{name}: inputs:texture:file @{asset.path}@ does not resolve")
            space = file_attr.GetColorSpace() or LINEAR_REC709       # linear EXR/HDR: Rec.709 primaries
            if space in ("raw", "auto", "linear"):
                space = LINEAR_REC709
            texture = read_latlong(asset.resolvedPath)
            m = colors.matrix(space)
            if m is not None:
                texture = np.maximum(texture @ m.T.astype(np.float32), 0.0)
            image = texture * radiance[None, None, :].astype(np.float32)
        else:
            image = np.broadcast_to(radiance, (1, 2, 3)).copy()
        to_world = rot
        if prim.GetTypeName() == "DomeLight_1" and _pole_is_z(prim):
            to_world = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]) @ rot     # +Y pole to +Z
        return DomeLight(Environment(image, to_world), name)
    if prim.IsA(UsdLux.DistantLight):
        angle = float(UsdLux.DistantLight(prim).GetAngleAttr().Get(time))
        direction = rot[2] / np.linalg.norm(rot[2])            # light travels along -Z: it comes from +Z
        if normalize and angle > 0.0:
            cos_max = np.cos(np.radians(0.5 * angle))
            radiance = radiance / (2.0 * np.pi * (1.0 - cos_max))    # the value is the irradiance it gives
        return DistantLight(direction, radiance, angle, name)
    if prim.IsA(UsdLux.SphereLight):
        radius = float(UsdLux.SphereLight(prim).GetRadiusAttr().Get(time)) * float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))
        if normalize:
            radiance = radiance / (4.0 * np.pi * radius ** 2)
        return SphereLight(m[3, :3].copy(), radius, radiance, name)
    rect = UsdLux.RectLight(prim)
    width, height = float(rect.GetWidthAttr().Get(time)), float(rect.GetHeightAttr().Get(time))
    ex, ey = 0.5 * width * m[0, :3], 0.5 * height * m[1, :3]
    light = RectLight(m[3, :3].copy(), ex, ey, radiance, name)
    if normalize:
        light = RectLight(light.center, ex, ey, radiance / light.area, name)
    return light


def _pole_is_z(prim) -> bool:
    from pxr import UsdGeom

    pole = prim.GetAttribute("poleAxis").Get() if prim.GetAttribute("poleAxis") else "scene"
    return pole == "Z" or (pole == "scene" and UsdGeom.GetStageUpAxis(prim.GetStage()) == UsdGeom.Tokens.z)


def read_latlong(path: str) -> np.ndarray:
    """An RGB lat-long image (H, W, 3) float32, linear as stored (negatives clipped), via OpenImageIO."""
    from ..imageio import read_rgb

    pixels, _ = read_rgb(path, "lat-long image", SceneError)
    return np.maximum(pixels, 0.0)


def _camera(stage, cameras, name, xforms, time, source) -> Camera | None:
    from pxr import UsdGeom

    if name is not None:
        prim = stage.GetPrimAtPath(name)
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise SceneError(f"{source}: --camera {name}: no such UsdGeom.Camera")
    elif cameras:
        prim = cameras[0]
    else:
        return None
    cam = UsdGeom.Camera(prim)
    m = np.array(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
    clip = cam.GetClippingRangeAttr().Get(time)
    return Camera(m, float(cam.GetFocalLengthAttr().Get(time)), float(cam.GetHorizontalApertureAttr().Get(time)),
                  (float(clip[0]), float(clip[1])), str(prim.GetPath()))
