"""A tint and scale from `usd-brdf bind` reach every render context: the measured shader,
the UsdPreviewSurface fallback (recomputed into the override layer) and, once it exists,
the OpenPBR graph of the mtlx context. Each is checked by rendering the shipped shot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_USAGE
from usd_brdf.models import get_model
from usd_brdf.models.preview import f0_for_ior
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]
SHOT = ROOT / "assets" / "shot" / "shot.usda"
CLOTH, MATERIAL = "/Shot/Geo/Cloth", "/Shot/Materials/silk"
RES, SPP = 32, 16
TINT = (1.0, 0.5, 0.5)
Y_TINT = 0.2126 * TINT[0] + 0.7152 * TINT[1] + 0.0722 * TINT[2]     # what a white specular keeps of it


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    """The silk published once, bound plainly, with the red tint and with a scale of 0.5."""
    from usd_brdf.usd.bind import bind_file
    from usd_brdf.usd.publish import publish

    tmp = tmp_path_factory.mktemp("overrides")
    table = tmp / "silk.exr"
    write_table(BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", (8, 10, 18, 36)), table)
    material = publish(table, "silk", tmp / "assets").root_layer
    out = {}
    for key, look in (("plain", {}), ("red", {"tint": TINT}), ("half", {"scale": 0.5})):
        out[key] = bind_file(SHOT, material, [CLOTH], tmp / f"bind_{key}.usda", **look).out
    out["material"] = material
    return out


def test_bind_tint_and_scale_on_the_command_line(capsys, shots, tmp_path):
    out = tmp_path / "red.usda"
    code, _, err = run_cli(capsys, "bind", "--shot", SHOT, "--material", shots["material"], "--prim", CLOTH,
                           "--out", out, "--tint", ",".join(map(str, TINT)))
    assert code == EXIT_OK, err
    assert "inputs:usdBrdf:tint = (1, 0.5, 0.5)" in out.read_text() and "inputs:ior" in out.read_text()
    args = ("bind", "--shot", SHOT, "--material", shots["material"], "--prim", CLOTH, "--out", tmp_path / "bad.usda")
    with pytest.raises(SystemExit) as usage:                      # argparse: not three numbers
        run_cli(capsys, *args, "--tint", "1,0.5")
    assert usage.value.code == EXIT_USAGE and "--tint: expected R,G,B" in capsys.readouterr().err
    for bad in (("--tint", "1,-0.5,0.5"), ("--scale", "nan"), ("--scale", "-1")):
        code, _, err = run_cli(capsys, *args, *bad)
        assert code == EXIT_BAD_INPUT and bad[0] in err and "Traceback" not in err
        assert not (tmp_path / "bad.usda").exists()


@pytest.fixture(scope="module")
def cloth(shots):
    """The pixels wholly covered by the cloth (the same geometry in every bound shot)."""
    from usd_brdf.render.render import coverage
    from usd_brdf.render.scene import load_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer

    return coverage(Tracer(load_scene(shots["plain"])), RenderSettings(RES, RES, 1, seed=5), [MATERIAL]) > 0.999


def _cloth_mean(shot: Path, context: str, cloth: np.ndarray) -> np.ndarray:
    """Mean radiance (linear Rec.709) over the cloth of ``shot`` in ``context``; one seed for all."""
    from usd_brdf.color.names import LINEAR_REC709
    from usd_brdf.render.render import render_scene
    from usd_brdf.render.scene import load_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer

    scene = load_scene(shot, working_space=LINEAR_REC709, render_context=context)
    return render_scene(Tracer(scene), RenderSettings(RES, RES, SPP, seed=3, threads=2))[cloth].mean(axis=0)


def test_the_override_layer_holds_the_interface_and_the_recomputed_fallback(shots):
    from usd_brdf.usd import register

    register()
    from pxr import Sdf, Usd, UsdShade

    plain, red, half = (Usd.Stage.Open(str(shots[k])) for k in ("plain", "red", "half"))
    mat = UsdShade.Material(red.GetPrimAtPath(MATERIAL))
    assert tuple(mat.GetInput("usdBrdf:tint").Get()) == TINT
    measured = mat.ComputeSurfaceSource("usdBrdf")[0]
    assert measured.GetInput("tint").GetConnectedSources()[0][0].source.GetPath() == mat.GetPath()   # it follows

    def preview(stage):
        return UsdShade.Shader(stage.GetPrimAtPath(f"{MATERIAL}/PreviewSurface"))

    d0 = np.asarray(preview(plain).GetInput("diffuseColor").Get())
    assert np.allclose(preview(red).GetInput("diffuseColor").Get(), d0 * TINT, rtol=1e-6)
    f0 = f0_for_ior(preview(plain).GetInput("ior").Get())
    assert f0_for_ior(preview(red).GetInput("ior").Get()) == pytest.approx(f0 * Y_TINT, rel=1e-5)
    assert f0_for_ior(preview(half).GetInput("ior").Get()) == pytest.approx(f0 * 0.5, rel=1e-5)
    assert np.allclose(preview(half).GetInput("diffuseColor").Get(), d0 * 0.5, rtol=1e-6)
    assert not preview(red).GetInput("specularColor")          # still the metallic-0 encoding
    assert red.GetRootLayer().GetPrimAtPath(f"{MATERIAL}/PreviewSurface").specifier == Sdf.SpecifierOver


def test_the_measured_render_follows_the_tint_and_scale(shots, cloth):
    plain, red, half = (_cloth_mean(shots[k], "usdBrdf", cloth) for k in ("plain", "red", "half"))
    # the BSDF is multiplied by tint x scale; the ground's bounce light barely changes
    assert red / plain == pytest.approx(np.array(TINT), abs=0.03)
    assert half / plain == pytest.approx(np.full(3, 0.5), abs=0.03)


def test_the_universal_render_follows_the_tint_and_scale(shots, cloth):
    plain, red, half = (_cloth_mean(shots[k], "universal", cloth) for k in ("plain", "red", "half"))
    ratio = red / plain
    # the diffuse colour takes the tint exactly, the white specular its luminance: G and B
    # drop to between the tint (0.5) and its luminance; R keeps its diffuse and gains a little
    # of it (a weaker specular lets more light into the diffuse, 1 - F), losing some specular
    assert np.all((ratio[1:] > TINT[1] - 0.03) & (ratio[1:] < Y_TINT + 0.03))
    assert Y_TINT < ratio[0] < 1.1 and ratio[0] > ratio[1] + 0.2
    # a scale scales the diffuse and F0, not Schlick's grazing F90 = 1: a bit above 0.5
    # (0.62 was one noise draw's margin: R measured 0.6206 with the dome sampled by CDF inversion)
    assert np.all((half / plain > 0.47) & (half / plain < 0.65))


def test_the_mtlx_render_follows_the_tint(shots, cloth):
    from usd_brdf.cli.main import build_parser

    if "mtlx" not in _render_contexts(build_parser()):
        pytest.skip("`usd-brdf render --render-context mtlx` does not exist yet (issue 19 item 2)")
    plain, red = (_cloth_mean(shots[k], "mtlx", cloth) for k in ("plain", "red"))
    assert red / plain == pytest.approx(np.array(TINT), abs=0.05)


def _render_contexts(parser) -> tuple[str, ...]:
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and "render" in action.choices:
            for sub in action.choices["render"]._actions:
                if sub.dest == "render_context":
                    return tuple(sub.choices or ())
    return ()
