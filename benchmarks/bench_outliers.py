"""Benchmark: automatic outlier detection (``clean``) on the irregular scan plans.

Issue 16, point 6: with injected outliers (rates 0.2% to 2%, noise 1%, 0.1 deg
positioning jitter), precision and recall >= 0.95 on the irregular scans of
``assets/plans/irregular_*.toml``; on an outlier-free irregular scan at most 0.5% of
the samples flagged; genuine specular-peak and grazing samples never flagged.

For each plan and material (silk_lining, cotton_shirt and wool_suit on the fabric plan,
the isotropic ``coating`` on the half-hemisphere coating plan), ``--seeds`` simulated
scans per rate, each scored against the simulator's truth:

- ``precision`` = true flags / flags, ``recall`` = true flags / injected outliers, per
  scan (their mean and minimum) and pooled over the scans of a rate (sums of counts);
- ``peak_flags``: genuine samples within 4 deg of the mirror direction that were flagged;
- ``grazing_flags``: genuine samples at theta_o > 75 deg that were flagged;
- ``clean``: the fraction of an outlier-free scan's samples flagged (one per seed).

Seeds are ``seed * 100 + rate * 1e4`` (``tests/edit/test_outliers.py`` uses some of the
same scans). Run: ``python benchmarks/bench_outliers.py [--plans ...] [--seeds N]
[--rates ...] [--markdown]``; prints one JSON line (and a Markdown table with
``--markdown``, to stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from usd_brdf.device.plan import load_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.edit.outliers import detect_outliers
from usd_brdf.frames import spherical_to_direction

REPO = Path(__file__).resolve().parents[1]
PLANS = {"irregular_fabric": ["silk_lining", "cotton_shirt", "wool_suit"], "irregular_coating": ["coating"]}
RATES = [0.002, 0.005, 0.01, 0.02]
PEAK_DEG = 4.0        # genuine samples this close to the mirror direction are the specular peak
GRAZING_DEG = 75.0    # genuine samples beyond this theta_o are grazing


def score(raw, truth, flagged: np.ndarray) -> dict:
    """Counts of one scan: injected, flagged, true flags, flagged peak and grazing samples."""
    true = np.array([k is not None for k in truth["outlier"]])
    wi = spherical_to_direction(raw.theta_i, raw.phi_i)
    wo = spherical_to_direction(raw.theta_o, raw.phi_o)
    mirror = wi * np.array([-1.0, -1.0, 1.0])
    peak = (np.degrees(np.arccos(np.clip(np.sum(mirror * wo, axis=1), -1, 1))) < PEAK_DEG) & ~true
    grazing = (np.degrees(raw.theta_o) > GRAZING_DEG) & ~true
    return {"samples": len(raw), "injected": int(true.sum()), "flagged": int(flagged.sum()),
            "true_flags": int((flagged & true).sum()), "peak_flags": int((flagged & peak).sum()),
            "grazing_flags": int((flagged & grazing).sum())}


def _ratio(a: int, b: int) -> float:
    return a / b if b else 1.0


def rate_row(material: str, plan, rate: float, seeds: int) -> dict:
    scans = []
    for seed in range(1, seeds + 1):
        raw, truth = simulate_raw(material, plan.points, seed=seed * 100 + int(rate * 1e4),
                                  defects=Defects(noise=0.01, outlier_rate=rate, jitter_deg=0.1))
        s = score(raw, truth, detect_outliers(raw))
        s["precision"], s["recall"] = _ratio(s["true_flags"], s["flagged"]), _ratio(s["true_flags"], s["injected"])
        scans.append(s)
    tot = {k: sum(s[k] for s in scans) for k in ("injected", "flagged", "true_flags", "peak_flags", "grazing_flags")}
    p, r = [s["precision"] for s in scans], [s["recall"] for s in scans]
    return {"rate": rate, "scans": len(scans), "samples": scans[0]["samples"], **tot,
            "precision_mean": float(np.mean(p)), "precision_min": float(np.min(p)),
            "recall_mean": float(np.mean(r)), "recall_min": float(np.min(r)),
            "precision_pooled": _ratio(tot["true_flags"], tot["flagged"]),
            "recall_pooled": _ratio(tot["true_flags"], tot["injected"]),
            "per_scan": [{"precision": round(a, 4), "recall": round(b, 4)} for a, b in zip(p, r)]}


def clean_row(material: str, plan, seeds: int) -> dict:
    fractions, peak, grazing = [], 0, 0
    for seed in range(1, seeds + 1):
        raw, truth = simulate_raw(material, plan.points, seed=seed,
                                  defects=Defects(noise=0.01, outlier_rate=0.0, jitter_deg=0.1))
        s = score(raw, truth, detect_outliers(raw))
        fractions.append(s["flagged"] / s["samples"])
        peak, grazing = peak + s["peak_flags"], grazing + s["grazing_flags"]
    return {"scans": seeds, "flagged_fraction_max": float(np.max(fractions)),
            "flagged_fraction_mean": float(np.mean(fractions)), "peak_flags": peak, "grazing_flags": grazing}


def markdown(results: dict) -> str:
    rows = ["| plan | material | injected | precision mean (min) | recall mean (min) | pooled precision / recall "
            "| peak flags | grazing flags |", "|---" * 8 + "|"]
    for plan, by_material in results.items():
        for material, res in by_material.items():
            for r in res["rates"]:
                rows.append(f"| {plan} | {material} | {100 * r['rate']:g}% | {r['precision_mean']:.3f} "
                            f"({r['precision_min']:.3f}) | {r['recall_mean']:.3f} ({r['recall_min']:.3f}) | "
                            f"{r['precision_pooled']:.3f} / {r['recall_pooled']:.3f} | {r['peak_flags']} | "
                            f"{r['grazing_flags']} |")
            c = res["clean"]
            rows.append(f"| {plan} | {material} | 0 | flagged {100 * c['flagged_fraction_mean']:.2f}% "
                        f"(max {100 * c['flagged_fraction_max']:.2f}%) | | | {c['peak_flags']} | {c['grazing_flags']} |")
    return "\n".join(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", nargs="+", default=list(PLANS), choices=list(PLANS))
    ap.add_argument("--materials", nargs="+", help="only these materials (default: each plan's)")
    ap.add_argument("--rates", nargs="+", type=float, default=RATES)
    ap.add_argument("--seeds", type=int, default=8, help="scans per rate (and outlier-free scans)")
    ap.add_argument("--markdown", action="store_true", help="also print the table (to stderr)")
    args = ap.parse_args()
    results = {}
    for name in args.plans:
        plan = load_plan(REPO / "assets" / "plans" / f"{name}.toml")
        results[name] = {m: {"rates": [rate_row(m, plan, rate, args.seeds) for rate in args.rates],
                             "clean": clean_row(m, plan, args.seeds)}
                         for m in PLANS[name] if not args.materials or m in args.materials}
    if args.markdown:
        print(markdown(results), file=sys.stderr)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
