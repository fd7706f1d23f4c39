"""The demo's plumbing: its assets, its staging folder, its front page and its claim.

The whole demo runs in `.ci/run` (`usd-brdf demo --quick`, about 8 minutes on 2 cores); these
tests check the parts that decide what it reports."""

from __future__ import annotations

import pytest

from usd_brdf.cli import EXIT_BAD_INPUT
from usd_brdf.demo import FULL, QUICK
from usd_brdf.demo.index import write_index
from usd_brdf.demo.runner import DemoError, find_assets
from tests.conftest import REPO, run_cli


def test_the_shipped_assets_have_what_the_demo_uses():
    assets = find_assets(REPO / "assets")
    for settings in (FULL, QUICK):
        assert (assets / "plans" / f"{settings.plan}.toml").is_file()
    for part in ("shot/shot.usda", "shot/geo.usda", "hdri/courtyard.exr", "hdri/LICENSE.txt",
                 "materials/silk_lining.toml"):
        assert (assets / part).is_file(), part


def test_the_quick_plan_is_the_size_its_comment_states():
    from usd_brdf.device.plan import load_plan

    plan = load_plan(REPO / "assets" / "plans" / "demo_quick.toml")
    assert f"= {len(plan):,} points" in (REPO / "assets" / "plans" / "demo_quick.toml").read_text()


def test_a_folder_without_assets_is_refused(tmp_path):
    with pytest.raises(DemoError, match="not a usd_brdf assets folder"):
        find_assets(tmp_path)


def test_the_demo_with_bad_assets_exits_3_and_writes_nothing(capsys, tmp_path):
    code, _, err = run_cli(capsys, "demo", tmp_path / "out", "--quick", "--assets", tmp_path / "nowhere")
    assert code == EXIT_BAD_INPUT and "not a usd_brdf assets folder" in err
    assert not (tmp_path / "out").exists()
    assert list(tmp_path.iterdir()) == []                       # no staging folder left behind


def _summary(measured_verdict="pass", flip=(0.05, 0.2), de=(1.0, 5.0)):
    metrics = lambda f, d: {"flip_mean": f, "flip_p95": 2 * f, "de2000_mean": d, "de2000_p95": 2 * d,
                            "luminance": 0.0}
    return {
        "mode": "quick", "seconds": 150.0, "settings": {}, "assets": "assets",
        "point": {"holds": measured_verdict == "pass" and flip[1] / flip[0] >= 2 and de[1] / de[0] >= 2,
                  "required_ratio": 2.0,
                  "measured": {"verdict": measured_verdict, **metrics(flip[0], de[0])},
                  "plastic": {"verdict": "fail", **metrics(flip[1], de[1])},
                  "ratios": {"flip_mean": flip[1] / flip[0], "de2000_mean": de[1] / de[0]}},
        "stages": [{"name": "acquire", "command": "usd-brdf acquire ...", "seconds": 12.0, "summary": "wrote",
                    "outputs": ["scan/raw.npz"]}],
        "artefacts": {"renders": [{"label": "measured <render>", "path": "renders/measured.png"}],
                      "usd": [{"label": "asset", "path": "assets/silk/silk.usda"}]},
    }


def test_the_front_page_states_the_claim_and_links_the_artefacts(tmp_path):
    write_index(tmp_path / "index.html", _summary())
    page = (tmp_path / "index.html").read_text()
    assert "passes its approval" in page and "4.00x" in page and "5.00x" in page
    assert "href='renders/measured.png'" in page and "href='assets/silk/silk.usda'" in page
    assert "measured &lt;render&gt;" in page                      # labels are escaped
    assert "NOT SHOWN" not in page


@pytest.mark.parametrize("summary", [_summary("warn"), _summary(flip=(0.1, 0.15))])
def test_the_front_page_says_so_when_the_point_is_not_shown(tmp_path, summary):
    write_index(tmp_path / "index.html", summary)
    assert "NOT SHOWN" in (tmp_path / "index.html").read_text()


@pytest.mark.parametrize("verdict, flip, de, holds", [
    ("pass", (0.07, 0.31), (0.9, 8.1), True),
    ("warn", (0.09, 0.31), (0.9, 8.1), False),          # the measured material must pass
    ("pass", (0.07, 0.13), (0.9, 8.1), False),          # FLIP less than 2x lower
    ("pass", (0.07, 0.31), (0.9, 1.7), False),          # CIEDE2000 less than 2x lower
])
def test_the_point_needs_a_pass_and_both_ratios(verdict, flip, de, holds):
    from usd_brdf.demo.steps import the_point

    from usd_brdf.compare.approval_report import ApprovalReport, Exposure, Metrics, RegionResult

    def report(v, f, d):
        frame = RegionResult(100, None, v, (), Metrics(f, 2 * f, d, 2 * d, 0.0), {}, {})
        return ApprovalReport("t", v, {}, "ACEScg", "ocio://", "sRGB", "SDR", Exposure("frame"), None,
                              {"frame": frame}, {}, {}, "0", {}, "now")

    ctx = type("Ctx", (), {})()
    ctx.values = {"measured": report(verdict, flip[0], de[0]), "plastic": report("fail", flip[1], de[1]),
                  "exposure": 0.39}
    point = the_point(ctx)
    assert point["holds"] is holds
    assert point["ratios"]["flip_mean"] == pytest.approx(flip[1] / flip[0])
