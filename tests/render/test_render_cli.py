"""usd-brdf render: the EXR (beauty, AOV layers, metadata), the display PNG, and refusals."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK
from usd_brdf.render import crossval
from tests.conftest import run_cli, real_file


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("scene")
    return crossval.write_usd(tmp / "xval.usda", real_file("hdri", "city.exr"))


def test_render_writes_a_linear_exr_with_metadata_aovs_and_a_display_png(capsys, tmp_path, scene):
    import OpenImageIO as oiio

    out, png = tmp_path / "r" / "beauty.exr", tmp_path / "r" / "beauty.png"
    code, text, err = run_cli(capsys, "render", scene, "--out", out, "--res", "40", "30", "--spp", "8",
                              "--seed", "3", "--display", png, "--aov", "albedo,normal,depth",
                              "--model", f"{crossval.SPHERE_MATERIAL}=rough_gold",
                              "--model", f"{crossval.PLANE_MATERIAL}=lambert")
    assert code == EXIT_OK, err
    assert "40x30, 8 spp, seed 3, ACEScg" in text
    buf = oiio.ImageBuf(str(out))
    spec = buf.spec()
    assert (spec.width, spec.height) == (40, 30)
    names = list(spec.channelnames)                 # EXR orders channels by name
    assert sorted(names) == sorted(["R", "G", "B", "albedo.R", "albedo.G", "albedo.B", "N.X", "N.Y", "N.Z",
                                    "depth.Z"])
    assert spec.get_string_attribute("usdBrdf:colorSpace") == "ACEScg"
    assert spec.get_string_attribute("oiio:ColorSpace") in ("ACEScg", "lin_ap1_scene")   # OIIO's interop name
    assert spec.get_int_attribute("usdBrdf:spp") == 8 and spec.get_int_attribute("usdBrdf:seed") == 3
    assert spec.get_string_attribute("usdBrdf:ocioConfig").startswith("ocio://")
    assert len(spec.get_string_attribute("usdBrdf:sceneDigest")) == 64
    pixels = buf.get_pixels(oiio.FLOAT)
    channel = {name: k for k, name in enumerate(names)}
    beauty = pixels[..., [channel[c] for c in "RGB"]]
    assert np.all(np.isfinite(pixels)) and beauty.mean() > 0.05
    normals = pixels[..., [channel[f"N.{c}"] for c in "XYZ"]]
    hit = pixels[..., channel["depth.Z"]] > 0
    lengths = np.linalg.norm(normals[hit], axis=-1)     # averaged over the pixel: < 1 only at silhouettes
    assert hit.mean() > 0.5 and np.median(lengths) > 0.99 and lengths.max() < 1.0 + 1e-5
    shown = oiio.ImageBuf(str(png))
    assert shown.spec().format == oiio.UINT8 and shown.spec().nchannels == 3
    assert sorted(p.name for p in out.parent.iterdir()) == ["beauty.exr", "beauty.png"]


def test_the_same_seed_writes_the_same_pixels(capsys, tmp_path, scene):
    import OpenImageIO as oiio

    for name in ("a", "b"):
        assert run_cli(capsys, "render", scene, "--out", tmp_path / f"{name}.exr", "--res", "16", "16",
                       "--spp", "4")[0] == EXIT_OK
    a = oiio.ImageBuf(str(tmp_path / "a.exr")).get_pixels(oiio.FLOAT)
    b = oiio.ImageBuf(str(tmp_path / "b.exr")).get_pixels(oiio.FLOAT)
    assert np.array_equal(a, b)


def test_the_numpy_reference_kernel_writes_the_same_pixels_to_float_rounding(capsys, tmp_path, scene):
    import OpenImageIO as oiio

    for kernel in ("numba", "numpy"):
        assert run_cli(capsys, "render", scene, "--out", tmp_path / f"{kernel}.exr", "--res", "16", "12",
                       "--spp", "4", "--kernel", kernel)[0] == EXIT_OK
    a = oiio.ImageBuf(str(tmp_path / "numba.exr")).get_pixels(oiio.FLOAT)
    b = oiio.ImageBuf(str(tmp_path / "numpy.exr")).get_pixels(oiio.FLOAT)
    assert a.max() > 0.0
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6 * float(b.max()))


@pytest.mark.parametrize("args, message", [
    (["--res", "0", "10"], "--res: expected 1..16384"),
    (["--spp", "0"], "--spp: expected >= 1"),
    (["--aov", "albedo,motion"], "--aov: unknown motion"),
    (["--model", "nonsense"], "--model: expected MATERIAL_PATH=MODEL"),
    (["--model", "/World/Looks/Gold=velvet"], "unknown model 'velvet'"),
    (["--camera", "/World/Nope"], "--camera /World/Nope: no such UsdGeom.Camera"),
    (["--display", "x.png", "--view", "ACES 1.0 - SDR Vidoe"],
     "display 'sRGB - Display' has no view 'ACES 1.0 - SDR Vidoe'"),
    (["--display", "x.png", "--display-name", "sRGB"], "unknown display 'sRGB'"),
])
def test_bad_arguments_are_one_line_errors(capsys, tmp_path, scene, args, message):
    out = tmp_path / "x.exr"
    code, _, err = run_cli(capsys, "render", scene, "--out", out, "--res", "8", "8", "--spp", "1", *args)
    assert code == EXIT_BAD_INPUT and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_scenes_are_one_line_errors(capsys, tmp_path):
    out = tmp_path / "x.exr"
    code, _, err = run_cli(capsys, "render", tmp_path / "missing.usda", "--out", out)
    assert code == EXIT_BAD_INPUT and "missing.usda: not found" in err
    (tmp_path / "nocam.usda").write_text('#usda 1.0\ndef Xform "World"\n{\n}\n')
    code, _, err = run_cli(capsys, "render", tmp_path / "nocam.usda", "--out", out)
    assert code == EXIT_BAD_INPUT and "no UsdGeom.Camera" in err
    (tmp_path / "broken.usda").write_text('#usda 1.0\ndef Xform "World" {\n')
    code, _, err = run_cli(capsys, "render", tmp_path / "broken.usda", "--out", out)
    assert code == EXIT_BAD_INPUT and "broken.usda" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
