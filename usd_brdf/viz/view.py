"""The interactive view: one self-contained HTML file (plotly.js embedded, works offline).

An incident-direction slider; slice plots (f against theta_o, one trace per azimuth
plane); the 3D lobe; flagged samples shown or hidden. For raw samples, lasso or box
selection in the slice plot marks samples for exclusion (or inclusion), and "Save
edit list" downloads the JSON edit list that ``usd-brdf clean --edits`` applies
(:mod:`usd_brdf.edit.edits`). Angles are degrees on screen, values f in 1/sr.
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import write_bytes_atomic
from ..frames import spherical_to_direction
from ..raw import Flag, RawSamples
from ..raw.structure import incident_directions
from ..table import BrdfTable

TABLE_THETA_I_DEG = (5.0, 15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0, 85.0)
TABLE_PLANES_DEG = tuple(float(p) for p in range(0, 360, 30))  # 12 slice curves stay readable


def _r(x, digits=4) -> list:
    """Coordinates for the page, rounded (4 decimals of a unit-scale quantity is sub-pixel)."""
    return [round(float(v), digits) for v in np.asarray(x).ravel()]


def _sig(x, digits=4) -> list:
    """Values for the page to ``digits`` significant digits (they span decades)."""
    return [float(f"{float(v):.{digits}g}") for v in np.asarray(x).ravel()]


def _raw_data(samples: RawSamples) -> list[dict[str, Any]]:
    incidents = []
    mean = samples.values.mean(axis=1)
    excluded = (samples.flags & Flag.excluded()) != 0
    for g in incident_directions(samples):
        runs = [{"phi_o_deg": round(float(np.degrees(r.phi_o)) % 360, 2), "ids": [int(i) for i in samples.ids[r.index]],
                 "theta_o_deg": _r(np.degrees(samples.theta_o[r.index]), 3), "value": _sig(mean[r.index], 6),
                 "flagged": [bool(b) for b in excluded[r.index]]} for r in g.runs]
        wo = spherical_to_direction(samples.theta_o[g.index], samples.phi_o[g.index]) * mean[g.index, None]
        incidents.append({"theta_i_deg": round(float(np.degrees(g.theta_i)), 2),
                          "phi_i_deg": round(float(np.degrees(g.phi_i)) % 360, 2), "runs": runs,
                          "lobe": {"x": _sig(wo[:, 0]), "y": _sig(wo[:, 1]), "z": _sig(wo[:, 2]),
                                   "value": _sig(mean[g.index], 6), "flagged": [bool(b) for b in excluded[g.index]],
                                   "ids": [int(i) for i in samples.ids[g.index]]}})
    return incidents


def _table_incidents(table: BrdfTable) -> tuple[float, ...]:
    """The slider's theta_i (deg) within the table's own theta_i axis, when it has one."""
    names = [a.name for a in table.axes]
    if "theta_i" not in names:
        return TABLE_THETA_I_DEG
    values = np.degrees(table.axis("theta_i").values)
    inside = tuple(t for t in TABLE_THETA_I_DEG if values.min() - 1e-6 <= t <= values.max() + 1e-6)
    return inside or (float(np.round(values[len(values) // 2], 2)),)


def _table_data(table: BrdfTable) -> list[dict[str, Any]]:
    isotropic = table.parameterization.endswith("Isotropic")
    incidents = []
    theta_o = np.radians(np.linspace(0.0, 89.0, 90))
    tt, pp = np.meshgrid(np.radians(np.linspace(0.0, 89.0, 30)), np.radians(np.linspace(0.0, 360.0, 49)),
                         indexing="ij")
    for ti in _table_incidents(table):
        for pi_ in ((0.0,) if isotropic else (0.0, 45.0, 90.0, 135.0)):
            wi = spherical_to_direction(np.radians(ti), np.radians(pi_))
            runs = []
            for po in TABLE_PLANES_DEG:
                wo = spherical_to_direction(theta_o, np.full_like(theta_o, np.radians(po)))
                v = table.eval(np.broadcast_to(wi, wo.shape), wo).mean(axis=1)
                runs.append({"phi_o_deg": po, "ids": [], "theta_o_deg": _r(np.degrees(theta_o), 2),
                             "value": _sig(v), "flagged": [False] * len(v)})
            wo = spherical_to_direction(tt.ravel(), pp.ravel())
            v = table.eval(np.broadcast_to(wi, wo.shape), wo).mean(axis=1)
            xyz = wo * v[:, None]
            shape = list(tt.shape)
            incidents.append({"theta_i_deg": ti, "phi_i_deg": pi_, "runs": runs, "surface": {
                "shape": shape, "x": _sig(xyz[:, 0]), "y": _sig(xyz[:, 1]), "z": _sig(xyz[:, 2]), "value": _sig(v)}})
    return incidents


def view_data(source, name: str) -> dict[str, Any]:
    """The JSON the page is built from."""
    if isinstance(source, RawSamples):
        return {"kind": "raw", "name": name, "channels": list(source.channels), "samples": len(source),
                "material": source.provenance.get("material"), "incidents": _raw_data(source)}
    return {"kind": "table", "name": name, "channels": list(source.channels),
            "parameterization": source.parameterization, "incidents": _table_data(source)}


def write_view(source, out: str | os.PathLike, name: str | None = None) -> None:
    """Write the self-contained interactive HTML view of raw samples or a table."""
    import plotly.offline

    out = Path(out)
    data = view_data(source, name or out.stem)
    page = (_TEMPLATE.replace("{{TITLE}}", html.escape(data["name"]))
            .replace("{{PLOTLY}}", plotly.offline.get_plotlyjs())
            .replace("{{DATA}}", json.dumps(data, separators=(",", ":")).replace("</", "<\\/"))
            .replace("{{SCRIPT}}", _SCRIPT))
    write_bytes_atomic(out, page.encode("utf-8"))


_TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>{{TITLE}} - usd-brdf view</title>
<style>
 body { font: 14px system-ui, sans-serif; margin: 0; background: #fafafa; color: #222; }
 header { padding: 10px 16px; background: #1f2430; color: #eee; display: flex; gap: 24px; align-items: center;
          flex-wrap: wrap; }
 header h1 { font-size: 16px; margin: 0; }
 label { white-space: nowrap; }
 button { padding: 4px 10px; }
 #plots { display: grid; grid-template-columns: 1.3fr 1fr; gap: 8px; padding: 8px; }
 #slices, #lobe { background: white; height: 78vh; min-height: 420px; }
 #status { font-size: 12px; color: #bbb; }
</style></head>
<body>
<header>
 <h1>{{TITLE}}</h1>
 <label>incident <input id="incident" type="range" min="0" value="0" step="1"> <span id="incident-label"></span></label>
 <label id="flagged-control"><input id="show-flagged" type="checkbox" checked> show flagged</label>
 <label><input id="log" type="checkbox" checked> log scale</label>
 <span id="edit-controls">
  <button id="exclude">Exclude selected</button>
  <button id="include">Include selected</button>
  <button id="save">Save edit list</button>
 </span>
 <span id="status"></span>
</header>
<div id="plots"><div id="slices"></div><div id="lobe"></div></div>
<script>{{PLOTLY}}</script>
<script id="view-data" type="application/json">{{DATA}}</script>
<script>{{SCRIPT}}</script>
</body></html>
"""

_SCRIPT = r"""
(function () {
  const data = JSON.parse(document.getElementById('view-data').textContent);
  const state = { incident: 0, selected: new Set(), exclude: new Set(), include: new Set() };
  const $ = (id) => document.getElementById(id);
  const isRaw = data.kind === 'raw';
  if (!isRaw) { $('edit-controls').style.display = 'none'; $('flagged-control').style.display = 'none'; }
  const slider = $('incident');
  slider.max = String(data.incidents.length - 1);

  function hue(phi) { return 'hsl(' + phi.toFixed(0) + ',65%,42%)'; }
  function isFlagged(id, flagged) {
    if (state.include.has(id)) return false;
    return flagged || state.exclude.has(id);
  }

  function drawSlices() {
    const inc = data.incidents[state.incident];
    const showFlagged = $('show-flagged').checked;
    const traces = [];
    const bad = { x: [], y: [], ids: [] };
    for (const run of inc.runs) {
      const x = [], y = [], ids = [];
      run.theta_o_deg.forEach((t, k) => {
        const id = run.ids.length ? run.ids[k] : null;
        if (id !== null && isFlagged(id, run.flagged[k])) { bad.x.push(t); bad.y.push(run.value[k]); bad.ids.push(id); }
        else { x.push(t); y.push(run.value[k]); ids.push(id); }
      });
      traces.push({ x: x, y: y, customdata: ids, mode: isRaw ? 'lines+markers' : 'lines',
                    name: 'phi_o ' + (Math.round(run.phi_o_deg) % 360), line: { color: hue(run.phi_o_deg), width: 1 },
                    marker: { size: 4 }, hovertemplate: 'theta_o %{x:.2f} deg<br>f %{y:.4g} 1/sr<br>id %{customdata}' });
    }
    if (isRaw && showFlagged) {
      traces.push({ x: bad.x, y: bad.y, customdata: bad.ids, mode: 'markers', name: 'flagged / excluded',
                    marker: { symbol: 'x', size: 9, color: 'crimson' } });
    }
    const layout = { title: { text: 'f against theta_o per azimuth plane', font: { size: 13 } },
                     xaxis: { title: { text: 'theta_o [deg]' }, range: [0, 90] },
                     yaxis: { title: { text: 'f (mean of ' + data.channels.join(',') + ') [1/sr]' },
                              type: $('log').checked ? 'log' : 'linear' },
                     dragmode: isRaw ? 'lasso' : 'zoom', margin: { t: 40, r: 10 }, legend: { font: { size: 9 } } };
    Plotly.react('slices', traces, layout, { displaylogo: false, responsive: true });
  }

  function drawLobe() {
    const inc = data.incidents[state.incident];
    let trace;
    if (inc.surface) {
      const s = inc.surface, n = s.shape[1];
      const grid = (a) => { const g = []; for (let i = 0; i < s.shape[0]; i++) g.push(a.slice(i * n, (i + 1) * n)); return g; };
      trace = { type: 'surface', x: grid(s.x), y: grid(s.y), z: grid(s.z), surfacecolor: grid(s.value),
                colorscale: 'Viridis', colorbar: { title: { text: 'f [1/sr]' } } };
    } else {
      const l = inc.lobe, keep = l.ids.map((id, k) => $('show-flagged').checked || !isFlagged(id, l.flagged[k]));
      const pick = (a) => a.filter((_, k) => keep[k]);
      trace = { type: 'scatter3d', mode: 'markers', x: pick(l.x), y: pick(l.y), z: pick(l.z),
                marker: { size: 2.5, color: pick(l.value), colorscale: 'Viridis', colorbar: { title: { text: 'f [1/sr]' } } } };
    }
    Plotly.react('lobe', [trace], { title: { text: '3D lobe f(wi, wo) wo', font: { size: 13 } },
                                    margin: { t: 40, l: 0, r: 0, b: 0 },
                                    scene: { xaxis: { title: { text: 'x (warp)' } }, yaxis: { title: { text: 'y' } }, zaxis: { title: { text: 'z (normal)' } } } },
                 { displaylogo: false, responsive: true });
  }

  function status() {
    const inc = data.incidents[state.incident];
    $('incident-label').textContent = 'theta_i ' + inc.theta_i_deg.toFixed(1) + ' deg, phi_i ' +
                                      inc.phi_i_deg.toFixed(1) + ' deg';
    $('status').textContent = isRaw ? (state.selected.size + ' selected, ' + state.exclude.size + ' to exclude, ' +
                                       state.include.size + ' to include') : data.parameterization;
  }

  function redraw() { drawSlices(); drawLobe(); status(); }

  function editList() {
    const now = new Date().toISOString();
    const ops = [];
    if (state.exclude.size) ops.push({ op: 'exclude', ids: [...state.exclude].sort((a, b) => a - b),
                                       author: 'usd-brdf view', time: now, reason: 'excluded by hand in usd-brdf view' });
    if (state.include.size) ops.push({ op: 'include', ids: [...state.include].sort((a, b) => a - b),
                                       author: 'usd-brdf view', time: now, reason: 'kept by hand in usd-brdf view' });
    return { formatVersion: 1, operations: ops };
  }

  slider.addEventListener('input', () => { state.incident = Number(slider.value); state.selected.clear(); redraw(); });
  $('show-flagged').addEventListener('change', redraw);
  $('log').addEventListener('change', redraw);
  $('exclude').addEventListener('click', () => {
    state.selected.forEach((id) => { state.exclude.add(id); state.include.delete(id); });
    state.selected.clear(); redraw();
  });
  $('include').addEventListener('click', () => {
    state.selected.forEach((id) => { state.include.add(id); state.exclude.delete(id); });
    state.selected.clear(); redraw();
  });
  $('save').addEventListener('click', () => {
    const blob = new Blob([JSON.stringify(editList(), null, 2)], { type: 'application/json' });
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = (data.name || 'view') + '.manual-edits.json';   // not clean's own CLEAN.edits.json
    document.body.appendChild(a); a.click(); a.remove();
  });

  redraw();
  document.getElementById('slices').on('plotly_selected', (ev) => {
    state.selected.clear();
    if (ev && ev.points) ev.points.forEach((p) => { if (p.customdata !== null && p.customdata !== undefined) state.selected.add(p.customdata); });
    status();
  });
  window.usdBrdfView = { data: data, state: state, editList: editList, redraw: redraw };
})();
"""
