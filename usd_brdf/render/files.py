"""The render stage as a file function: a USD stage to a linear EXR (and a display PNG).

:func:`render_to_file` writes the beauty in the OCIO working space with the render's
metadata (:func:`usd_brdf.render.render.metadata`), the AOV layers asked for, and
optionally a display-referred PNG through an OCIO display/view. ``approve`` and the
demo render through it too.

Before the stage is composed, its files are checked (:mod:`.scene_files`): only
regular, readable layers, no cycle, nothing outside the ``confine`` folders when given
(``render --confine DIR``), and no array or scene beyond ``max_triangles``
(:data:`~.scene_meshes.MAX_TRIANGLES`, ``--max-triangles``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..color.ocio import check_display_view
from ..errors import UsdBrdfError
from .film import write_display_png, write_exr
from .render import metadata, render_file
from .scene_files import check_scene_files
from .scene_meshes import MAX_TRIANGLES, TRIANGLE_LIMIT
from .tracer import RenderSettings

AOVS = ("albedo", "normal", "depth")
MAX_PIXELS = 16384 * 16384


@dataclass(frozen=True)
class Rendered:
    """What :func:`render_to_file` wrote."""

    out: Path
    settings: RenderSettings
    working_space: str
    seconds: float
    paths: int
    display: tuple[Path, str, str] | None = None     # the PNG, its OCIO display and view

    def summary(self) -> str:
        s = self.settings
        shown = f", {self.display[0]} ({self.display[1]} / {self.display[2]})" if self.display else ""
        rate = self.paths / max(self.seconds, 1e-9)
        return (f"wrote {self.out}{shown}: {s.width}x{s.height}, {s.spp} spp, seed {s.seed}, {self.working_space}; "
                f"{self.seconds:.1f} s ({rate / 1e6:.2f} M samples/s)")


def check_settings(settings: RenderSettings, aovs: list[str]) -> None:
    """Refuse a frame size, sample count or AOV name the renderer cannot honour."""
    if settings.width < 1 or settings.height < 1 or settings.width * settings.height > MAX_PIXELS:
        raise UsdBrdfError(f"--res: expected 1..16384 pixels each way, found {settings.width} {settings.height}")
    if settings.spp < 1:
        raise UsdBrdfError(f"--spp: expected >= 1, found {settings.spp}")
    if settings.max_depth < 0:
        raise UsdBrdfError(f"--max-depth: expected >= 0, found {settings.max_depth}")
    if settings.threads < 1:
        raise UsdBrdfError(f"--threads: expected >= 1, found {settings.threads}")
    unknown = sorted(set(aovs) - set(AOVS))
    if unknown:
        raise UsdBrdfError(f"--aov: unknown {', '.join(unknown)}; known: {', '.join(AOVS)}")


def render_to_file(scene: str | os.PathLike, out: str | os.PathLike, settings: RenderSettings,
                   camera: str | None = None, overrides: dict | None = None, aovs: list[str] | None = None,
                   ocio: str | None = None, render_context: str = "usdBrdf", display: str | os.PathLike | None = None,
                   display_name: str | None = None, view: str | None = None, progress_factory=None,
                   scheduler: str | None = None, workers: int | None = None, confine=None,
                   max_triangles: int = MAX_TRIANGLES) -> Rendered:
    """Render ``scene`` into the EXR ``out`` (see the module docstring); ``overrides`` maps
    Material paths to analytic models, ``render_context`` is ``usdBrdf`` or ``universal``;
    ``confine`` lists the folders every file read must lie under (None: anywhere)."""
    aovs = list(aovs or [])
    check_settings(settings, aovs)
    if workers is not None and workers < 1:
        raise UsdBrdfError(f"--workers: expected >= 1, found {workers}")
    if max_triangles < 1:
        raise UsdBrdfError(f"--max-triangles: expected >= 1, found {max_triangles}")
    check_scene_files(scene, confine, max_triangles)
    if display:
        check_display_view(display_name, view, ocio)       # a typo is an error now, not after the render
    token = TRIANGLE_LIMIT.set(max_triangles)
    try:
        result = render_file(scene, settings, camera=camera, overrides=overrides, aovs=aovs, ocio=ocio,
                             progress_factory=progress_factory, scheduler=scheduler, workers=workers,
                             render_context=render_context)
    finally:
        TRIANGLE_LIMIT.reset(token)
    write_exr(out, result.image, metadata(result, scene, ocio), result.aovs)
    shown = None
    if display:
        d, v = write_display_png(display, result.image, result.working_space, display_name, view, ocio)
        shown = (Path(display), d, v)
    return Rendered(Path(out), settings, result.working_space, result.seconds, result.paths, shown)
