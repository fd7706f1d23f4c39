"""``render --working-space``: a render in Linear Rec.709 matches Mitsuba 3's RGB render of
the same scene from the command line, with the built-in OCIO config (no custom one);
the working space, display and view are checked before the render starts, and a bad
one is a one-line error (exit 3) with nothing written."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, main
from usd_brdf.render import crossval
from tests.conftest import real_file

RES, SPP = 48, 32


@pytest.fixture(scope="module")
def xval(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("xval_ws")
    plain = crossval.plain_probe(real_file("hdri", "city.exr"), tmp / "city.exr")
    return crossval.write_usd(tmp / "xval.usda", plain), plain


def _exr(path):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    return buf.get_pixels(oiio.FLOAT)[:, :, :3].astype(np.float64), buf.spec().get_string_attribute("usdBrdf:colorSpace")


def test_linear_rec709_from_the_cli_matches_mitsuba(xval, tmp_path):
    """Camera rays only (the probe seen directly): Mitsuba renders the EXR's RGB as linear
    Rec.709; ours matches with --working-space, and the default ACEScg does not."""
    mi = pytest.importorskip("mitsuba")
    from tests.render.test_mitsuba import _variant

    variant = _variant(mi)
    scene, probe = xval
    theirs = np.array(mi.render(crossval.mitsuba_scene(probe, RES, RES, SPP, 0), seed=1, spp=SPP), dtype=np.float64)
    common = ["render", str(scene), "--res", str(RES), str(RES), "--spp", str(SPP), "--max-depth", "0"]
    assert main(common + ["--out", str(tmp_path / "rec709.exr"), "--working-space", "lin_rec709"]) == 0
    assert main(common + ["--out", str(tmp_path / "acescg.exr")]) == 0
    rec709, space = _exr(tmp_path / "rec709.exr")
    assert space == "Linear Rec.709 (sRGB)"                       # the alias resolved to the config's name
    acescg, default = _exr(tmp_path / "acescg.exr")
    assert default == "ACEScg"
    sky = theirs.mean(axis=2) > 0
    rel = [abs(rec709[sky][:, c].mean() - theirs[sky][:, c].mean()) / theirs[sky][:, c].mean() for c in range(3)]
    assert max(rel) <= 0.02, f"per-channel mean differences {rel} against Mitsuba {variant}"
    # The default render is the same light in ACEScg numbers (the same samples, converted),
    # which are not Mitsuba's: hence the flag.
    from usd_brdf.color.ocio import matrix

    m = matrix("Linear Rec.709 (sRGB)", "ACEScg")
    assert np.allclose(acescg, rec709 @ m.T, rtol=1e-3, atol=1e-6)
    assert np.max(np.abs(acescg - rec709)[sky] / np.maximum(rec709[sky], 1e-6)) > 0.05


@pytest.mark.parametrize("option, message", [
    (["--working-space", "Linear Rec709"], "has no colour space 'Linear Rec709'; linear ones: ACES2065-1, ACEScg"),
    (["--working-space", "sRGB - Texture"], "is not a linear colour space"),
    (["--display", "x.png", "--view", "ACES 1.0 - SDR Vidoe"], "has no view 'ACES 1.0 - SDR Vidoe'"),
    (["--display", "x.png", "--display-name", "sRGB"], "unknown display 'sRGB'"),
    (["--view", "ACES 1.0 - SDR Video"], "give --display PATH"),
])
def test_bad_spaces_displays_and_views_are_refused_before_rendering(xval, tmp_path, capsys, monkeypatch, option,
                                                                    message):
    scene, _ = xval
    out = tmp_path / "never.exr"

    def no_render(*args, **kwargs):
        raise AssertionError("the render started before the options were checked")

    monkeypatch.setattr("usd_brdf.render.files.render_file", no_render)
    code = main(["render", str(scene), "--out", str(out), "--res", "512", "512", "--spp", "1024", *option])
    assert code == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists() and not (tmp_path / "x.png").exists()
