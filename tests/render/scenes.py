"""Small USD scenes the render tests build (camera, lights, materials)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_brdf.render.crossval import sphere_mesh


def _stage():
    from usd_brdf.usd import register

    register()
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    return stage


def _mesh(stage, path, points, tris, normals):
    from pxr import Gf, UsdGeom

    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, q)) for q in points])
    mesh.CreateFaceVertexCountsAttr([3] * len(tris))
    mesh.CreateFaceVertexIndicesAttr([int(i) for i in np.asarray(tris).ravel()])
    if normals is not None:
        mesh.CreateNormalsAttr([Gf.Vec3f(*map(float, n)) for n in normals])
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    return mesh


def _preview(stage, path, diffuse, emission=(0.0, 0.0, 0.0)):
    from pxr import Gf, Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Preview")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*diffuse))
    shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.0, 0.0, 0.0))
    shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
    shader.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*emission))
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def _camera(stage, eye, target, focal=35.0, aperture=24.0):
    from pxr import Gf, UsdGeom

    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(focal)
    cam.CreateHorizontalApertureAttr(aperture)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 1000.0))
    view = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), Gf.Vec3d(0.0, 1.0, 0.0))
    cam.AddTransformOp().Set(view.GetInverse())


def _save(stage, path: Path) -> Path:
    path.write_text(stage.GetRootLayer().ExportToString())
    return path


def furnace(path: Path, albedo: float = 0.5, emission: float = 0.5) -> Path:
    """The camera inside a closed sphere (radius 1, inward faces) of albedo and emission."""
    from pxr import UsdShade

    stage = _stage()
    points, tris, _ = sphere_mesh(48, 24, 1.0, (0.0, 0.0, 0.0))
    mesh = _mesh(stage, "/World/Sphere", points, tris[:, ::-1], None)
    mat = _preview(stage, "/World/Looks/Furnace", (albedo,) * 3, (emission,) * 3)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    _camera(stage, (0.0, 0.0, 0.3), (0.0, 0.0, -1.0))
    return _save(stage, path)


def sphere_in_dome(path: Path, probe: str | None = None, intensity: float = 1.0, material: str | None = None) -> Path:
    """A sphere (radius 1 at the origin) under a dome (a probe, or uniform ``intensity``),
    bound to ``material`` (an asset root layer, referenced) or a grey preview surface."""
    from pxr import Sdf, UsdLux, UsdShade

    stage = _stage()
    points, tris, normals = sphere_mesh(96, 48, 1.0, (0.0, 0.0, 0.0))
    mesh = _mesh(stage, "/World/Sphere", points, tris, normals)
    if material:
        mat = UsdShade.Material.Define(stage, "/World/Looks/Measured")
        mat.GetPrim().GetReferences().AddReference(material)
    else:
        mat = _preview(stage, "/World/Looks/Measured", (0.5, 0.5, 0.5))
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    dome = UsdLux.DomeLight.Define(stage, "/World/Dome")
    dome.CreateIntensityAttr(intensity)
    if probe:
        dome.CreateTextureFileAttr(Sdf.AssetPath(str(probe)))
    _camera(stage, (0.0, 0.4, 4.0), (0.0, 0.0, 0.0))
    return _save(stage, path)
