"""Blender (the ``bpy`` 4.5 wheel) as the reference USD client of the UsdPreviewSurface fallback.

The published silk, bound into the shipped shot, is imported with Blender's USD importer
and rendered with Cycles under the same dome, camera and resolution as
``usd-brdf render --render-context universal``. Both images are Linear Rec.709 (Blender's
scene-linear space; ours rendered with ``working_space`` Linear Rec.709), shown through
the same OCIO display/view, and compared with FLIP over the cloth. ``bpy`` pins numpy < 2,
so it lives in its own venv (``.venv-blender``, made by ``.ci/run``) and runs by
subprocess (tools/blender_render.py); the tests skip without it.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.models import get_model
from usd_brdf.models.preview import f0_for_ior
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table

ROOT = Path(__file__).resolve().parents[2]
SHOT = ROOT / "assets" / "shot" / "shot.usda"
TOOL = ROOT / "tools" / "blender_render.py"
CLOTH, MATERIAL = "/Shot/Geo/Cloth", "/Shot/Materials/silk"
RES, SPP, BLENDER_SPP = 64, 64, 256
FLIP_TARGET = 0.1


def _blender_python() -> str | None:
    python = os.environ.get("USD_BRDF_BLENDER_PYTHON") or str(ROOT / ".venv-blender" / "bin" / "python")
    if not Path(python).exists():
        return None
    ok = subprocess.run([python, "-c", "import bpy"], capture_output=True, timeout=120).returncode == 0
    return python if ok else None


BLENDER = _blender_python()
pytestmark = pytest.mark.skipif(BLENDER is None, reason="no bpy: Blender's Python (.venv-blender, made by .ci/run; "
                                                        "or $USD_BRDF_BLENDER_PYTHON) is not installed")


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    from usd_brdf.usd.bind import bind_file
    from usd_brdf.usd.publish import publish

    tmp = tmp_path_factory.mktemp("blender")
    table = tmp / "silk.exr"
    write_table(BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", (8, 10, 18, 36)), table)
    material = publish(table, "silk", tmp / "assets").root_layer
    return bind_file(SHOT, material, [CLOTH], tmp / "silk_bind.usda").out


def _blender(shot: Path, out: Path, spp: int, distribution: str = "importer") -> dict:
    run = subprocess.run([BLENDER, str(TOOL), str(shot), "--out", str(out), "--res", str(RES), str(RES),
                          "--spp", str(spp), "--threads", "2", "--distribution", distribution],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def ours(shot):
    """usd-brdf's universal render (Linear Rec.709) and the cloth's pixels."""
    from usd_brdf.color.names import LINEAR_REC709
    from usd_brdf.render.render import coverage, render_scene
    from usd_brdf.render.scene import load_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer
    from scipy.ndimage import binary_erosion

    tracer = Tracer(load_scene(shot, working_space=LINEAR_REC709, render_context="universal"))
    image = render_scene(tracer, RenderSettings(RES, RES, SPP, seed=0, threads=2))
    cloth = binary_erosion(coverage(tracer, RenderSettings(RES, RES, 1, seed=5), [MATERIAL]) > 0.999, iterations=1)
    return image, cloth


def _read(path: Path) -> np.ndarray:
    from usd_brdf.errors import SceneError
    from usd_brdf.imageio import read_rgb

    return read_rgb(path, "Blender's render", SceneError)[0][..., :3].astype(np.float32)


def _flip(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    from usd_brdf.color.names import LINEAR_REC709
    from usd_brdf.color.ocio import display_view
    from usd_brdf.compare.metrics import flip_map

    return float(flip_map(display_view(a, LINEAR_REC709), display_view(b, LINEAR_REC709))[mask].mean())


def test_blender_reads_the_fallback_as_the_spec_means_it(shot, tmp_path):
    from usd_brdf.usd import register

    register()
    from pxr import Usd, UsdShade

    info = _blender(shot, tmp_path / "b.exr", 1)
    principled = info["materials"]["silk"]
    stage = Usd.Stage.Open(str(shot))
    preview = UsdShade.Shader(stage.GetPrimAtPath(f"{MATERIAL}/PreviewSurface"))
    assert np.allclose(principled["Base Color"][:3], preview.GetInput("diffuseColor").Get(), atol=1e-6)
    assert principled["IOR"] == pytest.approx(preview.GetInput("ior").Get(), rel=1e-6)
    assert f0_for_ior(principled["IOR"]) > 0.1                   # the silk's specular is strong
    assert principled["Metallic"] == 0.0 and principled["Roughness"] == pytest.approx(
        preview.GetInput("roughness").Get(), rel=1e-6)
    assert principled["Specular Tint"][:3] == [1.0, 1.0, 1.0]    # nothing on Specular Tint any more
    assert principled["Specular IOR Level"] == 0.5               # Blender's neutral: F0 from the IOR as authored
    assert info["world"]["images"] and Path(info["world"]["images"][0]).name == "courtyard.exr"


def test_blender_renders_the_fallback_like_usd_brdf(shot, ours, tmp_path):
    image, cloth = ours
    assert cloth.sum() > 0.2 * RES * RES
    # The spec's lobe (single-scattering GGX): the FLIP target.
    _blender(shot, tmp_path / "ggx.exr", BLENDER_SPP, "GGX")
    spec = _read(tmp_path / "ggx.exr")
    flip_spec = _flip(image, spec, cloth)
    # As the importer leaves it (Multiscatter GGX): brighter by the multiple scattering.
    _blender(shot, tmp_path / "default.exr", SPP)
    default = _read(tmp_path / "default.exr")
    flip_default = _flip(image, default, cloth)
    ratio_spec = image[cloth].mean(axis=0) / spec[cloth].mean(axis=0)
    ratio_default = image[cloth].mean(axis=0) / default[cloth].mean(axis=0)
    print(f"FLIP over the cloth, usd-brdf universal vs Blender: {flip_spec:.3f} (GGX), {flip_default:.3f} "
          f"(importer's Multiscatter GGX); mean ratio {np.round(ratio_spec, 3)}, {np.round(ratio_default, 3)}")
    assert flip_spec <= FLIP_TARGET
    assert np.all(np.abs(ratio_spec - 1.0) < 0.06)
    # the importer's default: within the multiple scattering's energy, never the 18-28x of specularColor
    assert np.all((ratio_default > 0.85) & (ratio_default < 1.0)) and flip_default < 0.2
    background = ~cloth
    assert np.median(np.abs(np.log((spec[background] + 1e-3) / (image[background] + 1e-3)))) < 0.25   # same dome
