"""The demo's settings, constants and stage runner (shared by :mod:`.pipeline` and :mod:`.steps`)."""

from __future__ import annotations

import contextlib
import os
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UsdBrdfError
from ..progress import ProgressLines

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
        """The command line as a user would type it (see :meth:`show_path`), shell-quoted."""
        return shlex.join(["usd-brdf", *(self.show_path(a) for a in argv)])

    @contextlib.contextmanager
    def stage(self, name: str, command: str = ""):
        record = Stage(name, command)
        self.stages.append(record)
        self.echo(f"[{len(self.stages):2d}/{self.total}] {name} ...", flush=True)
        start = time.perf_counter()
        yield record
        record.seconds = time.perf_counter() - start
        self.echo(f"        {record.summary} ({record.seconds:.1f} s)", flush=True)

    def command(self, record: Stage, *argv) -> None:
        """Record the command line equivalent to a library call the stage makes (pasteable)."""
        shown = self.shown([str(a) for a in argv])
        record.command = (record.command + "\n" if record.command else "") + shown

    def progress(self, desc: str, unit: str):
        """A progress factory ``(total) -> bar`` for a library call: a line every 10 s under the stage."""
        return lambda total, initial=0: ProgressLines(total, f"        {desc}", unit, initial,
                                                      write=lambda line: self.echo(line, flush=True))

    def done(self, record: Stage, result):
        """``result.summary()`` is the stage's summary (paths inside the demo folder made relative)."""
        record.summary = result.summary().replace(str(self.work) + os.sep, "")
        return result
