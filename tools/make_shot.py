"""Generate the demo shot: a draped cloth over a sphere on a ground plane, a camera and
a dome light with the shipped CC0 probe. Writes ``assets/shot/`` (committed as USD):

    assets/shot/shot.usda     /Shot (kind assembly): Geo (payload), Camera, Lights/Dome
    assets/shot/geo.usda      /Geo: Cloth (UVs, tangents, normals), Form (the sphere it drapes), Ground
    assets/hdri/courtyard.exr the probe (CC0, shipped with its LICENSE; copied when ASSETS is elsewhere)

The cloth is a 96 x 96 grid, 1.6 x 1.6 units, dropped over a sphere of radius 0.5:
the part over the sphere follows it, and the rest hangs and spreads in soft radial
folds down to the ground. ``st`` runs along the grid (u along the warp, +X before
draping); ``primvars:tangents`` is dP/du, so anisotropic tables align with the weave.
Run from the repository root: ``python tools/make_shot.py``.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
PROBE = REPO / "assets" / "hdri" / "courtyard.exr"     # CC0 (Poly Haven), shipped with its LICENSE
N = 96
SIZE = 1.6
RADIUS = 0.5
CENTRE_Y = 0.5


def drape(n: int = N) -> tuple[np.ndarray, np.ndarray]:
    """Cloth points (n*n, 3) and UVs (n*n, 2): a square sheet draped over the sphere."""
    s = np.linspace(-0.5 * SIZE, 0.5 * SIZE, n)
    x, z = np.meshgrid(s, s)                       # rows along z, columns along x (u)
    d = np.hypot(x, z)                              # distance along the sheet from its centre
    theta = d / RADIUS                              # arc on the sphere
    on_top = theta < 0.5 * np.pi * 0.92
    azim = np.arctan2(z, x)
    # over the sphere: the sheet wraps along great circles from the top
    t = np.minimum(theta, 0.5 * np.pi * 0.92)
    px = RADIUS * np.sin(t) * np.cos(azim)
    pz = RADIUS * np.sin(t) * np.sin(azim)
    py = CENTRE_Y + RADIUS * np.cos(t)
    # beyond: hangs down from the sphere's edge, flaring out, with radial folds
    rest = np.maximum(d - RADIUS * 0.5 * np.pi * 0.92, 0.0)
    edge_r, edge_y = RADIUS * np.sin(0.46 * np.pi), CENTRE_Y + RADIUS * np.cos(0.46 * np.pi)
    drop = np.minimum(rest, edge_y - 0.01)
    spread = np.maximum(rest - drop, 0.0)
    folds = 0.07 * np.sin(12.0 * azim) * np.clip(rest / 0.15, 0, 1)
    r = edge_r + 0.25 * drop + spread + folds
    px = np.where(on_top, px, r * np.cos(azim))
    pz = np.where(on_top, pz, r * np.sin(azim))
    py = np.where(on_top, py, np.maximum(edge_y - drop, 0.005))
    points = np.stack([px, py, pz], axis=-1).reshape(-1, 3)
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    return points, np.stack([u, 1.0 - v], axis=-1).reshape(-1, 2)


def grid_faces(n: int) -> np.ndarray:
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    return np.stack([a, a + 1, a + n + 1, a + n], axis=1)


def vertex_normals(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    p = points[quads]
    face = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    acc = np.zeros_like(points)
    for k in range(4):
        np.add.at(acc, quads[:, k], face)
    n = acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-12)
    return n


def tangents(points: np.ndarray, n: int) -> np.ndarray:
    """dP/du per vertex (u along the grid's columns), unit length."""
    grid = points.reshape(n, n, 3)
    t = np.gradient(grid, axis=1).reshape(-1, 3)
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)


def write_geo(path: Path) -> None:
    from pxr import Gf, Kind, Sdf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    geo = UsdGeom.Xform.Define(stage, "/Geo")
    stage.SetDefaultPrim(geo.GetPrim())
    Usd.ModelAPI(geo.GetPrim()).SetKind(Kind.Tokens.component)

    points, uv = drape()
    quads = grid_faces(N)
    cloth = UsdGeom.Mesh.Define(stage, "/Geo/Cloth")
    cloth.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    cloth.CreateFaceVertexCountsAttr([4] * len(quads))
    cloth.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(quads.ravel().astype(np.int32)))
    cloth.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    cloth.CreateDoubleSidedAttr(True)
    cloth.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(vertex_normals(points, quads).astype(np.float32)))
    cloth.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    pv = UsdGeom.PrimvarsAPI(cloth)
    pv.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray.FromNumpy(uv.astype(np.float32)))
    pv.CreatePrimvar("tangents", Sdf.ValueTypeNames.Vector3fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec3fArray.FromNumpy(tangents(points, N).astype(np.float32)))
    lo, hi = points.min(axis=0), points.max(axis=0)
    cloth.CreateExtentAttr([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])

    ground = UsdGeom.Mesh.Define(stage, "/Geo/Ground")
    g = 4.0
    ground.CreatePointsAttr([Gf.Vec3f(-g, 0, -g), Gf.Vec3f(-g, 0, g), Gf.Vec3f(g, 0, g), Gf.Vec3f(g, 0, -g)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    ground.CreateExtentAttr([Gf.Vec3f(-g, 0, -g), Gf.Vec3f(g, 0, g)])
    path.write_text(stage.GetRootLayer().ExportToString())


def write_shot(path: Path) -> None:
    from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdLux

    layer = Sdf.Layer.CreateAnonymous("shot.usda")
    stage = Usd.Stage.Open(layer, Usd.Stage.LoadNone)        # the payload is authored, not opened
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    shot = UsdGeom.Xform.Define(stage, "/Shot")
    stage.SetDefaultPrim(shot.GetPrim())
    Usd.ModelAPI(shot.GetPrim()).SetKind(Kind.Tokens.assembly)
    geo = UsdGeom.Xform.Define(stage, "/Shot/Geo")
    Sdf.CreatePrimInLayer(layer, "/Shot/Geo").payloadList.Prepend(Sdf.Payload("./geo.usda"))
    cam = UsdGeom.Camera.Define(stage, "/Shot/Camera")
    cam.CreateFocalLengthAttr(45.0)
    cam.CreateHorizontalApertureAttr(24.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, 100.0))
    view = Gf.Matrix4d().SetLookAt(Gf.Vec3d(1.3, 1.5, 2.4), Gf.Vec3d(0.0, 0.45, 0.0), Gf.Vec3d(0, 1, 0))
    cam.AddTransformOp().Set(view.GetInverse())
    UsdGeom.Scope.Define(stage, "/Shot/Lights")
    dome = UsdLux.DomeLight.Define(stage, "/Shot/Lights/Dome")
    dome.CreateTextureFileAttr(Sdf.AssetPath("../hdri/courtyard.exr"))
    dome.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
    dome.CreateIntensityAttr(1.0)
    path.write_text(stage.GetRootLayer().ExportToString())


def main(argv: list[str] | None = None) -> int:
    """``make_shot.py [ASSETS_DIR]`` (default: the repository's assets/)."""
    sys.path.insert(0, str(REPO))
    from usd_brdf.usd import register

    register()
    argv = sys.argv[1:] if argv is None else argv
    assets = Path(argv[0]) if argv else REPO / "assets"
    out = assets / "shot"
    out.mkdir(parents=True, exist_ok=True)
    (assets / "hdri").mkdir(parents=True, exist_ok=True)
    if (assets / "hdri").resolve() != PROBE.parent.resolve():
        shutil.copyfile(PROBE, assets / "hdri" / PROBE.name)
        shutil.copyfile(PROBE.parent / "LICENSE.txt", assets / "hdri" / "LICENSE.txt")
    write_geo(out / "geo.usda")
    write_shot(out / "shot.usda")
    print(f"wrote {out / 'shot.usda'} and {out / 'geo.usda'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
