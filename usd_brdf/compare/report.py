"""The approval report: ``report.json``, the PNGs, and a self-contained ``report.html``.

The HTML embeds its images as data URIs and needs no network: a side-by-side, a wipe
(the photograph under the render, a slider moves the edge), the FLIP heat map (magma,
0 to 1), the metrics per region with each verdict, and the provenance (inputs with
their digests, colour spaces, the OCIO config, display and view, thresholds).
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import numpy as np

from ..atomic import write_bytes_atomic
from ..imageio import write_image
from .approval_report import ApprovalReport

VERDICT_COLOUR = {"pass": "#2e7d32", "warn": "#ef6c00", "fail": "#c62828"}


def write_png(path: Path, rgb01: np.ndarray) -> None:
    """An 8-bit RGB PNG of display-encoded values in [0, 1], written atomically."""
    import OpenImageIO as oiio

    pixels = np.round(np.clip(rgb01, 0.0, 1.0) * 255.0).astype(np.uint8)
    write_image(path, pixels, oiio.UINT8, None, {"png:compressionLevel": 1})   # fast: written once, viewed a few times


def magma(values: np.ndarray) -> np.ndarray:
    """A FLIP map (H, W) in [0, 1] as magma colours (H, W, 3) in [0, 1] (matplotlib's colormap)."""
    return _magma_lut()[np.clip(np.round(values * 255.0), 0, 255).astype(np.int64)]


def _magma_lut() -> np.ndarray:
    from matplotlib import colormaps

    return colormaps["magma"](np.linspace(0.0, 1.0, 256))[:, :3]


def outline(rgb: np.ndarray, mask: np.ndarray, colour=(0.0, 1.0, 1.0)) -> np.ndarray:
    """``rgb`` with the boundary pixels of ``mask`` (inside pixels with an outside 4-neighbour) drawn in ``colour``."""
    inside = np.pad(mask, 1, constant_values=False)
    edge = mask & ~(inside[:-2, 1:-1] & inside[2:, 1:-1] & inside[1:-1, :-2] & inside[1:-1, 2:])
    out = np.array(rgb, copy=True)
    out[edge] = colour
    return out


def _colour_bar() -> str:
    """The magma scale as a CSS gradient with its ticks, for the FLIP map."""
    stops = ", ".join(f"rgb({int(r * 255)},{int(g * 255)},{int(b * 255)}) {k / 8:.0%}"
                      for k, (r, g, b) in enumerate(_magma_lut()[::32].tolist() + [_magma_lut()[-1].tolist()]))
    ticks = "".join(f"<span>{t:g}</span>" for t in (0.0, 0.25, 0.5, 0.75, 1.0))
    return (f"<div class='bar' style='background: linear-gradient(to right, {stops})'></div>"
            f"<div class='ticks'>{ticks}</div><p class='note'>FLIP error, 0 (identical) to 1; the judged region "
            "is outlined in cyan.</p>")


def finite_json(value):
    """``value`` with every non-finite float as ``None``: report.json is strict JSON (no NaN or
    -Infinity, which JSON does not have; a metric that cannot be computed reads null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def write_json(path: Path, report: dict) -> None:
    text = json.dumps(finite_json(report), indent=2, sort_keys=True, allow_nan=False)
    write_bytes_atomic(path, (text + "\n").encode())


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else html.escape(str(v))


def _luminance(report: ApprovalReport, region: str, value: float) -> str:
    """The luminance error, or "matched" where the exposure match made it zero by construction."""
    if report.exposure_match.region == region:
        return f"matched ({report.exposure_match.stops:+.2f} stops)"
    return f"{value * 100:+.2f}%"


def write_html(path: Path, report: ApprovalReport, images: dict[str, Path]) -> None:
    e = html.escape
    rows = []
    for name, region in report.regions.items():
        m = region.metrics
        colour = VERDICT_COLOUR[region.verdict]
        rows.append(
            f"<tr><td>{e(name)}</td><td>{region.pixels}</td><td>{_fmt(m.flip_mean)}</td>"
            f"<td>{_fmt(m.flip_p95)}</td><td>{_fmt(m.de2000_mean)}</td><td>{_fmt(m.de2000_p95)}</td>"
            f"<td>{_luminance(report, name, m.luminance)}</td>"
            f"<td style='color:{colour};font-weight:bold'>{e(region.verdict)}</td>"
            f"<td>{e('; '.join(region.reasons) or '-')}</td></tr>")
    inputs = []
    for side in ("cg", "photo"):
        i = report.inputs[side]
        inputs.append(f"<tr><td>{side}</td><td>{e(i['path'])}</td><td>{e(i['colorspace'])}</td>"
                      f"<td><code>{e(i['sha256'][:16])}...</code></td><td>{i['width']}x{i['height']}</td></tr>")
    verdict = report.verdict
    thresholds = "".join(f"<tr><td>{e(k)}</td><td>{v['warn']:.4g}</td><td>{v['fail']:.4g}</td></tr>"
                         for k, v in report.thresholds["thresholds"].items())
    exposure = report.exposure_match
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Approval: {e(report.title)} ({e(verdict)})</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 24px; background: #181818; color: #e8e8e8; }}
h1 span {{ color: {VERDICT_COLOUR[verdict]}; }}
.pair {{ display: flex; gap: 12px; flex-wrap: wrap; }} .pair figure {{ margin: 0; flex: 1 1 45%; }}
img {{ max-width: 100%; display: block; }} .pair img, .wipe img, #flip {{ width: 100%; image-rendering: pixelated; }} figcaption {{ font-size: 13px; color: #aaa; padding: 4px 0; }}
.wipe {{ position: relative; display: block; width: min(100%, 1200px); }} #flip {{ max-width: 1200px; }}
.bar {{ width: min(100%, 600px); height: 14px; margin-top: 8px; }} .note {{ font-size: 13px; color: #aaa; }}
.ticks {{ width: min(100%, 600px); display: flex; justify-content: space-between; font-size: 12px; color: #ccc; }}
.wipe img.top {{ position: absolute; left: 0; top: 0; clip-path: inset(0 50% 0 0); }}
.wipe .edge {{ position: absolute; top: 0; bottom: 0; left: 50%; width: 2px; background: #fff; }}
table {{ border-collapse: collapse; margin: 8px 0 20px; }} td, th {{ border: 1px solid #444; padding: 4px 8px; }}
th {{ background: #262626; }} code {{ color: #9cdcfe; }}
</style></head><body>
<h1>Approval: {e(report.title)} <span id="verdict">{e(verdict.upper())}</span></h1>
<p>Display <b>{e(report.display)}</b>, view <b>{e(report.view)}</b>; working space {e(report.working_space)};
OCIO config <code>{e(report.ocio_config)}</code>; exposure match: {e(str(exposure.region))}
(x{exposure.scale:.4g}, {exposure.stops:+.3f} stops).</p>
<h2>Side by side</h2>
<div class="pair"><figure><img id="cg" alt="CG render" src="{_data_uri(images['cg'])}"><figcaption>CG render</figcaption></figure>
<figure><img id="photo" alt="photograph" src="{_data_uri(images['photo'])}"><figcaption>photograph</figcaption></figure></div>
<h2>Wipe</h2>
<div class="wipe" id="wipe"><img id="wipe-base" alt="photograph">
<img class="top" id="wipe-top" alt="CG render"><div class="edge" id="wipe-edge"></div></div>
<p><label>CG | photo <input id="wipe-slider" type="range" min="0" max="100" value="50"></label></p>
<h2>FLIP error (magma, 0 to 1)</h2>
<img id="flip" alt="FLIP heat map" src="{_data_uri(images['flip'])}">
{_colour_bar()}
<h2>Metrics</h2>
<table id="metrics"><tr><th>region</th><th>pixels</th><th>FLIP mean</th><th>FLIP p95</th><th>&Delta;E00 mean</th>
<th>&Delta;E00 p95</th><th>luminance</th><th>verdict</th><th>why</th></tr>{''.join(rows)}</table>
<h2>Thresholds ({e(report.thresholds['source'])})</h2>
<table><tr><th>metric</th><th>warn</th><th>fail</th></tr>{thresholds}</table>
<h2>Provenance</h2>
<table><tr><th>input</th><th>file</th><th>colour space</th><th>sha256</th><th>size</th></tr>{''.join(inputs)}</table>
<p>usd_brdf {e(report.usd_brdf_version)}; {e(report.created)}</p>
<script>
// each image is embedded once: the wipe shows the same two
document.getElementById("wipe-base").src = document.getElementById("photo").src;
document.getElementById("wipe-top").src = document.getElementById("cg").src;
const slider = document.getElementById("wipe-slider");
function wipe() {{
  const v = Number(slider.value);
  document.getElementById("wipe-top").style.clipPath = "inset(0 " + (100 - v) + "% 0 0)";
  document.getElementById("wipe-edge").style.left = v + "%";
}}
slider.addEventListener("input", wipe);
wipe();
</script>
</body></html>
"""
    write_bytes_atomic(path, page.encode())
