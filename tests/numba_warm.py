"""Compile the table lookup kernels once, into numba's on-disk cache, before the workers start.

On a fresh clone nothing is cached, and every numba kernel with ``cache=True`` compiles on first
use: a parallel table kernel takes 30-90 s. Each pytest-xdist worker is its own process, and both
reach the same kernels within their first minutes, so each compiled every kernel for itself. The
controller runs this script first (tests/conftest.py), in as many processes as there are workers,
each compiling its share; the workers then load the kernels from the cache in well under a second.

The kernels are compiled through the public entry points (:meth:`BrdfTable.eval`, ``coords``,
``eval_coords``, the latlong lookup), on tables made as the tests make them, so the cached
signatures are the ones the tests use (read-only float32 values, float64 directions).

Usage: ``python -m tests.numba_warm SHARE OF`` compiles the SHARE-th of OF parts (0-based).
"""

from __future__ import annotations

import sys

import numpy as np

from usd_brdf.table.lookup import KIND

#: Each parameterization's table shape for the warm-up (any small shape gives the same signatures).
SHAPES = {"incidentOutgoing": (3, 4, 3, 4), "halfDifference": (3, 3, 3, 4),
          "incidentOutgoingIsotropic": (3, 4, 4), "halfDifferenceIsotropic": (3, 3, 4)}


def jobs() -> list[tuple[str, str]]:
    """(parameterization, what) pairs, the heaviest compiles first, one kernel each."""
    out = [(p, "eval") for p in SHAPES]
    out += [("incidentOutgoing", "coords"), ("incidentOutgoingIsotropic", "coords"),
            ("incidentOutgoing", "eval_coords"), ("incidentOutgoingIsotropic", "eval_coords"), ("", "latlong")]
    assert {p for p, _ in out if p} == set(KIND)
    return out


def run(parameterization: str, what: str) -> None:
    """Call one entry point once on a small input (compiling it or loading it from the cache)."""
    from usd_brdf.models import get_model
    from usd_brdf.table import BrdfTable

    rng = np.random.default_rng(0)
    d = rng.normal(size=(2, 64, 3))
    d[..., 2] = np.abs(d[..., 2])
    wi, wo = d / np.linalg.norm(d, axis=-1, keepdims=True)
    if what == "latlong":
        from usd_brdf.latlong import lookup

        lookup(np.ones((8, 16, 3), np.float32), wi)
        return
    table = BrdfTable.from_model(get_model("lambert"), parameterization, SHAPES[parameterization])
    if what == "eval":
        table.eval(wi, wo)
    elif what == "coords":
        table.coords(wi, wo)
    else:
        table.eval_coords(table.coords(wi, wo))


def main(share: int, of: int) -> None:
    for k, job in enumerate(jobs()):
        if k % of == share:
            run(*job)


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]))
