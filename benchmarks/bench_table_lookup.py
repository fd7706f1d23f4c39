"""Benchmark: BrdfTable.eval against scipy's RegularGridInterpolator, same data, same run.

1,000,000 random (wi, wo) pairs (uniform over the upper hemisphere, seeded) on a 4D
anisotropic RGB ``incidentOutgoing`` table of 16 x 32 x 32 x 64 cells tabulated
from the ``silk_lining`` model.

The alternative a user would otherwise write: convert the directions to angles with
numpy (:meth:`Parameterization.coords`), wrap the periodic axes and pad them with
their first node at +period, clamp the theta axes, and call
``RegularGridInterpolator(method="linear")``. Both sides start from the same
direction arrays. The machine is shared and noisy, so the two are timed in
alternating rounds (ours: best of ``--repeats``; scipy: one run) and the JSON line
reports the median over rounds of each throughput and of the per-round ratio, with
the lowest and highest ratio, and the maximum relative difference of the results.

Run: ``python benchmarks/bench_table_lookup.py [--queries N] [--rounds K] [--repeats R]``
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable

SHAPE = (16, 32, 32, 64)


def random_hemisphere(rng: np.random.Generator, n: int) -> np.ndarray:
    """Directions uniform in solid angle over the upper hemisphere, ``(n, 3)``."""
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def scipy_lookup(table: BrdfTable):
    """The RegularGridInterpolator path: numpy angles, periodic padding, theta clamping."""
    points, values = [], table.values.astype(np.float64)
    for k, axis in enumerate(table.axes):
        nodes = axis.values
        if axis.period is not None:
            nodes = np.append(nodes, nodes[0] + axis.period)
            values = np.concatenate([values, np.take(values, [0], axis=k)], axis=k)
        points.append(nodes)
    rgi = RegularGridInterpolator(points, values, method="linear")

    def run(wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        coords = table.param.coords(wi, wo)
        for k, axis in enumerate(table.axes):
            v = axis.values
            if axis.period is not None:
                coords[:, k] = v[0] + np.mod(coords[:, k] - v[0], axis.period)
            else:
                coords[:, k] = np.clip(coords[:, k], v[0], v[-1])
        return rgi(coords)

    return run


def best_time(fn, repeats: int) -> tuple[float, np.ndarray]:
    """Shortest wall time of ``repeats`` calls, and the last result."""
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=1_000_000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    table = BrdfTable.from_model(get_model("silk_lining"), "incidentOutgoing", SHAPE)
    rng = np.random.default_rng(20261214)
    wi, wo = random_hemisphere(rng, args.queries), random_hemisphere(rng, args.queries)
    table.eval(wi[:8], wo[:8])  # compile (or load the cached kernel) before timing
    reference = scipy_lookup(table)

    t_ours, t_scipy = [], []
    for _ in range(args.rounds):
        t, ours = best_time(lambda: table.eval(wi, wo), args.repeats)
        t_ours.append(t)
        t, theirs = best_time(lambda: reference(wi, wo), 1)
        t_scipy.append(t)
    ratios = np.array(t_scipy) / np.array(t_ours)
    rel = np.abs(ours - theirs) / np.maximum(np.abs(theirs), 1e-6)
    print(json.dumps({
        "benchmark": "table_lookup",
        "table": "incidentOutgoing " + "x".join(map(str, SHAPE)) + " RGB",
        "queries": args.queries,
        "rounds": args.rounds,
        "usd_brdf_lookups_per_s": round(args.queries / float(np.median(t_ours))),
        "scipy_rgi_lookups_per_s": round(args.queries / float(np.median(t_scipy))),
        "ratio": round(float(np.median(ratios)), 2),
        "ratio_min": round(float(ratios.min()), 2),
        "ratio_max": round(float(ratios.max()), 2),
        "max_rel_diff": float(rel.max()),
    }))


if __name__ == "__main__":
    main()
