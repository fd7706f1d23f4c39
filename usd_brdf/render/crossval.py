"""The cross-validation scene, written for both renderers from one description.

A sphere (radius 1, resting on the ground) on a 12 x 12 ground plane, under a dome
lit by a lat-long HDR probe, seen by a perspective camera. The sphere is a rough
conductor (:class:`~usd_brdf.models.microfacet.RoughConductor`, GGX alpha 0.3, gold
IOR), the plane a Lambertian of albedo 0.5: BRDFs both renderers implement exactly.
The USD stage gets UsdPreviewSurface materials for usdview and the two analytic
models as render overrides; the Mitsuba 3 dict gets the same triangle meshes
(same vertices and normals), ``roughconductor`` and ``diffuse`` BSDFs, an
``envmap`` (UsdLux and Mitsuba 3 share the lat-long orientation: +Y up, -Z at u = 0,
+X at u = 1/4), a box pixel filter and ``max_depth`` one more than ours.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ..models.microfacet import RoughConductor
from ..models.lambert import Lambert

EYE = (0.0, 1.9, 6.0)
TARGET = (0.0, 0.85, 0.0)
FOCAL, APERTURE = 35.0, 24.0
SPHERE_MATERIAL = "/World/Looks/Gold"
PLANE_MATERIAL = "/World/Looks/Ground"


def models() -> dict:
    """The analytic BRDFs of the scene, by Material path."""
    return {SPHERE_MATERIAL: RoughConductor(alpha_x=0.3, alpha_y=0.3, name="rough_gold"),
            PLANE_MATERIAL: Lambert(albedo=0.5, name="ground")}


def sphere_mesh(n_u: int = 128, n_v: int = 64, radius: float = 1.0, center=(0.0, 1.0, 0.0)):
    """A UV sphere as triangles: points (P, 3), triangle indices (T, 3) wound outward, normals (P, 3)."""
    theta = np.linspace(0.0, np.pi, n_v + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, n_u + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    normals = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    points = normals * radius + np.asarray(center)
    tris = []
    for i in range(n_v):
        for j in range(n_u):
            a, b = i * (n_u + 1) + j, i * (n_u + 1) + j + 1
            c, d = a + n_u + 1, b + n_u + 1
            if i > 0:
                tris.append((a, c, b))
            if i < n_v - 1:
                tris.append((b, c, d))
    return points, np.array(tris, dtype=np.int64), normals


def plane_mesh(size: float = 12.0):
    h = 0.5 * size
    points = np.array([[-h, 0.0, -h], [-h, 0.0, h], [h, 0.0, h], [h, 0.0, -h]])
    return points, np.array([[0, 1, 2], [0, 2, 3]]), np.tile([0.0, 1.0, 0.0], (4, 1))


def write_usd(path: str | os.PathLike, probe: str | os.PathLike) -> Path:
    """The scene as a USD stage at ``path`` (the probe referenced by an absolute path)."""
    from ..usd import register

    register()
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

    path = Path(path)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    for name, (points, tris, normals), material, color, rough, spec in (
            ("Sphere", sphere_mesh(), SPHERE_MATERIAL, (1.0, 0.78, 0.34), 0.55, 1),
            ("Ground", plane_mesh(), PLANE_MATERIAL, (0.5, 0.5, 0.5), 1.0, 0)):
        mesh = UsdGeom.Mesh.Define(stage, f"/World/{name}")
        mesh.CreatePointsAttr([Gf.Vec3f(*map(float, q)) for q in points])
        mesh.CreateFaceVertexCountsAttr([3] * len(tris))
        mesh.CreateFaceVertexIndicesAttr([int(i) for i in tris.ravel()])
        mesh.CreateNormalsAttr([Gf.Vec3f(*map(float, n)) for n in normals])
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mat = UsdShade.Material.Define(stage, material)
        shader = UsdShade.Shader.Define(stage, f"{material}/Preview")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color) if not spec else
                                                                          Gf.Vec3f(0.0, 0.0, 0.0))
        shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color) if spec else
                                                                           Gf.Vec3f(0.0, 0.0, 0.0))
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(rough)
        shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    dome = UsdLux.DomeLight.Define(stage, "/World/Probe")
    dome.CreateTextureFileAttr(Sdf.AssetPath(str(Path(probe).resolve())))
    dome.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(FOCAL)
    cam.CreateHorizontalApertureAttr(APERTURE)
    cam.CreateVerticalApertureAttr(APERTURE)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 1000.0))
    view = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*EYE), Gf.Vec3d(*TARGET), Gf.Vec3d(0.0, 1.0, 0.0))
    cam.AddTransformOp().Set(view.GetInverse())
    from ..atomic import write_bytes_atomic

    write_bytes_atomic(path, stage.GetRootLayer().ExportToString().encode())
    return path


def write_ply(path: Path, points: np.ndarray, tris: np.ndarray, normals: np.ndarray) -> None:
    """A binary little-endian PLY with vertex normals (what Mitsuba's ``ply`` shape reads)."""
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(points)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty float ny\nproperty float nz\n"
              f"element face {len(tris)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    vertices = np.hstack([points, normals]).astype("<f4")
    faces = np.zeros(len(tris), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"], faces["i"] = 3, tris
    path.write_bytes(header + vertices.tobytes() + faces.tobytes())


def plain_probe(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """A copy of the probe with RGB pixels only. Mitsuba 3 converts an EXR by its
    ``chromaticities`` attribute, usd_brdf reads pixels in the colour space USD names
    (linear Rec.709 by default); the shipped probes carry Photoshop's D50-adapted sRGB
    chromaticities, so without this copy the two would light with different colours."""
    import OpenImageIO as oiio

    from ..atomic import atomic_path
    from ..latlong import read_latlong

    pixels = read_latlong(str(src))
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.FLOAT)
    spec.attribute("compression", "zip")
    with atomic_path(dst) as tmp:
        buf = oiio.ImageBuf(spec)
        buf.set_pixels(oiio.ROI(), pixels)
        if not buf.write(str(tmp)):
            raise OSError(f"{dst}: {buf.geterror()}")
    return Path(dst)


def horizontal_fov_deg() -> float:
    return float(np.degrees(2.0 * np.arctan(0.5 * APERTURE / FOCAL)))


def mitsuba_scene(probe: str | os.PathLike, width: int, height: int, spp: int, max_depth: int, seed: int = 0):
    """The same scene as a Mitsuba 3 scene (the variant must be set); ``max_depth`` is ours."""
    import mitsuba as mi

    gold = models()[SPHERE_MATERIAL]

    folder = Path(tempfile.mkdtemp(prefix="usd_brdf_xval_"))

    def mesh(name, points, tris, normals, bsdf):
        ply = folder / f"{name}.ply"
        write_ply(ply, points, tris, normals)
        return {"type": "ply", "filename": str(ply), "face_normals": False, "bsdf": bsdf}

    sphere = mesh("sphere", *sphere_mesh(), {
        "type": "roughconductor", "distribution": "ggx", "alpha": gold.alpha_x, "sample_visible": True,
        "eta": {"type": "rgb", "value": list(map(float, gold.eta))},
        "k": {"type": "rgb", "value": list(map(float, gold.k))}})
    ground = mesh("ground", *plane_mesh(), {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5] * 3}})
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": max_depth + 1},
        "sensor": {
            "type": "perspective", "fov": horizontal_fov_deg(), "fov_axis": "x",
            "to_world": mi.ScalarTransform4f().look_at(origin=list(EYE), target=list(TARGET), up=[0, 1, 0]),
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
            "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
                     "pixel_format": "rgb"},
        },
        "emitter": {"type": "envmap", "filename": str(Path(probe).resolve()), "scale": 1.0},
        "sphere": sphere,
        "ground": ground,
    })


def sky_fraction(tracer, width: int, height: int, samples: int = 16) -> np.ndarray:
    """The fraction (H, W) of each pixel's area (a stratified ``samples`` x ``samples`` grid of
    primary rays through it) that sees no geometry: 1 where the renders show the probe
    directly, which is where the lat-long lookup, not the BSDFs, sets the pixel."""
    g = (np.arange(samples) + 0.5) / samples
    sx, sy = np.meshgrid(g, g)
    pixels = np.arange(width * height)
    px = (pixels % width)[:, None] + sx.ravel()[None, :]
    py = (pixels // width)[:, None] + sy.ravel()[None, :]
    o, d, _ = tracer.scene.camera.rays(px.ravel(), py.ravel(), width, height)
    _, prim, _, _ = tracer._intersect(o, d)
    return (prim < 0).reshape(height, width, -1).mean(axis=2)
