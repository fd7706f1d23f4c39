"""Benchmark: a 20,000-point scan through the simulator on a pseudo-terminal.

No artificial delay and no link faults. Reports samples/s and how the wall time
divides between waiting for the device (from writing a command to holding its
valid reply), the journal (append + fsync per sample) and the driver's own work
(the rest). The alternative a user would otherwise write is the same scan loop
with the samples kept in memory, without the fsynced journal: run in the same
process right after, its rate gives the cost of durability as a ratio.

Run: ``python benchmarks/bench_acquire.py [--points N]``; prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from usd_brdf.device.acquire import acquire, run_scan
from usd_brdf.device.driver import Reflectometer
from usd_brdf.device.plan import parse_plan


def plan_text(points: int) -> str:
    """At least ``points`` points: 10 incident directions, theta_o every 1 deg, enough planes."""
    per_plane = 81
    planes = max(1, math.ceil(points / (10 * per_plane)))
    rows = ["[plan]", 'name = "bench"', "theta_o_deg = { start = 0.0, stop = 80.0, step = 1.0 }", ""]
    plane_list = ", ".join(f"{360.0 * k / planes:.4f}" for k in range(planes))
    for k in range(10):
        rows += ["[[incident]]", f"theta_deg = {5.0 + 7.0 * k:.1f}", f"phi_deg = {36.0 * k:.1f}",
                 f"planes_deg = [{plane_list}]", ""]
    return "\n".join(rows)


class MemoryJournal:
    """The user's alternative: samples in a list, nothing made durable."""

    def __init__(self):
        self.records = []

    def done(self):
        return set()

    def append(self, record):
        self.records.append(record)


def start_simulator() -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "usd_brdf.cli", "device", "simulate", "--material",
                             "silk_lining", "--pty", "--outlier-rate", "0", "--seed", "1"],
                            stdout=subprocess.PIPE, text=True)
    return proc, proc.stdout.readline().strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20000)
    args = ap.parse_args()
    sim, url = start_simulator()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            plan = parse_plan(plan_text(args.points), Path(tmp) / "bench.toml")
            device = Reflectometer(url, timeout=1.0)
            t0 = time.perf_counter()
            result = acquire(device, plan, Path(tmp) / "scan")
            wall = time.perf_counter() - t0
            journal_s = result.stats["journal_write_s"]
            stats = dict(device.stats)
            device.stats["wait_s"] = 0.0
            t1 = time.perf_counter()
            run_scan(device, plan, MemoryJournal())
            wall_memory = time.perf_counter() - t1
            device.close()
    finally:
        sim.terminate()
        sim.wait(10)
    n = len(plan)
    device_s = stats["wait_s"]
    print(json.dumps({
        "benchmark": "acquire",
        "points": n,
        "samples_stored": result.samples,
        "samples_per_s": round(n / wall, 1),
        "share_waiting_for_device": round(device_s / wall, 3),
        "share_journal_fsync": round(journal_s / wall, 3),
        "share_driver": round(max(wall - device_s - journal_s, 0.0) / wall, 3),
        "memory_only_samples_per_s": round(n / wall_memory, 1),
        "durable_over_memory_ratio": round(wall_memory / wall, 3),
        "retries": stats["retries"],
    }))


if __name__ == "__main__":
    main()
