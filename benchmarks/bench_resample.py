"""Benchmark: resampling simulated scans, NURBS against the scattered-data baseline.

Accuracy: for each material, the shipped dense scan plan (41 incident directions,
36 planes, theta_o every 2.5 deg: ~51,000 samples) through the device simulator
(1% noise, 0.2% outliers, 5 deg retro-reflection blind spot), cleaned with the
automatic outlier detection, resampled by both methods onto a grid whose incident
nodes are the measured directions, and compared with the ground-truth model:

- ``held_out``: random outgoing directions (theta_o <= 80 deg) at the measured
  incident directions;
- ``leave_one_out``: each measured direction (theta_i 15-60 deg) interpolated from
  the others with the correspondence the method chose;
- ``random_incident``: random incident and outgoing directions (what renders see).

Speed: the silk scan into the 18 x 36 x 90 x 180 anisotropic RGB table
(``theta_i=0:85:5,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2``) by both methods in
the same run, with their ratio. Run: ``python benchmarks/bench_resample.py
[--materials ...] [--quick]``; prints one JSON line (and a Markdown table with
``--markdown``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from usd_brdf.device.plan import load_plan, parse_plan
from usd_brdf.device.simulator import simulate_raw
from usd_brdf.edit.outliers import detect_outliers
from usd_brdf.models import get_model
from usd_brdf.raw import Flag, RawSamples
from usd_brdf.resample import accuracy, parse_grid, resample
from usd_brdf.resample.incident import IncidentInterpolator
from usd_brdf.resample.pipeline import measure_incidents
from usd_brdf.resample.scan import prepare_scan

REPO = Path(__file__).resolve().parents[1]
MATERIALS = ["silk_lining", "cotton_shirt", "wool_suit", "ggx_alpha_0.1"]
EXACT_GRID = "theta_i=0:75:15,phi_i=0:360:45,theta_o=0:89:1,phi_o=0:360:2"
SPEED_GRID = "theta_i=0:85:5,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2"
QUICK_PLAN = """[plan]
name = "quick-bench"
theta_o_deg = { start = 0.0, stop = 85.0, step = 5.0 }
""" + "".join(f"""
[[incident]]
theta_deg = {t}
phi_deg = {p}
planes_deg = [{", ".join(str(float(x)) for x in range(0, 360, 20))}]
""" for t, p in [(0.0, 0.0), (30.0, 0.0), (30.0, 90.0), (30.0, 180.0), (30.0, 270.0), (60.0, 0.0),
                 (60.0, 90.0), (60.0, 180.0), (60.0, 270.0)])


def cleaned(material: str, plan) -> RawSamples:
    raw, _ = simulate_raw(material, plan.points, seed=1)
    hit = detect_outliers(raw)
    return raw.with_flags(raw.flags | np.where(hit, int(Flag.AUTO_OUTLIER), 0).astype(np.uint32))


def accuracy_row(material: str, raw, grid: str, workers: int) -> dict:
    param, axes = parse_grid(grid)
    model = get_model(material)
    scans = prepare_scan(raw)
    incidents = [(s.theta_i, s.phi_i) for s in scans]
    row = {}
    for method in ("nurbs", "scattered"):
        t0 = time.perf_counter()
        table = resample(raw, param, axes, method=method, workers=workers)
        seconds = time.perf_counter() - t0
        info = table.provenance["resample"]
        corr = info["incident_interpolation"]["correspondence"]
        measured, _ = measure_incidents(scans, param, axes, method, "log", workers, False)
        loo = accuracy.leave_one_out(measured, model, n=1500, seed=2, correspondence=corr,
                                     keep=lambda m: np.radians(10) < m.theta_i < np.radians(65))
        row[method] = {
            "held_out": accuracy.summary(accuracy.held_out_error(table, model, incidents, n=2000, seed=1)),
            "leave_one_out": accuracy.summary(loo),
            "random_incident": accuracy.summary(accuracy.random_incident_error(
                IncidentInterpolator(measured, corr), model, n_wi=40, n_wo=1500, seed=3)),
            "correspondence": corr, "seconds": round(seconds, 2),
            "cells_measured_fraction": info["cells_measured_fraction"],
        }
    return row


def speed(raw, workers: int, grid: str) -> dict:
    param, axes = parse_grid(grid)
    out = {"samples": len(raw), "table_shape": [len(a) for a in axes], "workers": workers}
    for method in ("nurbs", "scattered"):
        t0 = time.perf_counter()
        resample(raw, param, axes, method=method, workers=workers)
        out[f"{method}_seconds"] = round(time.perf_counter() - t0, 2)
    out["scattered_over_nurbs"] = round(out["scattered_seconds"] / out["nurbs_seconds"], 2)
    return out


def markdown(results: dict) -> str:
    rows = ["| material | method | held-out median | held-out p95 | leave-one-out median | leave-one-out p95 "
            "| random wi median | random wi p95 | correspondence |", "|---" * 9 + "|"]
    pct = lambda x: f"{100 * x:.2f}%"
    for material, row in results.items():
        for method, r in row.items():
            rows.append(f"| {material} | {method} | {pct(r['held_out']['median'])} | {pct(r['held_out']['p95'])} | "
                        f"{pct(r['leave_one_out']['median'])} | {pct(r['leave_one_out']['p95'])} | "
                        f"{pct(r['random_incident']['median'])} | {pct(r['random_incident']['p95'])} | "
                        f"{r['correspondence']} |")
    return "\n".join(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--materials", nargs="+", default=MATERIALS)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--quick", action="store_true", help="a 9-direction scan at 5 deg steps and a small grid")
    ap.add_argument("--markdown", action="store_true", help="also print the accuracy table (to stderr)")
    args = ap.parse_args()
    plan = parse_plan(QUICK_PLAN, Path("quick.toml")) if args.quick else load_plan(REPO / "assets/plans/dense.toml")
    grid = "theta_i=0:60:30,phi_i=0:360:90,theta_o=0:89:1,phi_o=0:360:2" if args.quick else EXACT_GRID
    results = {m: accuracy_row(m, cleaned(m, plan), grid, args.workers) for m in args.materials}
    speed_grid = "theta_i=0:60:10,phi_i=0:360:30,theta_o=0:89:2,phi_o=0:360:4" if args.quick else SPEED_GRID
    result = {"plan": plan.name, "accuracy": results, "speed": speed(cleaned("silk_lining", plan), args.workers,
                                                                      speed_grid)}
    if args.markdown:
        print(markdown(results), file=sys.stderr)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
