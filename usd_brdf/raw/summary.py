"""What ``usd-brdf raw info`` reports about raw samples (angles shown in degrees)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .samples import Flag, RawSamples
from .structure import incident_directions

HOLE_FACTOR = 2.5  # a theta_o gap wider than this many median steps is a coverage hole


def _holes(theta: np.ndarray, step: float) -> list[list[float]]:
    gaps = np.diff(theta)
    where = np.flatnonzero(gaps > HOLE_FACTOR * step)
    return [[float(np.degrees(theta[k])), float(np.degrees(theta[k + 1]))] for k in where]


def _azimuth_deg(phi: float) -> float:
    """An azimuth in degrees, in [0, 360), rounded so that 359.99995 reads as 0."""
    return round(float(np.degrees(phi)), 2) % 360.0


def summarize_raw(samples: RawSamples) -> dict[str, Any]:
    groups = incident_directions(samples)
    steps = [np.median(np.diff(samples.theta_o[r.index])) for g in groups for r in g.runs if len(r.index) > 2]
    step = float(np.median(steps)) if steps else 0.0
    incidents = []
    for g in groups:
        planes = []
        for r in g.runs:
            t = samples.theta_o[r.index]
            planes.append({"phi_o_deg": _azimuth_deg(r.phi_o), "samples": len(r.index),
                           "theta_o_deg": [float(np.degrees(t.min())), float(np.degrees(t.max()))],
                           "holes_deg": _holes(t, step) if step > 0 else []})
        incidents.append({"theta_i_deg": float(np.degrees(g.theta_i)), "phi_i_deg": _azimuth_deg(g.phi_i),
                          "samples": len(g.index), "planes": planes})
    finite = np.isfinite(samples.values)
    ranges = {}
    for k, c in enumerate(samples.channels):
        v = samples.values[finite[:, k], k]
        ranges[c] = [float(v.min()), float(v.max())] if len(v) else [None, None]
    flags = {f.name.lower(): int(np.count_nonzero(samples.flags & f)) for f in Flag}
    prov = samples.provenance
    return {
        "samples": len(samples), "channels": list(samples.channels), "color_space": samples.color_space,
        "material": prov.get("material"), "device": prov.get("device"), "plan": prov.get("plan"),
        "theta_o_step_deg": float(np.degrees(step)),
        "incident_directions": incidents,
        "value_range": ranges,
        "non_finite_values": int((~finite).sum()),
        "flagged": flags,
        "missing_plan_points": len(prov.get("missing_points", [])),
    }


def format_raw_summary(name: str, s: dict[str, Any]) -> str:
    lines = [name, f"  samples            {s['samples']}  ({', '.join(s['channels'])}; {s['color_space']})"]
    for key in ("material", "device", "plan"):
        if s.get(key):
            lines.append(f"  {key:<18} {s[key]}")
    inc = s["incident_directions"]
    lines.append(f"  incident dirs      {len(inc)}  (theta_o step {s['theta_o_step_deg']:.3g} deg)")
    for g in inc:
        holes = sum(len(p["holes_deg"]) for p in g["planes"])
        az = ", ".join(f"{round(p['phi_o_deg']) % 360:.0f}" for p in g["planes"])
        lines.append(f"    theta_i {g['theta_i_deg']:5.1f}  phi_i {round(g['phi_i_deg'], 1) % 360:5.1f}: "
                     f"{g['samples']:5d} samples, "
                     f"{len(g['planes'])} planes (phi_o {az} deg)" + (f", {holes} holes" if holes else ""))
        for p in g["planes"]:
            for a, b in p["holes_deg"]:
                lines.append(f"      hole in plane phi_o {p['phi_o_deg']:.1f}: theta_o {a:.1f} to {b:.1f} deg")
    for c, (lo, hi) in s["value_range"].items():
        lines.append(f"  values {c:<11} " + ("none finite" if lo is None else f"min {lo:.4g}  max {hi:.4g} 1/sr"))
    lines.append(f"  non-finite values  {s['non_finite_values']}")
    flagged = ", ".join(f"{k} {v}" for k, v in s["flagged"].items())
    lines.append(f"  flagged            {flagged}")
    if s["missing_plan_points"]:
        lines.append(f"  missing points     {s['missing_plan_points']} plan points not measured (see provenance)")
    return "\n".join(lines)
