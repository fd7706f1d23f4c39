"""Lights and materials against closed forms: a Lambertian ground under a distant, a
sphere and a rect light; the measured material's scale, tint and tangent rotation;
a UsdUVTexture on diffuseColor."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.cli import EXIT_OK
from usd_brdf.models import Lambert
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import run_cli
from tests.render import scenes

LIN = "Linear Rec.709 (sRGB)"
GROUND = """
    def Mesh "Ground" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-20, 0, -20), (-20, 0, 20), (20, 0, 20), (20, 0, -20)]
        texCoord2f[] primvars:st = [(0, 0), (0, 1), (1, 1), (1, 0)] (interpolation = "vertex")
        rel material:binding = </World/Looks/Ground>
    }
    def Scope "Looks"
    {
        def Material "Ground"
        {
        }
    }
    def Camera "Camera"
    {
        float focalLength = 50
        float horizontalAperture = 10
        float2 clippingRange = (0.1, 100)
        matrix4d xformOp:transform = ( (1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 5, 0, 1) )
        uniform token[] xformOpOrder = ["xformOp:transform"]
    }
"""


def _ground(tmp_path, lights: str):
    path = tmp_path / "ground.usda"
    path.write_text('#usda 1.0\n(\n    defaultPrim = "World"\n    upAxis = "Y"\n    metersPerUnit = 1\n)\n'
                    'def Xform "World"\n{\n' + GROUND + lights + "}\n")
    return path


def _centre(path, spp=64, **kwargs):
    scene = load_scene(path, working_space=LIN, overrides={"/World/Looks/Ground": Lambert(albedo=1.0)}, **kwargs)
    image = render_scene(Tracer(scene), RenderSettings(16, 16, spp, seed=1))
    return image[6:10, 6:10].mean(axis=(0, 1))


def test_a_delta_distant_light_gives_its_irradiance(tmp_path):
    path = _ground(tmp_path, '''
    def DistantLight "Sun"
    {
        float inputs:angle = 0
        float inputs:intensity = 2
        bool inputs:normalize = 1
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
''')
    assert np.allclose(_centre(path, spp=4), 2.0 / np.pi, rtol=1e-6)       # rho / pi * E, noise-free


def test_a_sphere_light_matches_its_closed_form(tmp_path):
    """Irradiance under a sphere of radiance L, radius r, centre at height D: pi L (r/D)^2."""
    path = _ground(tmp_path, '''
    def SphereLight "Bulb"
    {
        float inputs:radius = 0.4
        float inputs:intensity = 10
        double3 xformOp:translate = (0, 3, 2)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
''')
    d2 = 3.0 ** 2
    # the centre pixels see the ground under the camera at (0, 0, 0): distance^2 = 9 + 4, cosine 3/sqrt(13)
    expected = 10.0 * 0.4 ** 2 / (d2 + 4.0) * (3.0 / np.sqrt(13.0))
    assert np.allclose(_centre(path), expected, rtol=0.03)


def test_a_rect_light_matches_its_small_source_limit(tmp_path):
    path = _ground(tmp_path, '''
    def RectLight "Panel"
    {
        float inputs:width = 0.3
        float inputs:height = 0.3
        float inputs:intensity = 10
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        double3 xformOp:translate = (0, 4, 0.0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
''')
    expected = 10.0 * 0.09 / 16.0 / np.pi          # rho / pi * E, E = L A cos cos / D^2 (rho = 1)
    assert np.allclose(_centre(path), expected, rtol=0.03)


def test_measured_scale_tint_and_tangent_rotation_are_honoured(capsys, tmp_path):
    table = tmp_path / "white.exr"
    write_table(BrdfTable.from_model(Lambert(albedo=1.0), "incidentOutgoingIsotropic", (6, 12, 12)), table)
    assert run_cli(capsys, "publish", table, "--name", "white", "--out", tmp_path / "assets")[0] == EXIT_OK
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", intensity=1.0,
                                 material=str(tmp_path / "assets" / "white" / "white.usda"))
    from pxr import Gf, Usd, UsdShade

    stage = Usd.Stage.Open(str(path))
    mat = UsdShade.Material(stage.GetPrimAtPath("/World/Looks/Measured"))
    mat.GetInput("usdBrdf:tint").Set(Gf.Vec3f(0.5, 1.0, 1.0))
    mat.GetInput("usdBrdf:scale").Set(0.8)
    mat.GetInput("usdBrdf:tangentRotation").Set(30.0)
    stage.GetRootLayer().Save()
    scene = load_scene(path, working_space=LIN)
    material = scene.materials[0]
    assert material.kind == "measured" and material.tangent_rotation == pytest.approx(np.radians(30.0))
    image = render_scene(Tracer(scene), RenderSettings(24, 24, 32, seed=2))
    centre = image[10:14, 10:14].reshape(-1, 3).mean(axis=0)
    assert np.allclose(centre, [0.4, 0.8, 0.8], rtol=0.02)


def test_the_tangent_rotation_turns_the_shading_frame():
    from usd_brdf.render.kernels import shade_hits

    positions = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    normals = np.tile([0.0, 0.0, 1.0], (1, 3, 1))
    out = [np.empty((1, 3)), np.empty((1, 3, 3)), np.empty((1, 3)), np.empty((1, 3)), np.empty(1, np.int32),
           np.empty((1, 2))]
    shade_hits(positions, normals, np.zeros((1, 3, 2)), np.array([[0, 0, 1.0]]), np.array([[1.0, 0, 0]]),
               np.zeros(1, np.int32), np.array([np.radians(90.0)]), np.zeros(1, np.int64), np.array([0.2]),
               np.array([0.2]), np.array([[0, 0, -1.0]]), *out)
    frame = out[1][0]
    assert np.allclose(frame[0], [0, 1, 0]) and np.allclose(frame[1], [-1, 0, 0]) and np.allclose(frame[2], [0, 0, 1])


def test_a_uv_texture_drives_diffuse_colour(tmp_path):
    import OpenImageIO as oiio

    pixels = np.zeros((1, 2, 3), np.uint8)
    pixels[0, 1] = 128                                     # right half mid grey, sRGB-encoded
    buf = oiio.ImageBuf(oiio.ImageSpec(2, 1, 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), pixels)
    buf.write(str(tmp_path / "halves.png"))
    path = _ground(tmp_path, '''
    def DistantLight "Sun"
    {
        float inputs:angle = 0
        float inputs:intensity = 3.14159265
        bool inputs:normalize = 1
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
''')
    text = path.read_text().replace('''        def Material "Ground"
        {
        }''', '''        def Material "Ground"
        {
            token outputs:surface.connect = </World/Looks/Ground/Preview.outputs:surface>
            def Shader "Preview"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor.connect = </World/Looks/Ground/Tex.outputs:rgb>
                color3f inputs:specularColor = (0, 0, 0)
                int inputs:useSpecularWorkflow = 1
                token outputs:surface
            }
            def Shader "Tex"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./halves.png@
                token inputs:wrapS = "clamp"
                token inputs:wrapT = "clamp"
                float2 inputs:st.connect = </World/Looks/Ground/Reader.outputs:result>
                float3 outputs:rgb
            }
            def Shader "Reader"
            {
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }
        }''')
    # st = (x + 0.5, z + 0.5): the camera's view of the ground, x in [-0.5, 0.5], spans u in [0, 1]
    text = text.replace("texCoord2f[] primvars:st = [(0, 0), (0, 1), (1, 1), (1, 0)]",
                        "texCoord2f[] primvars:st = [(-19.5, -19.5), (-19.5, 20.5), (20.5, 20.5), (20.5, -19.5)]")
    path.write_text(text)
    scene = load_scene(path, working_space=LIN)
    assert scene.materials[0].texture is not None
    texture = scene.materials[0].texture
    assert np.allclose(texture.lookup(np.array([[0.99, 0.5]])), 0.2158605, atol=1e-4)   # 128/255 decoded
    assert np.allclose(texture.lookup(np.array([[0.01, 0.5]])), 0.0, atol=1e-6)
    image = render_scene(Tracer(scene), RenderSettings(16, 16, 4, seed=1))
    # u runs along world +x, which is the image's x (the camera looks down -y with image-up -z)
    left, right = image[:, :3].mean(), image[:, 13:].mean()     # u < 0.25 and u > 0.75: no interpolation
    assert left < 1e-6 and right == pytest.approx(0.2158605, rel=1e-3)      # albedo 0.216 under E = pi
