"""The demo's stages, in order, each the command a TD would run (see :mod:`usd_brdf.demo`).

Every stage but the simulator and the photographer's camera is a ``usd-brdf``
command, run in this process exactly as the command line runs it (its exit status
checked), so the index page can show the command for each stage. The work happens
in a staging folder beside ``OUT_DIR`` that replaces it whole at the end: a failed
demo leaves the previous result (or nothing), never half of one.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UsdBrdfError

MATERIAL = "silk"
MATERIAL_PRIM = f"/Shot/Materials/{MATERIAL}"
CLOTH_PRIM = "/Shot/Geo/Cloth"
PRESET = "silk_lining"


class DemoError(UsdBrdfError):
    """A demo stage failed; the message names the stage and the command."""


@dataclass(frozen=True)
class DemoSettings:
    """What differs between ``--quick`` and the full demo."""

    plan: str                     # assets/plans/<plan>.toml
    grid: str                     # resample grid (degrees start:stop:step)
    res: int                      # approval frame, square, pixels
    spp: int                      # samples per pixel of the two CG renders
    photo_spp: int                # samples per pixel of the ground-truth render behind the plate
    ball_px: int                  # the mirror-ball photographs' size
    probe_width: int              # the reconstructed lat-long probe's width


FULL = DemoSettings("standard", "theta_i=0:75:5,phi_i=0:360:7.5,theta_o=0:85:2.5,phi_o=0:360:5",
                    256, 512, 1024, 1536, 1024)
QUICK = DemoSettings("demo_quick", FULL.grid, 128, 512, 1024, 1024, 512)


@dataclass
class Stage:
    name: str
    command: str
    seconds: float = 0.0
    summary: str = ""
    outputs: list[str] = field(default_factory=list)


def find_assets(explicit: str | os.PathLike | None = None) -> Path:
    """The shipped assets folder: ``explicit``, else ``./assets``, else the source tree's."""
    candidates = [Path(explicit)] if explicit else [Path("assets"), Path(__file__).resolve().parents[2] / "assets"]
    for c in candidates:
        if (c / "shot" / "shot.usda").is_file():
            return c.resolve()
    raise DemoError(f"{candidates[0]}: not a usd_brdf assets folder (no shot/shot.usda); run from the "
                    f"repository root or pass --assets")


class Runner:
    """Runs the stages in order, prints one progress line per stage, keeps their record."""

    def __init__(self, work: Path, total: int, echo=print):
        self.work = work
        self.total = total
        self.echo = echo
        self.stages: list[Stage] = []

    def rel(self, path: Path | str) -> str:
        return os.path.relpath(path, self.work)

    def show_path(self, arg) -> str:
        """A path as a user would type it: relative to the demo folder inside it, else to
        the current directory inside that, else as it is."""
        text = str(arg)
        if not Path(text).is_absolute():
            return text
        for base in (self.work, Path.cwd()):
            if text == str(base) or text.startswith(str(base) + os.sep):
                return os.path.relpath(text, base)
        return text

    def shown(self, argv) -> str:
        """The command line as a user would type it (see :meth:`show_path`)."""
        return "usd-brdf " + " ".join(self.show_path(a) for a in argv)

    @contextlib.contextmanager
    def stage(self, name: str, command: str = ""):
        record = Stage(name, command)
        self.stages.append(record)
        self.echo(f"[{len(self.stages):2d}/{self.total}] {name} ...", flush=True)
        start = time.perf_counter()
        yield record
        record.seconds = time.perf_counter() - start
        self.echo(f"        {record.summary} ({record.seconds:.1f} s)", flush=True)

    def cli(self, record: Stage, *argv, ok=(0,)) -> tuple[int, str]:
        """Run ``usd-brdf argv`` in this process; its stdout is the stage's summary."""
        from ..cli import main

        argv = [str(a) for a in argv]
        shown = self.shown(argv)
        record.command = (record.command + "\n" if record.command else "") + shown
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(argv)
        text = out.getvalue().replace(str(self.work) + os.sep, "")
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if rc not in ok:
            errors = [ln for ln in err.getvalue().replace("\r", "\n").splitlines() if "error" in ln.lower()]
            raise DemoError(f"stage {record.name}: `{shown}` exited {rc}: "
                            f"{(errors or lines or ['no message'])[-1]}")
        record.summary = lines[-1] if lines else ""
        return rc, text


@contextlib.contextmanager
def simulator(preset: Path, log: Path, timeout: float = 30.0):
    """The reflectometer simulator as a separate process on a loopback port; yields its URL.

    Its output goes to ``log`` (a pipe nobody reads would fill and stall it); the URL
    is the first line it writes.
    """
    with open(log, "w", encoding="utf-8") as sink:
        proc = subprocess.Popen([sys.executable, "-m", "usd_brdf.cli", "device", "simulate", "--preset",
                                 str(preset), "--listen", "127.0.0.1:0"], stdout=sink, stderr=subprocess.STDOUT,
                                text=True)
    try:
        deadline = time.monotonic() + timeout
        url = ""
        while not url.startswith("socket://"):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise DemoError(f"the device simulator did not start: {log.read_text().strip() or 'no output'}")
            time.sleep(0.05)
            url = (log.read_text().splitlines() or [""])[0].strip()
        yield url, proc.pid
    finally:
        stop(proc)


def stop(proc: subprocess.Popen) -> None:
    """End a background process: terminate, and kill it if it has not gone in 5 s."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_demo(out_dir: str | os.PathLike, quick: bool = False, assets: str | os.PathLike | None = None,
             echo=print) -> dict:
    """Run every stage into ``out_dir`` (replaced whole at the end); return the summary.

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
    return summary


def _stages(work: Path, assets: Path, s: DemoSettings, quick: bool, echo) -> dict:
    from . import steps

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
