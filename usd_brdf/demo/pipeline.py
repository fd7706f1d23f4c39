"""The demo's stages, in order, each the command a TD would run (see :mod:`usd_brdf.demo`).

Every stage but the simulator and the photographer's camera calls the library
function behind a ``usd-brdf`` command, and records the equivalent command line
(shell-quoted, pasteable) for the index page; its summary is the result's
``summary()``, the line the command prints. Nothing parses printed text. The work happens
in a staging folder beside ``OUT_DIR`` that replaces it whole at the end: a failed
demo leaves the previous result (or nothing), never half of one.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import steps
from .runner import FULL, QUICK, DemoSettings, Runner, find_assets


def run_demo(out_dir: str | os.PathLike, quick: bool = False, assets: str | os.PathLike | None = None,
             echo=print) -> "DemoResult":
    """Run every stage into ``out_dir`` (replaced whole at the end); return the result.

    ``out_dir`` must be new, empty, or an earlier demo's folder, and must not hold the
    assets (:func:`usd_brdf.outputs.replaceable_dir`). The stages run in a staging folder
    beside it, which a failure removes and a later run sweeps if a kill left it.
    """
    from ..atomic import replace_dir, staging_dir
    from ..outputs import replaceable_dir

    assets = find_assets(assets)
    settings = QUICK if quick else FULL
    out_dir = replaceable_dir(Path(out_dir).resolve(), [assets], option="OUT_DIR")
    work = staging_dir(out_dir)
    try:
        summary = _stages(work, assets, settings, quick, echo)
        replace_dir(work, out_dir)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return DemoResult(out_dir, summary)


@dataclass(frozen=True)
class DemoResult:
    """The demo's outcome: ``summary`` is ``demo.json``; ``holds`` whether the point is shown."""

    out_dir: Path
    summary: dict

    @property
    def holds(self) -> bool:
        return bool(self.summary["point"]["holds"])

    def lines(self) -> list[str]:
        """The two lines ``usd-brdf demo`` ends with."""
        point = self.summary["point"]
        m, p, r = point["measured"], point["plastic"], point["ratios"]
        verdict = ("the measured material passes and beats the fallback" if self.holds else
                   "NOT SHOWN: the measured material does not pass with 2x lower FLIP and CIEDE2000")
        o = point.get("openpbr")
        openpbr = (f"OpenPBR: {o['verdict']} (FLIP {o['flip_mean']:.4f}, dE00 {o['de2000_mean']:.3f}); "
                   if o else "")
        return [f"measured: {m['verdict']} (FLIP {m['flip_mean']:.4f}, dE00 {m['de2000_mean']:.3f}); "
                f"UsdPreviewSurface: {p['verdict']} (FLIP {p['flip_mean']:.4f}, dE00 {p['de2000_mean']:.3f}); "
                + openpbr + f"best fallback/measured: FLIP {r['flip_mean']:.2f}x, dE00 {r['de2000_mean']:.2f}x",
                f"{verdict}; {self.summary['seconds']:.0f} s; open {self.out_dir / 'index.html'}"]


def _stages(work: Path, assets: Path, s: DemoSettings, quick: bool, echo) -> dict:
    start = time.perf_counter()
    run = Runner(work, len(steps.STAGES), echo)
    ctx = steps.Context(work, assets, s, run)
    with ctx.cleanup:                       # background processes end with the demo, whatever happens
        for step in steps.STAGES:
            step(ctx)
    point = steps.the_point(ctx)
    summary = {
        "mode": "quick" if quick else "full", "settings": asdict(s), "assets": str(assets),
        "seconds": time.perf_counter() - start, "point": point,
        "stages": [asdict(st) for st in run.stages], "artefacts": ctx.artefacts,
    }
    from .index import write_index

    write_index(work / "index.html", summary)
    (work / "demo.json").write_text(json.dumps(summary, indent=2, default=_jsonable))
    return summary


def _jsonable(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON: {type(value).__name__}")
