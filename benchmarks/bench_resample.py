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

Irregular scans (``assets/plans/irregular_*.toml``, shaped like real instrument logs:
uneven azimuths chosen per incident direction, holes of 10-50 deg of theta_o, 8-9
incident directions, 0.1 deg positioning jitter; the coating over one half of the
outgoing hemisphere only): silk_lining, cotton_shirt and wool_suit on the fabric plan,
the isotropic ``coating`` on the coating plan, resampled by both methods onto grids
whose incident nodes are the measured directions (``--isotropic auto``), with
``held_out`` as above and ``last_station``: the table at the samples of the scan's last
theta_o station against the truth. ``nurbs_over_scattered`` gives the ratios.

Speed: the silk scan into the 18 x 36 x 90 x 180 anisotropic RGB table
(``theta_i=0:85:5,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2``) by both methods in
the same run, with their ratio. Run: ``python benchmarks/bench_resample.py
[--materials ...] [--methods nurbs] [--only tidy|irregular] [--quick]``; prints one JSON line (and a Markdown table with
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
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.edit.outliers import detect_outliers
from usd_brdf.models import get_model
from usd_brdf.raw import Flag, RawSamples
from usd_brdf.resample import accuracy, parse_grid, resample
from usd_brdf.resample.grid import build_grid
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


IRREGULAR = {"irregular_fabric": ["silk_lining", "cotton_shirt", "wool_suit"], "irregular_coating": ["coating"]}


def cleaned(material: str, plan, jitter_deg: float | None = None) -> RawSamples:
    defects = Defects() if jitter_deg is None else Defects(jitter_deg=jitter_deg)
    raw, _ = simulate_raw(material, plan.points, seed=1, defects=defects)
    hit = detect_outliers(raw)
    return raw.with_flags(raw.flags | np.where(hit, int(Flag.AUTO_OUTLIER), 0).astype(np.uint32))


def accuracy_row(material: str, raw, grid: str, workers: int, methods=("nurbs", "scattered")) -> dict:
    param, axes = parse_grid(grid)
    model = get_model(material)
    scans = prepare_scan(raw)
    incidents = [(s.theta_i, s.phi_i) for s in scans]
    row = {}
    for method in methods:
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


def measured_grid(plan, isotropic: bool):
    """A grid whose incident nodes are the plan's incident directions (degrees)."""
    theta = sorted({round(float(np.degrees(p.theta_i)), 3) for p in plan.points})
    phi = sorted({round(float(np.degrees(p.phi_i)), 3) % 360.0 for p in plan.points})
    if isotropic:
        return build_grid({"theta_i": theta, "theta_o": "0:89:1", "delta_phi": "0:180:2"})
    return build_grid({"theta_i": theta, "phi_i": phi, "theta_o": "0:89:1", "phi_o": "0:360:2"})


def irregular_row(material: str, plan, workers: int, n: int = 2000) -> dict:
    """Held-out and last-station errors of both methods on an irregular scan."""
    raw = cleaned(material, plan, jitter_deg=0.1)
    model = get_model(material)
    param, axes = measured_grid(plan, isotropic=plan.name == "irregular_coating")
    incidents = [(s.theta_i, s.phi_i) for s in prepare_scan(raw)]
    row = {"samples": len(raw)}
    for method in ("nurbs", "scattered"):
        t0 = time.perf_counter()
        table = resample(raw, param, axes, method=method, workers=workers)
        info = table.provenance["resample"]
        row[method] = {
            "held_out": accuracy.summary(accuracy.held_out_error(table, model, incidents, n=n, seed=1)),
            "last_station": accuracy.summary(accuracy.last_station_error(table, model, raw)),
            "seconds": round(time.perf_counter() - t0, 2), "fallback": info["fallback"],
            "isotropic": info["isotropy"]["isotropic"],
        }
    row["nurbs_over_scattered"] = {f"{k}_{q}": round(row["nurbs"][k][q] / row["scattered"][k][q], 3)
                                   for k in ("held_out", "last_station") for q in ("median", "p95")}
    return row


def irregular_markdown(results: dict) -> str:
    rows = ["| plan | material | method | held-out median | held-out p95 | last-station median | last-station p95 |",
            "|---" * 7 + "|"]
    pct = lambda x: f"{100 * x:.2f}%"
    for plan, by_material in results.items():
        for material, row in by_material.items():
            for method in ("nurbs", "scattered"):
                r = row[method]
                rows.append(f"| {plan} | {material} | {method} | {pct(r['held_out']['median'])} | "
                            f"{pct(r['held_out']['p95'])} | {pct(r['last_station']['median'])} | "
                            f"{pct(r['last_station']['p95'])} |")
    return "\n".join(rows)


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
    ap.add_argument("--only", choices=("tidy", "irregular"), help="run only the tidy or the irregular scans")
    ap.add_argument("--methods", nargs="+", default=["nurbs", "scattered"], choices=["nurbs", "scattered"],
                    help="the tidy accuracy rows of these methods only (the speed ratio needs both)")
    args = ap.parse_args()
    if args.only == "irregular":
        irregular = {name: {m: irregular_row(m, load_plan(REPO / f"assets/plans/{name}.toml"), args.workers)
                            for m in materials} for name, materials in IRREGULAR.items()}
        if args.markdown:
            print(irregular_markdown(irregular), file=sys.stderr)
        print(json.dumps({"irregular": irregular}))
        return 0
    plan = parse_plan(QUICK_PLAN, Path("quick.toml")) if args.quick else load_plan(REPO / "assets/plans/dense.toml")
    grid = "theta_i=0:60:30,phi_i=0:360:90,theta_o=0:89:1,phi_o=0:360:2" if args.quick else EXACT_GRID
    results = {m: accuracy_row(m, cleaned(m, plan), grid, args.workers, args.methods) for m in args.materials}
    speed_grid = "theta_i=0:60:10,phi_i=0:360:30,theta_o=0:89:2,phi_o=0:360:4" if args.quick else SPEED_GRID
    result = {"plan": plan.name, "accuracy": results}
    if len(args.methods) == 2:
        result["speed"] = speed(cleaned("silk_lining", plan), args.workers, speed_grid)
    if args.only is None and not args.quick:
        result["irregular"] = {name: {m: irregular_row(m, load_plan(REPO / f"assets/plans/{name}.toml"), args.workers)
                                      for m in materials} for name, materials in IRREGULAR.items()}
    if args.markdown:
        print(markdown(results), file=sys.stderr)
        if "irregular" in result:
            print(irregular_markdown(result["irregular"]), file=sys.stderr)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
