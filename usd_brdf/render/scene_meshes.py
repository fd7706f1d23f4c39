"""``UsdGeom.Mesh`` prims as world-space triangles with per-corner shading data.

Polygons are fan-triangulated, ``orientation`` is honoured and the prim's
local-to-world transform applied (points by the matrix, normals by its inverse
transpose; USD row vectors: ``p @ M[:3, :3] + M[3, :3]``). Normals: ``primvars:normals``
or ``normals`` at any interpolation; otherwise smooth (area-weighted) for
subdivision surfaces and flat for ``subdivisionScheme = "none"``. The bound
texture's ``varname`` primvar (default ``primvars:st``) gives UVs. The tangent is
``primvars:tangents`` where authored, else dP/du from the UVs, else zero (the
tracer then takes any perpendicular). Lengths are in stage units.
"""

from __future__ import annotations

from contextvars import ContextVar
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError

#: Most triangles a scene may hold (all meshes, after fan triangulation): 4 M, about 1 GB of
#: per-corner shading data. ``render --max-triangles`` raises it; counts are checked from
#: ``faceVertexCounts`` before points and indices are read (crate files: from their headers).
MAX_TRIANGLES = 1 << 22
#: The limit :func:`load_scene <usd_brdf.render.scene.load_scene>` applies when not given one
#: (``render_to_file`` sets it for the call).
TRIANGLE_LIMIT: ContextVar[int] = ContextVar("usd_brdf_max_triangles", default=MAX_TRIANGLES)


class TriangleBudget:
    """The triangles a scene may still take; :meth:`take` refuses a mesh that would exceed it."""

    def __init__(self, limit: int | None = None):
        self.limit = TRIANGLE_LIMIT.get() if limit is None else int(limit)
        self.used = 0

    def take(self, n: int, prim) -> None:
        if self.used + n > self.limit:
            raise SceneError(f"{prim.GetPath()}: {n:,} triangles bring the scene to {self.used + n:,}, more than "
                             f"the limit of {self.limit:,} (raise it with --max-triangles)")
        self.used += n


@dataclass(frozen=True)
class _Topology:
    """A mesh's triangulation: the face-vertex indices, the counts, each triangle's
    corners (T, 3) as positions in ``indices`` and each triangle's face."""

    indices: np.ndarray
    counts: np.ndarray
    corners: np.ndarray
    faces: np.ndarray


def mesh_triangles(prim, xforms, time, loader, budget: TriangleBudget | None = None):
    """``(positions (T, 3, 3), normals (T, 3, 3) unit, uvs (T, 3, 2), tangents (T, 3) unit or
    zero, material ids (T,))`` of a Mesh prim in world space, or None when it has no
    faces. ``loader`` (a :class:`.scene_materials.MaterialLoader`) gives the bound material;
    ``budget`` (default: a fresh :class:`TriangleBudget`) is charged from the face counts
    before the points and indices are read."""
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    if len(counts) and counts.min() < 0:
        raise SceneError(f"{prim.GetPath()}: faceVertexCounts holds {counts.min()}; counts are >= 0")
    (budget or TriangleBudget()).take(int(np.maximum(counts - 2, 0).sum()), prim)
    points = np.asarray(mesh.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    topo = _topology(mesh, prim, time, len(points), counts)
    if topo is None:
        return None
    m = np.array(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
    positions = (points @ m[:3, :3] + m[3, :3])[topo.indices[topo.corners]]
    normals = _normals(mesh, prim, time, topo, positions, np.linalg.inv(m[:3, :3]).T)
    material_id = loader.material_for(prim)
    texture = loader.materials[material_id].texture
    uvs = _primvar_corners(prim, texture.varname if texture is not None else "st", time, topo, 2)
    tangents = _tangents(prim, time, topo, positions, uvs, m)
    if uvs is None:
        uvs = np.zeros((len(topo.corners), 3, 2))
    return positions, normals, uvs, tangents, np.full(len(topo.corners), material_id, np.int32)


def _topology(mesh, prim, time, n_points: int, counts: np.ndarray) -> _Topology | None:
    """The fan triangulation, winding flipped for ``leftHanded``; None for an empty mesh."""
    from pxr import UsdGeom

    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if n_points == 0 or len(counts) == 0:
        return None
    if counts.sum() != len(indices):
        raise SceneError(f"{prim.GetPath()}: faceVertexCounts sum to {counts.sum()}, but faceVertexIndices holds "
                         f"{len(indices)} indices")
    if len(indices) and (indices.min() < 0 or indices.max() >= n_points):
        raise SceneError(f"{prim.GetPath()}: faceVertexIndices reach {indices.min()}..{indices.max()}; expected "
                         f"0..{n_points - 1} (the points)")
    corners, faces = _fan(counts)
    if mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded:
        corners = corners[:, [0, 2, 1]]
    return _Topology(indices, counts, corners, faces)


def _fan(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangulation: corner indices (T, 3) into faceVertexIndices, and each triangle's face."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tris = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tris)
    k = np.arange(n_tris.sum()) - np.repeat(np.cumsum(n_tris) - n_tris, n_tris)
    first = starts[face]
    return np.stack([first, first + k + 1, first + k + 2], axis=1), face


def _expand(values: np.ndarray, interpolation: str, topo: _Topology) -> np.ndarray | None:
    """Per-triangle-corner values (T, 3, C) from a flattened primvar of any interpolation."""
    if interpolation == "constant":
        return np.broadcast_to(values[0], (len(topo.corners), 3, values.shape[1])).copy()
    if interpolation == "uniform" and len(values) >= len(topo.counts):
        return np.repeat(values[topo.faces][:, None, :], 3, axis=1)
    if interpolation in ("vertex", "varying") and len(values) > topo.indices.max():
        return values[topo.indices[topo.corners]]
    if interpolation == "faceVarying" and len(values) >= len(topo.indices):
        return values[topo.corners]
    return None


def _primvar_corners(prim, name, time, topo: _Topology, width: int) -> np.ndarray | None:
    """Primvar ``name`` (``width`` components) per triangle corner (T, 3, width), or None."""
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
    return _expand(values, pv.GetInterpolation(), topo)


def _normals(mesh, prim, time, topo: _Topology, positions, normal_matrix) -> np.ndarray:
    """Unit world shading normals per corner (T, 3, 3): authored, else smooth or flat."""
    from pxr import UsdGeom

    local = _primvar_corners(prim, "normals", time, topo, 3)
    if local is None and mesh.GetNormalsAttr().HasAuthoredValue():
        values = np.asarray(mesh.GetNormalsAttr().Get(time), dtype=np.float64).reshape(-1, 3)
        local = _expand(values, mesh.GetNormalsInterpolation(), topo)
    if local is not None:
        n = local @ normal_matrix.T
    else:
        face_n = np.cross(positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0])   # area-weighted
        if mesh.GetSubdivisionSchemeAttr().Get(time) == UsdGeom.Tokens.none:
            n = np.repeat(face_n[:, None, :], 3, axis=1)
        else:
            point_ids = topo.indices[topo.corners]
            acc = np.zeros((int(topo.indices.max()) + 1, 3))
            for c in range(3):
                np.add.at(acc, point_ids[:, c], face_n)
            n = acc[point_ids]
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)


def _tangents(prim, time, topo: _Topology, positions, uvs, m) -> np.ndarray:
    """Per-triangle world tangents (T, 3): authored (corner mean, unit), else dP/du, else zero."""
    tangents = _primvar_corners(prim, "tangents", time, topo, 3)
    if tangents is not None:
        tangents = tangents.mean(axis=1) @ m[:3, :3]
        return tangents / np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-300)
    if uvs is not None:
        return _uv_tangents(positions, uvs)
    return np.zeros((len(topo.corners), 3))


def _uv_tangents(positions: np.ndarray, uvs: np.ndarray) -> np.ndarray:
    """dP/du per triangle (the direction of increasing u on the surface), unit length."""
    e1, e2 = positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0]
    d1, d2 = uvs[:, 1] - uvs[:, 0], uvs[:, 2] - uvs[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    t = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / np.where(np.abs(det) > 1e-20, det, np.inf)[:, None]
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
