"""Compile the table lookup and render kernels once, into numba's on-disk cache, before the workers start.

On a fresh clone nothing is cached, and every numba kernel with ``cache=True`` compiles on
first use: a table lookup kernel takes ~20 s of CPU, the renderer's kernels ~35 s. Each
pytest-xdist worker is its own process, and both reach the same kernels within their first
minutes, so each compiled every kernel for itself. The
controller runs this script first (tests/conftest.py), in as many processes as there are workers,
each compiling its share; the workers then load the kernels from the cache in well under a second.

The kernels are compiled through the public entry points (:meth:`BrdfTable.eval`, ``coords``,
``eval_coords``, the latlong lookup, a render with the compiled wavefront), on tables made as
the tests make them, so the cached signatures are the ones the tests use (read-only float32
values, float64 directions).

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
    """(parameterization, what) pairs, the heaviest compiles first, one kernel each (the
    render job: the compiled wavefront's kernels, on the Mitsuba cross-validation scene)."""
    out = [("", "render")] + [(p, "eval") for p in SHAPES]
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
    if what == "render":
        render_tiny()
        return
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


def render_tiny() -> None:
    """A 4 x 4, 1-spp render of the cross-validation scene (a conductor and a Lambertian
    ground under a lat-long dome) with the compiled kernels."""
    import tempfile
    from pathlib import Path

    from usd_brdf.render import crossval
    from usd_brdf.render.render import render_scene
    from usd_brdf.render.scene import load_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer

    probe = Path(__file__).parent / "data" / "hdri" / "city.exr"
    with tempfile.TemporaryDirectory() as tmp:
        plain = crossval.plain_probe(probe, Path(tmp) / "city.exr")
        tracer = Tracer(load_scene(crossval.write_usd(Path(tmp) / "xval.usda", plain), overrides=crossval.models()))
        render_scene(tracer, RenderSettings(4, 4, 1, 0, 3, 1, kernel="numba"))


def main(share: int, of: int) -> None:
    for k, job in enumerate(jobs()):
        if k % of == share:
            run(*job)


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]))
