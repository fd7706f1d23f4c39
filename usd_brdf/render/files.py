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

from ..color.ocio import check_display_view, config_uri
from ..color.ocio import working_space as default_space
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
    partial: bool = False                            # stopped early: ``out`` is a partial render
    spp_done: int = 0
    state: Path | None = None                        # the resume state beside a partial ``out``

    def summary(self) -> str:
        s = self.settings
        if self.partial:
            if not self.spp_done:
                return "interrupted before the first chunk of samples finished: nothing written"
            return (f"interrupted: wrote the partial render {self.out} ({self.spp_done} of {s.spp} spp) "
                    f"and its resume state {self.state}")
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


def check_working_space(name: str | None, ocio: str | None = None) -> str | None:
    """The config's name of colour space ``name`` (aliases and roles accepted), checked to be
    a linear space the renderer can work in (a matrix away from ``scene_linear``); None stays None."""
    from ..color.ocio import get_config, matrix, working_space

    if name is None:
        return None
    def linear(space) -> bool:
        if space.isData():
            return False
        try:
            matrix(working_space(ocio), space.getName(), ocio)
        except UsdBrdfError:
            return False
        return True

    config = get_config(ocio)
    space = config.getColorSpace(name)
    if space is None or not linear(space):
        import PyOpenColorIO as OCIO

        scene = [s for s in config.getColorSpaces() if s.getReferenceSpaceType() == OCIO.REFERENCE_SPACE_SCENE]
        known = [s.getName() for s in scene if linear(s)]
        what = f"has no colour space {name!r}" if space is None else \
            f"{space.getName()!r} is not a linear colour space (render linear, view through --display)"
        raise UsdBrdfError(f"--working-space: {config_uri(ocio)} {what}; linear ones: {', '.join(known)}")
    return space.getName()


def render_to_file(scene: str | os.PathLike, out: str | os.PathLike, settings: RenderSettings,
                   camera: str | None = None, overrides: dict | None = None, aovs: list[str] | None = None,
                   ocio: str | None = None, render_context: str = "usdBrdf", display: str | os.PathLike | None = None,
                   display_name: str | None = None, view: str | None = None, progress_factory=None,
                   scheduler: str | None = None, workers: int | None = None, confine=None,
                   max_triangles: int = MAX_TRIANGLES, working_space: str | None = None, resume: bool = False,
                   stop=None, worker_threads: int = 1, checkpoint_s: float | None = None) -> Rendered:
    """Render ``scene`` into the EXR ``out`` (see the module docstring); ``overrides`` maps
    Material paths to analytic models, ``render_context`` is ``usdBrdf`` or ``universal``;
    ``confine`` lists the folders every file read must lie under (None: anywhere);
    ``working_space`` is an OCIO colour space (default: the config's ``scene_linear``).

    Once ``stop`` (a ``threading.Event``) is set the render ends at its next batch and
    writes a partial EXR and its resume state (:func:`.progressive.save_partial`);
    ``resume`` continues the partial render at ``out`` to the full ``spp``, refusing one
    of another scene or other settings. The result's ``partial`` says which happened.
    With ``checkpoint_s``, the partial EXR and its state are also written after the first
    chunk that ends ``checkpoint_s`` seconds after the last save, so a render killed
    outright (SIGKILL, a lost machine) resumes from there.
    """
    from .progressive import Accumulation, identity, load_partial, remove_state, save_partial
    from .render import scene_digest

    aovs = list(aovs or [])
    check_settings(settings, aovs)
    if workers is not None and workers < 1:
        raise UsdBrdfError(f"--workers: expected >= 1, found {workers}")
    if max_triangles < 1:
        raise UsdBrdfError(f"--max-triangles: expected >= 1, found {max_triangles}")
    check_scene_files(scene, confine, max_triangles)
    if (display_name or view) and not display:
        raise UsdBrdfError("--display-name/--view: they choose the --display PNG's transform; give --display PATH")
    if display:
        check_display_view(display_name, view, ocio)       # a typo is an error now, not after the render
    working = check_working_space(working_space, ocio)
    digest = scene_digest(scene)
    ident = identity(digest, settings, camera, overrides, render_context, working or default_space(ocio),
                     config_uri(ocio))
    acc = load_partial(out, ident) if resume else Accumulation(settings.spp)
    on_chunk = _checkpoints(out, scene, settings, ident, digest, render_context, ocio, checkpoint_s)
    token = TRIANGLE_LIMIT.set(max_triangles)
    try:
        result = render_file(scene, settings, camera=camera, overrides=overrides, aovs=aovs, ocio=ocio,
                             progress_factory=progress_factory, scheduler=scheduler, workers=workers,
                             working_space=working, render_context=render_context, accumulation=acc, stop=stop,
                             digest=digest, max_triangles=max_triangles, worker_threads=worker_threads,
                             on_chunk=on_chunk)
    finally:
        TRIANGLE_LIMIT.reset(token)
    if not result.complete:
        if acc.spp_done == 0:
            return Rendered(Path(out), settings, result.working_space, result.seconds, result.paths, partial=True,
                            spp_done=0)
        state = save_partial(out, acc, ident, metadata(result, scene, ocio))
        return Rendered(Path(out), settings, result.working_space, result.seconds, result.paths, partial=True,
                        spp_done=acc.spp_done, state=state)
    write_exr(out, result.image, metadata(result, scene, ocio), result.aovs)
    remove_state(out)
    shown = None
    if display:
        d, v = write_display_png(display, result.image, result.working_space, display_name, view, ocio)
        shown = (Path(display), d, v)
    return Rendered(Path(out), settings, result.working_space, result.seconds, result.paths, shown,
                    spp_done=settings.spp)


def _checkpoints(out, scene, settings: RenderSettings, ident: dict, digest: str, render_context: str, ocio,
                 every_s: float | None):
    """The ``on_chunk`` callback saving the partial render every ``every_s`` seconds (None: never)."""
    if every_s is None:
        return None
    import time

    from .progressive import save_partial
    from .render import RenderResult

    start = last = time.monotonic()

    def on_chunk(acc) -> None:
        nonlocal last
        now = time.monotonic()
        if acc.complete or now - last < every_s:
            return
        result = RenderResult(None, settings, now - start, ident["working_space"], digest, render_context=render_context)
        save_partial(out, acc, ident, metadata(result, scene, ocio))
        last = now

    return on_chunk
