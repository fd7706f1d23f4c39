"""The demo's point with the third render: ratios against the best fallback per metric."""

from __future__ import annotations

import pytest


def _report(verdict, flip, de):
    from usd_brdf.compare.approval_report import ApprovalReport, Exposure, Metrics, RegionResult

    frame = RegionResult(100, None, verdict, (), Metrics(flip, 2 * flip, de, 2 * de, 0.0), {}, {})
    return ApprovalReport("t", verdict, {}, "ACEScg", "ocio://", "sRGB", "SDR", Exposure("frame"), None,
                          {"frame": frame}, {}, {}, "0", {}, "now")


@pytest.mark.parametrize("openpbr, holds, best_flip, best_de", [
    ((0.12, 2.0), True, "openpbr", "openpbr"),     # OpenPBR better on both: ratios 0.12/0.05, 2.0/0.9
    ((0.08, 9.0), False, "openpbr", "plastic"),    # OpenPBR's FLIP within 2x of the measured: not shown
    ((0.40, 9.0), True, "plastic", "plastic"),
])
def test_the_point_is_against_the_best_fallback(tmp_path, openpbr, holds, best_flip, best_de):
    from usd_brdf.demo.index import write_index
    from usd_brdf.demo.steps import the_point

    ctx = type("Ctx", (), {})()
    ctx.values = {"measured": _report("pass", 0.05, 0.9), "plastic": _report("fail", 0.3, 8.0),
                  "openpbr": _report("warn", *openpbr), "exposure": 0.4}
    point = the_point(ctx)
    assert point["holds"] is holds
    assert point["best_fallback"] == {"flip_mean": best_flip, "de2000_mean": best_de}
    best = {"plastic": (0.3, 8.0), "openpbr": openpbr}
    assert point["ratios"]["flip_mean"] == pytest.approx(best[best_flip][0] / 0.05)
    assert point["ratios"]["de2000_mean"] == pytest.approx(best[best_de][1] / 0.9)
    assert point["openpbr_vs_plastic"]["flip_mean"] == pytest.approx(openpbr[0] / 0.3)
    summary = {"mode": "quick", "seconds": 1.0, "settings": {}, "assets": "a", "point": point, "stages": [],
               "artefacts": {}}
    write_index(tmp_path / "index.html", summary)
    page = (tmp_path / "index.html").read_text()
    assert "OpenPBR (mtlx)" in page and "best fallback" in page
