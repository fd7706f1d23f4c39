"""usd-brdf compare: verdicts and exit codes, exposure, colour spaces, bad input, the report."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from usd_brdf.cli import ExitCode
from tests.conftest import SHIPPED_PROBE, run_cli

LIN = "Linear Rec.709 (sRGB)"


def _exr(path, pixels, colorspace=None):
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.FLOAT)
    if colorspace:
        spec.attribute("usdBrdf:colorSpace", colorspace)
    buf = oiio.ImageBuf(spec)
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, np.float32))
    assert buf.write(str(path))
    return path


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    """A 'render': a crop of a real probe, linear Rec.709, 320 x 200."""
    from usd_brdf.render.scene import read_latlong

    probe = SHIPPED_PROBE
    pixels = read_latlong(str(probe))[150:350, 300:620] * 0.5
    folder = tmp_path_factory.mktemp("frames")
    return folder, pixels, _exr(folder / "cg.exr", pixels, LIN)


def test_a_render_compared_with_itself_passes(capsys, tmp_path, frame):
    _, _, cg = frame
    code, out, err = run_cli(capsys, "compare", "--cg", cg, "--photo", cg, "--out", tmp_path / "r",
                             "--roi", "centre=100,50,120,100")
    assert code == 0, err
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["verdict"] == "pass"
    for region in ("frame", "centre"):
        m = report["regions"][region]["metrics"]
        assert m["flip_mean"] == 0.0 and m["de2000_mean"] == 0.0 and m["luminance"] == 0.0
    assert report["inputs"]["cg"]["sha256"] == report["inputs"]["photo"]["sha256"]
    assert report["inputs"]["cg"]["colorspace"] == LIN and report["working_space"] == "ACEScg"
    assert report["ocio_config"].startswith("ocio://")
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == [".usd-brdf-output", "cg.png", "flip.png", "photo.png",
                                                                   "report.html", "report.json", "side_by_side.png"]
    assert "PASS: wrote" in out


def test_an_exposure_shifted_copy_warns_or_fails_as_its_thresholds_say(capsys, tmp_path, frame):
    folder, pixels, cg = frame
    photo = _exr(tmp_path / "photo.exr", pixels * 1.3, LIN)            # the photo is 0.38 stops brighter
    lenient = tmp_path / "lenient.toml"
    lenient.write_text("[thresholds]\nluminance = { warn = 0.1, fail = 0.5 }\nflip_mean = { warn = 0.5, fail = 0.9 }\n"
                       "flip_p95 = { warn = 0.9, fail = 0.95 }\nde2000_mean = { warn = 50, fail = 60 }\n"
                       "de2000_p95 = { warn = 50, fail = 60 }\n")
    code, out, _ = run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", tmp_path / "a",
                           "--thresholds", lenient)
    assert code == ExitCode.WARN and "luminance -23.08%" in out                      # 1/1.3 - 1
    code, out, _ = run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", tmp_path / "b")
    assert code == ExitCode.FAIL                                                  # the default thresholds fail it
    code, out, _ = run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", tmp_path / "c",
                           "--exposure-match", "frame")
    report = json.loads((tmp_path / "c" / "report.json").read_text())
    assert code == 0 and report["exposure_match"]["stops"] == pytest.approx(np.log2(1.3), abs=1e-4)
    assert abs(report["regions"]["frame"]["metrics"]["luminance"]) < 1e-5


def test_an_8_bit_srgb_photo_is_decoded(capsys, tmp_path, frame):
    import OpenImageIO as oiio

    _, pixels, cg = frame
    encoded = np.where(pixels <= 0.0031308, pixels * 12.92, 1.055 * np.maximum(pixels, 0) ** (1 / 2.4) - 0.055)
    buf = oiio.ImageBuf(oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), np.round(np.clip(encoded, 0, 1) * 255).astype(np.uint8))
    buf.write(str(tmp_path / "photo.png"))
    clipped = _exr(tmp_path / "cg.exr", np.clip(pixels, 0, 1), LIN)   # what an 8-bit camera file can hold
    code, out, err = run_cli(capsys, "compare", "--cg", clipped, "--photo", tmp_path / "photo.png",
                             "--out", tmp_path / "r")
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["inputs"]["photo"]["colorspace"] == "sRGB Encoded Rec.709 (sRGB)"
    assert code == 0, out + err
    assert report["regions"]["frame"]["metrics"]["de2000_mean"] < 0.5     # 8-bit quantisation only


def test_bad_inputs_exit_3_and_leave_no_report(capsys, tmp_path, frame):
    folder, pixels, cg = frame
    truncated = tmp_path / "truncated.exr"
    data = cg.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    small = _exr(tmp_path / "small.exr", pixels[:100, :100], LIN)
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text("[thresholds]\nflip_mean = { warn = 0.5, fail = 0.1 }\n")
    cases = [
        (["--cg", truncated, "--photo", cg], "truncated.exr: CG render is corrupt or truncated"),
        (["--cg", cg, "--photo", small], "sizes differ: " + str(cg) + " is 320x200, " + str(small) + " is 100x100"),
        (["--cg", cg, "--photo", tmp_path / "missing.png"], "missing.png: photograph not found"),
        (["--cg", cg, "--photo", cg, "--roi", "face=300,150,100,100"], "--roi face: 300,150,100,100 does not fit"),
        (["--cg", cg, "--photo", cg, "--roi", "face"], "--roi: expected NAME=x,y,w,h"),
        (["--cg", cg, "--photo", cg, "--thresholds", bad_toml], "expected 0 <= warn <= fail"),
        (["--cg", cg, "--photo", cg, "--exposure-match", "face"], "--exposure-match: no region 'face'"),
        (["--cg", cg, "--photo", cg, "--cg-colorspace", "Nope"], "unknown colour space 'Nope'"),
        (["--cg", cg, "--photo", cg, "--view", "Nope"], "has no view 'Nope'"),
    ]
    for args, message in cases:
        out_dir = tmp_path / "report"
        code, _, err = run_cli(capsys, "compare", *args, "--out", out_dir)
        assert code == 3 and message in err and len(err.strip().splitlines()) == 1, (args, err)
        assert not out_dir.exists()
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".report")]


def test_a_second_run_replaces_the_report_whole(capsys, tmp_path, frame):
    _, _, cg = frame
    out = tmp_path / "r"
    assert run_cli(capsys, "compare", "--cg", cg, "--photo", cg, "--out", out)[0] == 0
    (out / "stale.txt").write_text("from an older report")
    assert run_cli(capsys, "compare", "--cg", cg, "--photo", cg, "--out", out)[0] == 0
    assert not (out / "stale.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (CI installs it)")
def test_the_html_report_opens_without_errors_and_its_images_load(capsys, tmp_path, frame):
    folder, pixels, cg = frame
    photo = _exr(tmp_path / "photo.exr", pixels * 1.1, LIN)
    run_cli(capsys, "compare", "--cg", cg, "--photo", photo, "--out", tmp_path / "r", "--roi", "c=10,10,50,50")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page()
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.route("**/*", lambda route: route.abort() if not route.request.url.startswith(("file:", "data:"))
                   else route.continue_())
        page.goto((tmp_path / "r" / "report.html").as_uri())
        page.wait_for_load_state("load")
        loaded = page.eval_on_selector_all("img", "els => els.map(e => e.complete && e.naturalWidth > 0)")
        page.eval_on_selector("#wipe-slider", "e => { e.value = 20; e.dispatchEvent(new Event('input')); }")
        clip = page.eval_on_selector("#wipe-top", "e => e.style.clipPath")
        verdict = page.inner_text("#verdict")
        rows = page.eval_on_selector_all("#metrics tr", "rows => rows.length")
        browser.close()
    assert errors == []
    assert len(loaded) == 5 and all(loaded)
    assert clip == "inset(0px 80% 0px 0px)" or clip == "inset(0 80% 0 0)"
    assert verdict in ("PASS", "WARN", "FAIL") and rows == 3                  # header + frame + c


def test_the_typed_report_is_what_report_json_holds(tmp_path, frame):
    """compare returns an ApprovalReport; report.json is written from it and reads back equal."""
    from usd_brdf.compare.approval_report import ApprovalReport
    from usd_brdf.compare.compare import compare

    _, pixels, cg = frame
    photo = _exr(tmp_path / "photo.exr", pixels * 1.1, LIN)
    report = compare(cg, photo, tmp_path / "r", rois=["centre=100,50,120,100"], exposure_match="centre")
    back = ApprovalReport.read(tmp_path / "r" / "report.json")
    assert back.verdict == report.verdict and back.regions.keys() == {"frame", "centre"}
    assert back.frame.metrics == report.frame.metrics and back.exposure_match == report.exposure_match
    assert back.images == report.images and set(report.images) >= {"cg", "photo", "flip"}
    assert report.region_lines()[0].startswith(f"frame: {report.frame.verdict}: FLIP mean")


def test_report_json_is_strict_json():
    from usd_brdf.compare.report import finite_json

    assert finite_json({"a": float("-inf"), "b": [1.0, float("nan")], "c": (2, "x")}) == \
        {"a": None, "b": [1.0, None], "c": [2, "x"]}
