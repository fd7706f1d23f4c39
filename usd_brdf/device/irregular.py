"""Scan plans shaped like real instruments' logs: irregular, sparse, holed.

Tidy plans (``assets/plans/standard.toml``) sweep the same evenly spaced azimuth
planes for every incident direction. Real measurements rarely look like that: the
operator picks the azimuths per incident direction, unevenly and not shared between
directions; isotropic samples are often measured over one half of the outgoing
hemisphere only; runs have holes of tens of degrees of theta_o where the sample
holder occluded the detector or readings failed; and there are few incident
directions. :func:`irregular_plan_text` writes such a plan as an ordinary TOML plan
(explicit ``planes_deg`` per incident direction, ``holes`` tables), seeded, so the
same call always writes the same file; ``tools/make_plans.py`` writes the shipped ones.
Positioning jitter is the simulator's (``Defects.jitter_deg``), not the plan's.
Angles in degrees, as in every plan file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IrregularScan:
    """How irregular a generated plan is; every range is ``(low, high)``, inclusive."""

    name: str
    incidents: tuple[tuple[float, float], ...]       # (theta_i, phi_i) in degrees
    planes: tuple[int, int] = (27, 34)               # azimuth planes per incident direction
    azimuth_span: tuple[float, float] = (0.0, 360.0)  # relative to phi_i + 180 deg, e.g. (0, 180) for half
    theta_o: tuple[float, float, float] = (0.0, 85.0, 5.0)   # start, stop, step of the detector sweep
    holes: tuple[int, int] = (1, 9)                   # holes per incident direction
    hole_width: tuple[float, float] = (20.0, 50.0)    # degrees of theta_o each hole spans
    hole_planes: tuple[int, int] = (1, 1)             # adjacent planes a hole covers
    seed: int = 0
    comment: str = ""


def irregular_azimuths(rng: np.random.Generator, n: int, span: tuple[float, float], phi_i: float) -> list[float]:
    """``n`` distinct, unevenly spaced azimuths (degrees in [0, 360)) over ``span``
    (relative to the specular plane ``phi_i + 180``): gaps of ``1.2 + Gamma(2)`` (in
    units normalised to the span: from under half the mean gap to about three times
    it, never closer than 0.37 of the mean), the edges of a half-hemisphere span always
    included (the incidence plane)."""
    lo, hi = span
    full = hi - lo >= 360.0 - 1e-9
    gaps = 1.2 + rng.gamma(2.0, 1.0, n if full else n - 1)
    edges = np.concatenate([[0.0], np.cumsum(gaps)])
    rel = lo + (hi - lo) * edges / edges[-1]
    rel = rel[:-1] + rng.uniform(0.0, 360.0 / n) if full else rel
    phi = np.mod(phi_i + 180.0 + rel, 360.0)
    return sorted({round(float(p), 2) % 360.0 for p in phi})


def _holes(rng: np.random.Generator, spec: IrregularScan, planes: list[float]) -> list[tuple[float, float, float, float]]:
    """Holes as (phi_lo, phi_hi, theta_lo, theta_hi) in degrees: each over 1-3 adjacent planes."""
    start, stop, _ = spec.theta_o
    out = []
    for _ in range(int(rng.integers(spec.holes[0], spec.holes[1] + 1))):
        width = rng.uniform(*spec.hole_width)
        t0 = rng.uniform(start, max(start, stop - width))
        k = int(rng.integers(0, len(planes)))
        m = int(rng.integers(spec.hole_planes[0], spec.hole_planes[1] + 1))
        chosen = [planes[(k + j) % len(planes)] for j in range(min(m, len(planes)))]
        lo, hi = (min(chosen), max(chosen)) if max(chosen) - min(chosen) < 180 else (chosen[0], chosen[0])
        out.append(((lo - 0.05) % 360.0, (hi + 0.05) % 360.0, round(t0, 1), round(t0 + width, 1)))
    return out


def irregular_plan_text(spec: IrregularScan) -> str:
    """The TOML scan plan of ``spec`` (see the module docstring)."""
    rng = np.random.default_rng(spec.seed)
    start, stop, step = spec.theta_o
    rows = [f"# {spec.comment}" if spec.comment else "# An irregular scan plan (usd_brdf.device.irregular).",
            "# Written by tools/make_plans.py; edit that, not this file.",
            "[plan]", f'name = "{spec.name}"',
            f"theta_o_deg = {{ start = {start}, stop = {stop}, step = {step} }}", ""]
    for theta_i, phi_i in spec.incidents:
        n = int(rng.integers(spec.planes[0], spec.planes[1] + 1))
        planes = irregular_azimuths(rng, n, spec.azimuth_span, phi_i)
        rows += ["[[incident]]", f"theta_deg = {theta_i}", f"phi_deg = {phi_i}",
                 "planes_deg = [" + ", ".join(f"{p:g}" for p in planes) + "]"]
        holes = _holes(rng, spec, planes)
        if holes:
            rows.append("holes = [")
            rows += [f"  {{ phi_deg = [{a:.2f}, {b:.2f}], theta_o_deg = [{c:g}, {d:g}] }}," for a, b, c, d in holes]
            rows.append("]")
        rows.append("")
    return "\n".join(rows)
