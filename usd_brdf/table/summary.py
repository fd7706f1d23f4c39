"""What ``usd-brdf table info`` reports about a table, as a JSON-ready dict.

Angles in the summary are degrees (it is shown to people); values are 1/sr.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .brdf_table import BrdfTable


def _axis_summary(axis) -> dict[str, Any]:
    deg = np.degrees(axis.values)
    return {
        "name": axis.name,
        "nodes": len(axis),
        "first_deg": float(deg[0]),
        "last_deg": float(deg[-1]),
        "uniform": axis.inv_step > 0 or len(axis) < 2,
        "period_deg": None if axis.period is None else float(np.degrees(axis.period)),
    }


def _peak(table: BrdfTable) -> dict[str, Any]:
    flat = int(np.argmax(table.values))
    *idx, ch = np.unravel_index(flat, table.values.shape)
    return {
        "value": float(table.values.flat[flat]),
        "channel": table.channels[ch],
        "at_deg": {a.name: float(np.degrees(a.values[i])) for a, i in zip(table.axes, idx)},
    }


def summarize(table: BrdfTable, albedo: bool = True) -> dict[str, Any]:
    """Parameterization, axes, channels, value ranges, peak, albedo range, reciprocity, counts."""
    v = table.values
    out: dict[str, Any] = {
        "parameterization": table.parameterization,
        "axes": [_axis_summary(a) for a in table.axes],
        "cells": table.n_cells,
        "channels": list(table.channels),
        "color_space": table.color_space,
        "units": table.units,
        "value_range": {c: [float(v[..., k].min()), float(v[..., k].max())] for k, c in enumerate(table.channels)},
        "value_mean": {c: float(v[..., k].mean()) for k, c in enumerate(table.channels)},
        "peak": _peak(table),
        "zero_cells": int(np.all(v == 0, axis=-1).sum()),
        "reciprocity_error": table.reciprocity_error(),
    }
    if table.confidence is not None:
        conf = table.confidence
        out["confidence"] = {"min": float(conf.min()), "mean": float(conf.mean()),
                             "invalid_cells": int((conf == 0).sum())}
    if albedo:
        out["albedo_range"] = list(table.albedo_range())
    imported = table.provenance.get("import")
    if imported:
        out["import"] = imported
    resampled = table.provenance.get("resample")
    if resampled:
        out["resample"] = resampled
    return out


def format_summary(name: str, s: dict[str, Any]) -> str:
    """The summary as aligned text lines for a terminal."""
    lines = [name, f"  parameterization   {s['parameterization']}"]
    for i, a in enumerate(s["axes"]):
        label = "axes" if i == 0 else ""
        kind = "uniform" if a["uniform"] else "non-uniform"
        if a["period_deg"] is not None:
            kind += f", periodic {a['period_deg']:g} deg"
        lines.append(f"  {label:<18} {a['name']:<10} {a['nodes']:>4} nodes  "
                     f"[{a['first_deg']:.4g}, {a['last_deg']:.4g}] deg  {kind}")
    lines.append(f"  channels           {', '.join(s['channels'])}  ({s['color_space']})")
    lines.append(f"  units              {s['units']}, no cosine")
    for c, (lo, hi) in s["value_range"].items():
        lines.append(f"  values {c:<11} min {lo:.4g}  max {hi:.4g}  mean {s['value_mean'][c]:.4g}")
    p = s["peak"]
    at = "  ".join(f"{k}={v:.4g}" for k, v in p["at_deg"].items())
    lines.append(f"  peak               {p['value']:.4g} 1/sr ({p['channel']}) at {at} deg")
    if "albedo_range" in s:
        lo, hi = s["albedo_range"]
        flag = "  ENERGY GAIN: albedo > 1" if hi > 1.0 else ""
        lines.append(f"  directional albedo min {lo:.4g}  max {hi:.4g} (theta_o 0-85 deg){flag}")
    lines.append(f"  reciprocity error  {s['reciprocity_error']:.4g} (relative RMS of f(wi,wo) - f(wo,wi))")
    lines.append(f"  all-zero cells     {s['zero_cells']} of {s['cells']}")
    if "confidence" in s:
        c = s["confidence"]
        lines.append(f"  confidence         min {c['min']:.3g}  mean {c['mean']:.3g}  invalid cells {c['invalid_cells']}")
    lines += _resample_lines(s.get("resample"))
    imp = s.get("import", {})
    if "negative_values" in imp:
        lines.append(f"  negative values    {imp['negative_values']} in the file (min {imp['min_value']:.4g}), "
                     f"{imp['negative_handling']}")
    if "invalid_samples" in imp:
        lines.append(f"  invalid samples    {imp['invalid_samples']} in the file (value 0, confidence 0)")
    if "node_reciprocity_error" in imp:
        lines.append(f"  node reciprocity   {imp['node_reciprocity_error']:.4g} (relative RMS on the file's grid)")
    if imp.get("repeated_theta_i_rows"):
        lines.append(f"  repeated rows      the last {imp['repeated_theta_i_rows']} theta_i rows repeat the one "
                     f"before them (extrapolated, not measured)")
    if imp.get("skipped_blocks"):
        lines.append(f"  skipped blocks     {', '.join(imp['skipped_blocks'])}")
    return "\n".join(lines)


def _resample_lines(r: dict[str, Any] | None) -> list[str]:
    """The resampling diagnostics stored with a resampled table."""
    if not r:
        return []
    inc = r.get("incident_interpolation", {})
    lines = [f"  resampled          {r['method']} (radius {r['radius']}) from {r['samples_used']} of "
             f"{r['samples']} samples, {r['incident_directions']} incident directions, {r['runs']} runs",
             f"  cells              {r['cells_measured_fraction']:.1%} measured, {r['cells_filled_fraction']:.1%} "
             f"filled (confidence < 1), mean confidence {r['confidence_mean']:.3f}",
             f"  residual vs raw    median {r['residual_vs_samples']['median']:.2%}  p95 "
             f"{r['residual_vs_samples']['p95']:.2%} (noise {r['noise_relative_median']:.2%})"]
    if r.get("curve_fit_chi2_mean") is not None:
        lines.append(f"  surface fits       chi^2 per point {r['curve_fit_chi2_mean']:.3f} (1 = at the noise level), "
                     f"Newton converged {r['newton_converged']:.1%}")
    if inc:
        loo = "  ".join(f"{k} {v:.2%}" for k, v in inc.get("self_leave_one_out_score", {}).items())
        lines.append(f"  across incidence   {inc['correspondence']} correspondence (leave-one-out score: {loo})")
    rows = r.get("albedo_per_incident", [])
    if rows:
        lines.append(f"  albedo per wi      max {r['albedo_max']:.4g}; theta_i phi_i (deg): albedo per channel")
        for row in rows:
            vals = " ".join(f"{x:.3f}" for x in row["albedo"])
            lines.append(f"                     {row['theta_i_deg']:5.1f} {row['phi_i_deg']:5.1f}: {vals}")
    return lines
