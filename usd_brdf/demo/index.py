"""``OUT_DIR/index.html``: the demo's front page, linking every artefact by relative path.

The verdicts and metrics first (the point of the demo), then the side-by-side, then
each stage with its command, time and outputs, then the artefacts by kind.
"""

from __future__ import annotations

import html
from pathlib import Path

GROUPS = (("approval", "Approval"), ("renders", "Renders"), ("lighting", "The set's light"),
          ("usd", "USD"), ("table", "Table"), ("measurement", "Measurement"), ("figures", "Figures"),
          ("views", "Interactive views"))
IMAGE_SUFFIXES = (".png", ".jpg")


def _e(text) -> str:
    return html.escape(str(text))


COLUMNS = (("measured", "measured"), ("plastic", "UsdPreviewSurface"), ("openpbr", "OpenPBR (mtlx)"))


def _metrics_table(point: dict) -> str:
    columns = [c for c, _ in COLUMNS if c in point]
    rows = []
    for key, label in (("flip_mean", "FLIP mean"), ("flip_p95", "FLIP p95"), ("de2000_mean", "CIEDE2000 mean"),
                       ("de2000_p95", "CIEDE2000 p95"), ("exposure_stops", "exposure match (stops)")):
        if key not in point["measured"]:
            continue
        ratio = point["ratios"].get(key)
        fmt = (lambda v: f"{v:+.3f}") if key == "exposure_stops" else (lambda v: f"{v:.4f}")
        cells = "".join(f"<td>{fmt(point[c][key])}</td>" for c in columns)
        rows.append(f"<tr><td>{label}</td>{cells}<td>{'' if ratio is None else f'{ratio:.2f}x'}</td></tr>")
    verdicts = ("<tr><th>verdict</th>" + "".join(f"<th class='{point[c]['verdict']}'>{point[c]['verdict']}</th>"
                                                 for c in columns) + "<th></th></tr>")
    heads = "".join(f"<th>{title}</th>" for c, title in COLUMNS if c in columns)
    return (f"<table><tr><th></th>{heads}<th>best fallback / measured</th></tr>"
            + verdicts + "".join(rows) + "</table>")


def _stages(stages: list[dict]) -> str:
    rows = []
    for k, st in enumerate(stages, 1):
        outputs = ", ".join(f"<a href='{_e(o)}'>{_e(o)}</a>" for o in st["outputs"])
        rows.append(f"<tr><td>{k}</td><td>{_e(st['name'])}</td><td><pre>{_e(st['command'])}</pre></td>"
                    f"<td class='num'>{st['seconds']:.1f}</td><td>{_e(st['summary'])}<br>{outputs}</td></tr>")
    return ("<table class='stages'><tr><th>#</th><th>stage</th><th>command</th><th>s</th><th>result</th></tr>"
            + "".join(rows) + "</table>")


def _artefacts(artefacts: dict) -> str:
    parts = []
    for key, title in GROUPS:
        items = artefacts.get(key, [])
        if not items:
            continue
        cells = []
        for item in items:
            link = _e(item["path"])
            if item["path"].lower().endswith(IMAGE_SUFFIXES):
                cells.append(f"<figure><a href='{link}'><img src='{link}' alt='{_e(item['label'])}'></a>"
                             f"<figcaption>{_e(item['label'])}</figcaption></figure>")
            else:
                cells.append(f"<figure class='file'><a href='{link}'>{_e(Path(item['path']).name)}</a>"
                             f"<figcaption>{_e(item['label'])}</figcaption></figure>")
        parts.append(f"<h2>{_e(title)}</h2><div class='grid'>{''.join(cells)}</div>")
    return "".join(parts)


STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 24px auto; max-width: 1200px; color: #222; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 17px; margin-top: 28px; }
table { border-collapse: collapse; margin: 8px 0; } td, th { border: 1px solid #ccc; padding: 4px 8px; }
th { background: #f4f4f4; text-align: left; } td.num { text-align: right; }
.pass { color: #1a7f37; } .warn { color: #9a6700; } .fail { color: #cf222e; }
.holds { font-size: 16px; padding: 8px 12px; border-radius: 6px; display: inline-block; }
.holds.yes { background: #dafbe1; } .holds.no { background: #ffebe9; }
pre { margin: 0; white-space: pre-wrap; font-size: 12px; }
.stages td { vertical-align: top; font-size: 13px; }
.grid { display: flex; flex-wrap: wrap; gap: 12px; }
figure { margin: 0; width: 270px; } figure img { width: 270px; border: 1px solid #ddd; }
figure.file { width: auto; padding: 8px; border: 1px solid #ddd; border-radius: 4px; }
figcaption { font-size: 12px; color: #555; }
img.hero { width: 100%; border: 1px solid #ddd; }
"""


def write_index(path: Path, summary: dict) -> None:
    from ..atomic import write_bytes_atomic

    point = summary["point"]
    holds = point["holds"]
    r = point["ratios"]
    best = "the best fallback's" if "openpbr" in point else "the UsdPreviewSurface fallback's"
    claim = (f"The measured silk passes its approval; its FLIP is {r['flip_mean']:.2f}x and its CIEDE2000 "
             f"{r['de2000_mean']:.2f}x lower than {best} (required: "
             f"{point['required_ratio']:.0f}x).")
    if "openpbr_vs_plastic" in point:
        claim += (f" The OpenPBR Surface fit's FLIP is {point['openpbr_vs_plastic']['flip_mean']:.2f}x the "
                  f"UsdPreviewSurface's (target: <= {point['openpbr_target']:.1f}x).")
    if not holds:
        claim = "NOT SHOWN: " + claim.replace("passes", f"is '{point['measured']['verdict']}'")
    total = summary["seconds"]
    page = f"""<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>usd_brdf demo: measured silk vs the photograph</title><style>{STYLE}</style></head><body>
<h1>usd_brdf demo: a measured silk lining, from the reflectometer to the approval</h1>
<p>{_e(summary['mode'])} run, {total / 60:.1f} minutes; {len(summary['stages'])} stages.
Approval region: the cloth (matte from primary rays); the render's exposure matched to the plate over it.</p>
<p class="holds {'yes' if holds else 'no'}">{_e(claim)}</p>
{_metrics_table(point)}
<p><a href="side_by_side.png"><img class="hero" src="side_by_side.png" alt="photograph, measured, fallback"></a></p>
<h2>Stages</h2>{_stages(summary['stages'])}
{_artefacts(summary['artefacts'])}
<h2>Record</h2><p><a href="demo.json">demo.json</a>: settings, timings, metrics.</p>
</body></html>
"""
    write_bytes_atomic(path, page.encode())
