"""Loading a USD stage into what the tracer needs: triangles, shading data, materials,
lights and a camera, all in world space. This module walks the stage and assembles
the :class:`Scene`; three modules read the prims:

* :mod:`.scene_meshes`: ``UsdGeom.Mesh`` (instance proxies included, so instances are
  flattened) to triangles with normals, UVs and tangents;
* :mod:`.scene_materials`: bound Materials by render-context priority (the ``usdBrdf``
  measured shader, else the universal UsdPreviewSurface, else a grey 0.18 diffuse).
  ``render_context="universal"`` skips the measured shader and renders what a renderer
  without usd_brdf sees. ``overrides`` maps a Material's path to an analytic model from
  :mod:`usd_brdf.models` (reference renders);
* :mod:`.scene_lights`: ``UsdLux`` DomeLight, DistantLight, SphereLight and RectLight,
  and the ``UsdGeom.Camera`` (the one named, else the first found).

Invisible prims and guide/proxy purposes are skipped. Other prim types that would
contribute to an image (curves, points, point instancers, other lights) are skipped
with one warning per type.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field

import numpy as np

from ..color.ocio import working_space as default_working
from ..errors import SceneError
from ..latlong import read_latlong
from ..usd import open_stage
from .camera import Camera
from .scene_lights import camera as _camera
from .scene_lights import is_light, light
from .scene_materials import GREY, ColorConverter, Material, MaterialLoader
from .scene_meshes import TriangleBudget, mesh_triangles

# Importable from here as before: SceneError (errors), read_latlong (latlong), Material, GREY.
__all__ = ["GREY", "Material", "RENDER_CONTEXTS", "SKIPPED_TYPES", "Scene", "SceneError", "load_scene",
           "read_latlong", "stage_to_scene"]

log = logging.getLogger(__name__)

RENDER_CONTEXTS = ("usdBrdf", "universal", "mtlx")   # measured shader first, UsdPreviewSurface only, or OpenPBR
SKIPPED_TYPES = ("BasisCurves", "NurbsCurves", "Points", "PointInstancer", "NurbsPatch", "CylinderLight",
                 "DiskLight", "GeometryLight", "PortalLight", "Sphere", "Cube", "Cylinder", "Cone", "Capsule", "Plane")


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
               render_context: str = "usdBrdf", max_triangles: int | None = None) -> Scene:
    """Open ``path`` (payloads loaded) and load it for rendering; see the module docstring.

    Its files are checked first (:func:`.scene_files.check_scene_files`: readable regular
    layers, no cycle, arrays and triangles within ``max_triangles``, default the
    :data:`~.scene_meshes.TRIANGLE_LIMIT` in effect). Every colour (dome textures, material colours, tables, models) is converted into
    ``working_space`` (default: the OCIO config's ``scene_linear`` role), the space the
    rendered radiance is in.
    """
    from .scene_files import check_scene_files
    from .scene_meshes import TRIANGLE_LIMIT

    limit = TRIANGLE_LIMIT.get() if max_triangles is None else max_triangles
    check_scene_files(path, max_triangles=limit)
    stage = open_stage(path, None, SceneError)
    return stage_to_scene(stage, camera, overrides, time, str(path), working_space, ocio, render_context, limit)


def stage_to_scene(stage, camera: str | None = None, overrides: dict | None = None, time=None,
                   source: str = "", working_space: str | None = None, ocio: str | None = None,
                   render_context: str = "usdBrdf", max_triangles: int | None = None) -> Scene:
    """The :class:`Scene` of an open stage (see :func:`load_scene`); ``source`` names it in messages.
    The meshes together may hold ``max_triangles`` (default: the limit in effect)."""
    from pxr import Usd, UsdGeom

    time = Usd.TimeCode.Default() if time is None else time
    working = working_space or default_working(ocio)
    xforms = UsdGeom.XformCache(time)
    colors = ColorConverter(working, ocio)
    if render_context not in RENDER_CONTEXTS:
        raise SceneError(f"render context {render_context!r}: expected one of {', '.join(RENDER_CONTEXTS)}")
    loader = MaterialLoader(overrides or {}, source, colors, measured=render_context == "usdBrdf",
                            mtlx=render_context == "mtlx")
    parts, lights, cameras, skipped = [], [], [], {}
    budget = TriangleBudget(max_triangles)
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        if _hidden(prim, time):
            continue
        if prim.IsA(UsdGeom.Mesh):
            part = mesh_triangles(prim, xforms, time, loader, budget)
            if part is not None:
                parts.append(part)
        elif prim.IsA(UsdGeom.Camera):
            cameras.append(prim)
        elif is_light(prim):
            lights.append(light(prim, xforms, time, colors))
        elif prim.GetTypeName() in SKIPPED_TYPES:
            skipped.setdefault(prim.GetTypeName(), prim.GetPath())
    warnings = [f"{source}: {kind} prims are not rendered (first: {where})" for kind, where in skipped.items()]
    for w in warnings:
        log.warning(w)
    cam = _camera(stage, cameras, camera, xforms, time, source)
    positions, normals, uvs, tangents, mids = _concatenate(parts)
    return Scene(positions, normals, uvs, tangents, mids.astype(np.int32), loader.materials, lights, cam, source,
                 warnings, working)


def _hidden(prim, time) -> bool:
    """Invisible, or of the guide or proxy purpose: not rendered."""
    from pxr import UsdGeom

    if not prim.IsA(UsdGeom.Imageable):
        return False
    img = UsdGeom.Imageable(prim)
    return img.ComputeVisibility(time) == UsdGeom.Tokens.invisible or \
        img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy)


def _concatenate(parts: list) -> tuple[np.ndarray, ...]:
    """The meshes' arrays joined: positions, normals, uvs, tangents, material ids."""
    if parts:
        return tuple(np.concatenate(x) for x in zip(*parts))
    return np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3, 2)), np.zeros((0, 3)), np.zeros(0, np.int32)
