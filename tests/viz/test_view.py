"""The interactive HTML view in headless Chromium: plots render with no JavaScript
errors, and a scripted lasso selection produces an edit list that `clean` applies.

Needs Debian's chromium (CI installs it) and the playwright package (test extra);
playwright drives /usr/bin/chromium and downloads nothing.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from usd_brdf.cli import EXIT_OK, main
from usd_brdf.device.plan import parse_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.edit.edits import read_edits
from usd_brdf.models import get_model
from usd_brdf.raw import Flag, read_raw_npz, write_raw_npz
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from tests.conftest import plan_text

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (test extra) drives the browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (CI installs it)")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
PLAN = plan_text([(30, 0, [0, 90, 180, 270]), (60, 0, [0, 90, 180, 270])], step=5.0, stop=85.0)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def open_page(browser, path):
    page = browser.new_page(viewport={"width": 1400, "height": 800}, accept_downloads=True)
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto(path.as_uri())
    page.wait_for_selector("#slices .main-svg", timeout=60000)
    page.wait_for_selector("#lobe .main-svg", timeout=60000)
    return page, errors


def test_raw_view_selection_becomes_an_edit_list_that_clean_applies(browser, tmp_path):
    raw, _ = simulate_raw("silk_lining", parse_plan(PLAN, tmp_path / "p.toml").points, defects=Defects(outlier_rate=0.0))
    write_raw_npz(raw, tmp_path / "raw.npz")
    assert main(["view", str(tmp_path / "raw.npz"), "--out", str(tmp_path / "view.html")]) == EXIT_OK
    html = (tmp_path / "view.html").read_text()
    assert "cdn" not in html.lower().split("<script>")[0] and "https://" not in html.split("<script")[0]
    page, errors = open_page(browser, tmp_path / "view.html")
    traces = page.evaluate("document.getElementById('slices').data.length")
    assert traces >= 4  # one per azimuth plane, plus the flagged markers
    page.evaluate("document.getElementById('incident').value = '1';"
                  "document.getElementById('incident').dispatchEvent(new Event('input'))")
    assert "theta_i 60" in page.inner_text("#incident-label")
    # A lasso selection as plotly reports it: the points carry the sample ids.
    ids = page.evaluate("""() => {
        const run = window.usdBrdfView.data.incidents[1].runs[2];
        const pts = run.ids.slice(3, 6).map((id) => ({ customdata: id }));
        document.getElementById('slices').emit('plotly_selected', { points: pts });
        return run.ids.slice(3, 6);
    }""")
    assert "3 selected" in page.inner_text("#status")
    page.click("#exclude")
    assert "3 to exclude" in page.inner_text("#status")
    with page.expect_download() as dl:
        page.click("#save")
    assert dl.value.suggested_filename == "raw.manual-edits.json"     # never clean's own raw.edits.json
    dl.value.save_as(tmp_path / "edits.json")
    titles = page.evaluate("Array.from(document.querySelectorAll('#slices .xtitle, #slices .ytitle, "
                           "#lobe .cbtitle')).map((e) => e.textContent)")
    assert "theta_o [deg]" in titles and any(t.startswith("f (mean of") for t in titles), titles
    assert errors == []
    edits = read_edits(tmp_path / "edits.json")
    assert edits.operations[0]["op"] == "exclude" and edits.operations[0]["ids"] == sorted(ids)
    assert main(["clean", str(tmp_path / "raw.npz"), "--out", str(tmp_path / "clean.npz"),
                 "--edits", str(tmp_path / "edits.json")]) == EXIT_OK
    cleaned = read_raw_npz(tmp_path / "clean.npz")
    excluded = set(cleaned.ids[(cleaned.flags & Flag.MANUAL_EXCLUDED) != 0].tolist())
    assert excluded == set(ids)


def window_data(page) -> list:
    return page.evaluate("window.usdBrdfView.data.incidents")


def test_table_view_renders_without_errors(browser, tmp_path):
    table = BrdfTable.from_model(get_model("wool_suit"), "incidentOutgoingIsotropic", (12, 12, 24))
    write_table(table, tmp_path / "t.exr")
    assert main(["view", str(tmp_path / "t.exr"), "--out", str(tmp_path / "t.html")]) == EXIT_OK
    page, errors = open_page(browser, tmp_path / "t.html")
    assert page.evaluate("document.getElementById('lobe').data[0].type") == "surface"
    assert not page.is_visible("#save") and not page.is_visible("#show-flagged")  # no editing of tables
    values = np.array(page.evaluate("document.getElementById('slices').data[0].y"), dtype=float)
    assert len(values) == 90 and np.all(values > 0)
    assert errors == []
    # the slider offers only incident directions inside the table's theta_i axis
    offered = [i["theta_i_deg"] for i in window_data(page)]
    assert max(offered) <= np.degrees(table.axis("theta_i").values.max()) + 1e-6
