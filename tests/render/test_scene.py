"""Loading USD stages for rendering: meshes, transforms, instances, normals, UVs and
tangents, cameras, lights, materials by render context, unsupported prims."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from usd_brdf.render.scene import SceneError, load_scene

HEADER = '#usda 1.0\n(\n    defaultPrim = "World"\n    upAxis = "Y"\n    metersPerUnit = 1\n)\n'


def _load(tmp_path, body, name="s.usda", **kwargs):
    path = tmp_path / name
    path.write_text(HEADER + body)
    return load_scene(path, working_space="Linear Rec.709 (sRGB)", **kwargs)


QUAD_AND_PENTAGON = '''
        int[] faceVertexCounts = [4, 5]
        int[] faceVertexIndices = [0, 1, 2, 3, 4, 5, 6, 7, 8]
        point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0), (2,0,0), (3,0,0), (3.5,1,0), (2.5,2,0), (1.8,1,0)]
'''


def test_polygons_are_fan_triangulated_and_transformed(tmp_path):
    scene = _load(tmp_path, f'''def Xform "World" {{
  
        double3 xformOp:translate = (0, 0, 5)
    float3 xformOp:scale = (2, 1, 1)
  
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    def Mesh "M" {{ {QUAD_AND_PENTAGON}
        uniform token subdivisionScheme = "none"
    }}
}}''')
    assert scene.n_triangles == 2 + 3
    lo, hi = scene.bounds()
    assert np.allclose(lo, [0, 0, 5]) and np.allclose(hi, [7, 2, 5])
    assert np.allclose(np.abs(scene.geometric_normals()[:, 2]), 1.0)
    assert np.allclose(scene.normals[..., 2], 1.0)             # flat: the face normal, +Z for CCW winding


def test_left_handed_orientation_flips_the_winding(tmp_path):
    body = '''def Xform "World" {{
    def Mesh "M" {{
        uniform token orientation = "{o}"
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    }}
}}'''
    right = _load(tmp_path, body.format(o="rightHanded"), "r.usda")
    left = _load(tmp_path, body.format(o="leftHanded"), "l.usda")
    assert right.geometric_normals()[0, 2] == pytest.approx(1.0)
    assert left.geometric_normals()[0, 2] == pytest.approx(-1.0)


def test_instances_are_flattened(tmp_path):
    instance = """
    def Xform "{name}" (
        instanceable = true
        prepend references = </World/Proto>
    )
    {{
        double3 xformOp:translate = ({x}, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
"""
    scene = _load(tmp_path, 'def Xform "World"\n{\n    class Xform "Proto"\n    {\n        def Mesh "M"\n        {\n'
                  + QUAD_AND_PENTAGON + "        }\n    }\n" + instance.format(name="A", x=10)
                  + instance.format(name="B", x=20) + "}\n")
    assert scene.n_triangles == 10
    assert np.allclose(sorted({float(x) for x in scene.positions[:, 0, 0]}), [10, 12, 20, 22])


def test_authored_normals_uvs_and_tangents(tmp_path):
    scene = _load(tmp_path, '''def Xform "World" {
    def Mesh "M" {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]
        normal3f[] primvars:normals = [(0,0,1), (0.6,0,0.8)] (interpolation = "faceVarying")
        int[] primvars:normals:indices = [0, 1, 1, 0]
        texCoord2f[] primvars:st = [(0,0), (0,1), (1,1), (1,0)] (interpolation = "faceVarying")
    }
}''')
    # corner normals follow the indices; st is rotated 90 degrees, so dP/du is +Y
    assert np.allclose(scene.normals[0], [[0, 0, 1], [0.6, 0, 0.8], [0.6, 0, 0.8]])
    assert np.allclose(scene.uvs[0], [[0, 0], [0, 1], [1, 1]])
    assert np.allclose(scene.tangents, [[0, 1, 0], [0, 1, 0]], atol=1e-12)
    authored = _load(tmp_path, '''def Xform "World" {
    def Mesh "M" {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
        vector3f[] primvars:tangents = [(1,1,0)] (interpolation = "constant")
    }
}''', "t.usda")
    assert np.allclose(authored.tangents[0] / np.linalg.norm(authored.tangents[0]), [2 ** -0.5, 2 ** -0.5, 0])


def test_smooth_normals_without_authored_ones(tmp_path):
    scene = _load(tmp_path, '''def Xform "World" {
    def Mesh "M" {
        int[] faceVertexCounts = [3, 3]
        int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,1), (-1,0,0)]
    }
}''')
    shared = scene.normals[0, 0]                     # vertex 0 is in both faces: averaged
    assert np.allclose(shared, scene.normals[1, 0]) and np.linalg.norm(shared) == pytest.approx(1.0)


def test_camera_parameters(tmp_path):
    scene = _load(tmp_path, '''def Xform "World" {
    def Camera "Cam" {
        float focalLength = 50
        float horizontalAperture = 36
        float2 clippingRange = (0.5, 200)
      
        double3 xformOp:translate = (1, 2, 3)
      
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}''')
    cam = scene.camera
    assert cam.horizontal_fov_deg() == pytest.approx(39.5978, abs=1e-3)
    o, d, far = cam.rays(np.array([50.0]), np.array([25.0]), 100, 50)
    assert np.allclose(d, [[0, 0, -1]]) and np.allclose(o, [[1, 2, 2.5]]) and far[0] == pytest.approx(199.5)
    with pytest.raises(SceneError, match="--camera /World/Nope"):
        _load(tmp_path, '''def Xform "World" {
}''', "c.usda", camera="/World/Nope")


def test_lights_of_every_type(tmp_path):
    scene = _load(tmp_path, '''def Xform "World" {
    def DistantLight "Sun" {
        float inputs:angle = 1.0
        float inputs:intensity = 3
        bool inputs:normalize = 1
      
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
    def DistantLight "Delta" {
        float inputs:angle = 0
        float inputs:intensity = 2
        float inputs:exposure = 1
    }
    def SphereLight "Bulb" {
        float inputs:radius = 0.5
        float inputs:intensity = 4
      
        double3 xformOp:translate = (0, 3, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def RectLight "Panel" {
        float inputs:width = 2
        float inputs:height = 1
        bool inputs:normalize = 1
      
        float inputs:intensity = 6
    }
    def DomeLight "Dome" {
        color3f inputs:color = (0.5, 0.25, 1)
    }
}''')
    sun, delta, bulb, panel, dome = scene.lights
    assert np.allclose(sun.direction, [0, 1, 0], atol=1e-9)          # the prim's +Z, rotated up
    cos_max = np.cos(np.radians(0.5))
    assert np.allclose(sun.radiance * 2 * np.pi * (1 - cos_max), 3.0)  # normalized: the irradiance it gives
    assert delta.delta and np.allclose(delta.radiance, 4.0)           # intensity 2, exposure 1
    assert bulb.radius == pytest.approx(0.5) and np.allclose(bulb.center, [0, 3, 0])
    assert panel.area == pytest.approx(2.0) and np.allclose(panel.radiance, 3.0)
    assert np.allclose(panel.emit_normal, [0, 0, -1])
    assert np.allclose(dome.environment.eval(np.array([[0.0, 1.0, 0.0]])), [[0.5, 0.25, 1.0]])


def test_dome_orientation_follows_its_transform(tmp_path):
    """A probe bright at longitude +90 deg (+X) seen from +X unrotated, from -Z after 90 deg about Y."""
    import OpenImageIO as oiio

    image = np.zeros((8, 16, 3), np.float32)
    image[3:5, 4] = 10.0                         # column 4 of 16: u = 0.28, longitude ~ +90 deg (+X)
    buf = oiio.ImageBuf(oiio.ImageSpec(16, 8, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), image)
    buf.write(str(tmp_path / "probe.exr"))
    for angle, bright in ((0, [1, 0, 0]), (90, [0, 0, -1])):
        scene = _load(tmp_path, f'''def Xform "World" {{
    def DomeLight "Dome" {{
            asset inputs:texture:file = @./probe.exr@
          
        float3 xformOp:rotateXYZ = (0, {angle}, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }}
}}''',
                      f"d{angle}.usda")
        env = scene.lights[0].environment
        assert env.eval(np.array([bright], float))[0, 0] > 4.0
        assert env.eval(np.array([[-b for b in bright]], float))[0, 0] == 0.0


def test_unsupported_prims_warn_once_per_type_and_hidden_prims_are_skipped(tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        scene = _load(tmp_path, f'''def Xform "World" {{
        def Points "P1" {{
            point3f[] points = [(0,0,0)]
        }}
        def Points "P2" {{
            point3f[] points = [(0,0,0)]
        }}
        def BasisCurves "C" {{
        }}
        def Mesh "Hidden" {{ token visibility = "invisible" {QUAD_AND_PENTAGON}
}}
        def Mesh "Guide" {{ uniform token purpose = "guide" {QUAD_AND_PENTAGON}
}}
    }}''')
    assert scene.n_triangles == 0
    assert len(scene.warnings) == 2
    assert any("Points prims are not rendered (first: /World/P1)" in w for w in scene.warnings)
    assert sum("Points" in r.message for r in caplog.records) == 1


def test_broken_mesh_topology_is_an_error(tmp_path):
    with pytest.raises(SceneError, match="faceVertexCounts sum to 4"):
        _load(tmp_path, '''def Xform "World" {
    def Mesh "M" {
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2]
            point3f[] points = [(0,0,0), (1,0,0), (1,1,0)]
    }
}''')


def test_a_table_read_from_a_usdz_leaves_no_temporary_folder_behind(tmp_path, monkeypatch):
    import tempfile

    from usd_brdf.models import Lambert
    from usd_brdf.table import BrdfTable
    from usd_brdf.table.formats import write_table
    from usd_brdf.usd.publish import publish
    from tests.render import scenes

    table = tmp_path / "white.exr"
    write_table(BrdfTable.from_model(Lambert(albedo=1.0), "incidentOutgoingIsotropic", (6, 12, 12)), table)
    publish(table, "white", tmp_path / "assets", usdz=True)
    usdz = next((tmp_path / "assets").rglob("*.usdz"))
    path = scenes.sphere_in_dome(tmp_path / "scene.usda", material=str(usdz))
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))      # this test's own temporary folder, counted alone
    before = sorted(temp.iterdir())
    scene = load_scene(path, working_space="Linear Rec.709 (sRGB)")
    load_scene(path, working_space="Linear Rec.709 (sRGB)")
    assert [m.kind for m in scene.materials] == ["measured"]     # the table was read, out of the package
    assert sorted(temp.iterdir()) == before == []


def test_the_scene_error_is_the_errors_module_s():
    from usd_brdf import errors
    from usd_brdf.render import scene, texture

    assert scene.SceneError is texture.SceneError is errors.SceneError and issubclass(SceneError, errors.UsdBrdfError)
