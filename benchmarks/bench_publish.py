"""Benchmark: publishing at shot scale.

First times the two fits publish runs on every table, each on its own: the
UsdPreviewSurface fit (``fit_preview``) and the OpenPBR Surface fit (``fit_openpbr``, the
mtlx context; issue 19's target: both together <= 0.5 s a material), with their mean
errors. Then publishes N materials (default 200: tables tabulated from the shipped models with
varied tints, 18 x 36 x 90 isotropic RGB, so each carries a different preview fit),
binds them all into one shot of N meshes whose geometry sits in a payload (one
override layer, the shot composed once), then opens the bound shot once and resolves
every material's table through its reference, version variant and interface
connection, checking each resolved file exists. Nothing reloads a stage per material.

Reports the time of each phase and per material (the fits also in this process's CPU
seconds, and the load average: other work on the machine skews wall times); one JSON line
on stdout (a Markdown table with ``--markdown``). Run:
``python benchmarks/bench_publish.py [--materials N] [--fits-only]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from usd_brdf.models import get_model
from usd_brdf.models.openpbr_fit import fit_openpbr
from usd_brdf.models.preview import fit_preview
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import write_table
from usd_brdf.usd import register
from usd_brdf.usd.bind import bind_all
from usd_brdf.usd.material import measured_inputs
from usd_brdf.usd.publish import publish

MODELS = ["silk_lining", "cotton_shirt", "wool_suit", "ggx_alpha_0.1"]


def make_tables(folder: Path, n: int) -> list[Path]:
    rng = np.random.default_rng(0)
    tables = []
    for i in range(n):
        table = BrdfTable.from_model(get_model(MODELS[i % len(MODELS)]), "incidentOutgoingIsotropic", (18, 36, 90))
        tint = rng.uniform(0.4, 1.0, 3)
        table = dataclasses.replace(table, values=(table.values * tint).astype(table.values.dtype))
        path = folder / f"fabric_{i:03d}.exr"
        write_table(table, path)
        tables.append(path)
    return tables


def write_shot(folder: Path, n: int) -> Path:
    """A shot whose N cloth meshes sit in one payload."""
    meshes = "".join(f"""
    def Mesh "Cloth_{i:03d}"
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [({i}, 0, 0), ({i + 1}, 0, 0), ({i + 1}, 1, 0), ({i}, 1, 0)]
    }}""" for i in range(n))
    (folder / "geo.usda").write_text(f'#usda 1.0\n(\n    defaultPrim = "Geo"\n)\ndef Xform "Geo"\n{{{meshes}\n}}\n')
    shot = folder / "shot.usda"
    shot.write_text('#usda 1.0\n(\n    defaultPrim = "Shot"\n)\ndef Xform "Shot" (\n    kind = "assembly"\n)\n{\n'
                    '    def Xform "Geo" (\n        prepend payload = @./geo.usda@\n    )\n    {\n    }\n}\n')
    return shot


def resolve_all(layer: Path) -> tuple[int, float]:
    """Open the bound shot once; resolve every bound material's table; (count, seconds)."""
    from pxr import Usd, UsdGeom, UsdShade

    start = time.perf_counter()
    stage = Usd.Stage.Open(str(layer), Usd.Stage.LoadAll)
    if stage.GetCompositionErrors():
        raise SystemExit(f"{layer}: composition errors: {stage.GetCompositionErrors()[:3]}")
    resolved = 0
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
            inputs = measured_inputs(material)
            if inputs.table is None or not inputs.table.is_file():
                raise SystemExit(f"{prim.GetPath()}: table @{inputs.table_authored}@ does not resolve")
            resolved += 1
    return resolved, time.perf_counter() - start


def time_fits(tables: list[Path]) -> dict:
    """Each fit on each table, timed on its own (wall and this process's CPU seconds per
    material) with its mean error; the compiled kernels are loaded (one tiny fit) first."""
    from usd_brdf.table.formats import read_table

    loaded = [read_table(t) for t in tables]
    fit_preview(loaded[0].eval, pairs=200)
    fit_openpbr(loaded[0].eval, pairs=200)                  # numba's cache load / compile, not a fit's time
    out = {}
    for name, fit in (("preview", fit_preview), ("openpbr", fit_openpbr)):
        start, cpu = time.perf_counter(), time.process_time()
        errors = [fit(t.eval).error for t in loaded]
        out[f"{name}_fit_per_material_s"] = round((time.perf_counter() - start) / len(loaded), 3)
        out[f"{name}_fit_cpu_per_material_s"] = round((time.process_time() - cpu) / len(loaded), 3)
        out[f"{name}_fit_error_mean"] = round(float(np.mean(errors)), 4)
    out["both_fits_per_material_s"] = round(out["preview_fit_per_material_s"] + out["openpbr_fit_per_material_s"], 3)
    out["load_average_1min"] = round(os.getloadavg()[0], 2)      # other work on the machine skews the times
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", type=int, default=200)
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--fits-only", action="store_true", help="time the two fits only (no publish, bind, resolve)")
    args = parser.parse_args(argv)
    n = args.materials
    register()
    if args.fits_only:
        with tempfile.TemporaryDirectory() as tmp:
            fits = time_fits(make_tables(Path(tmp), n))
        print(json.dumps({"materials": n, **fits}))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "tables").mkdir()
        (tmp / "shot").mkdir()
        tables = make_tables(tmp / "tables", n)
        fits = time_fits(tables)
        start = time.perf_counter()
        published = [publish(t, t.stem, tmp / "assets") for t in tables]
        t_publish = time.perf_counter() - start
        shot = write_shot(tmp / "shot", n)
        start = time.perf_counter()
        bindings = [(p.root_layer, [f"/Shot/Geo/Cloth_{i:03d}"]) for i, p in enumerate(published)]
        bind_all(shot, bindings, tmp / "shot" / "bind.usda")
        t_bind = time.perf_counter() - start
        count, t_resolve = resolve_all(tmp / "shot" / "bind.usda")
    if count != n:
        raise SystemExit(f"resolved {count} tables, expected {n}")
    result = {"materials": n, **fits, "publish_s": round(t_publish, 2), "publish_per_material_s": round(t_publish / n, 3),
              "bind_s": round(t_bind, 3), "open_and_resolve_s": round(t_resolve, 3),
              "resolve_per_material_ms": round(1000 * t_resolve / n, 3)}
    print(json.dumps(result))
    if args.markdown:
        print("\n| phase | total (s) | per material |\n|---|---|---|")
        print(f"| UsdPreviewSurface fit alone | | {fits['preview_fit_per_material_s']:.3f} s "
              f"(CPU {fits['preview_fit_cpu_per_material_s']:.3f} s) |")
        print(f"| OpenPBR Surface fit alone | | {fits['openpbr_fit_per_material_s']:.3f} s "
              f"(CPU {fits['openpbr_fit_cpu_per_material_s']:.3f} s) |")
        print(f"| load average (1 min) | {fits['load_average_1min']} | |")
        print(f"| publish (both fits + copy + layers + .mtlx) | {t_publish:.1f} | {t_publish / n:.3f} s |")
        print(f"| bind (one override layer) | {t_bind:.2f} | {1000 * t_bind / n:.1f} ms |")
        print(f"| open shot + resolve every table | {t_resolve:.2f} | {1000 * t_resolve / n:.1f} ms |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
