"""The light-probe stages as file functions: merge a bracket, unwrap mirror balls.

Each returns a frozen result whose ``summary()`` is the line the CLI prints; the
headers written are those of :mod:`usd_brdf.lighting.headers`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..color.names import LINEAR_REC709
from ..imageio import MAX_PIXELS, read_rgb, write_image
from . import LightingError
from .hdr import merge, read_bracket
from .headers import BRACKET, PROBE, linear_rgb, probe_record
from .mirrorball import Ball, detect_ball, fill, unwrap
from .mirrorball import merge as merge_views


@dataclass(frozen=True)
class MergedBracket:
    out: Path
    exposures: int
    stops: float
    encoded: bool            # 8/16-bit encoded inputs: the response was recovered
    clipped: float           # fraction of pixels clipped in every exposure

    def detail(self) -> str:
        how = "response recovered (Debevec-Malik)" if self.encoded else "linear inputs"
        return (f"{self.exposures} exposures over {self.stops:.1f} stops, {how}; "
                f"{self.clipped:.3%} of pixels clipped in every exposure")

    def summary(self) -> str:
        return f"wrote {self.out}: {self.detail()}"


def _finite_radiance(image: np.ndarray, what: str) -> None:
    """Refuse to write radiance that is not finite and non-negative (a bad time or exposure)."""
    bad = ~np.isfinite(image) | (image < 0)
    if bad.any():
        raise LightingError(f"{what}: {int(bad.sum())} values not finite or negative; nothing written")


def merge_bracket_file(bracket: list[str | os.PathLike], out: str | os.PathLike, times: str | os.PathLike | None = None,
                       color_space: str = LINEAR_REC709, figures: str | os.PathLike | None = None,
                       max_pixels: int | None = None) -> MergedBracket:
    """Merge bracketed exposures into one linear HDR EXR (``usdBrdf:bracket`` header).

    ``times`` is a times file (``file seconds`` or ``seconds`` per line; default EXIF);
    ``figures`` a folder for ``response.png`` and ``exposures.png``.
    """
    import OpenImageIO as oiio

    b = read_bracket(bracket, times, max_pixels)
    merged = merge(b)
    _finite_radiance(merged.radiance, f"{out}: the merged bracket")
    record = {"files": [Path(f).name for f in b.paths], "times_s": b.times.tolist(), "bits": b.bits,
              "clipped_fraction": merged.clipped,
              "response": None if merged.response is None else merged.response.tolist()}
    write_image(out, merged.radiance, oiio.FLOAT, ("R", "G", "B"), linear_rgb(color_space, BRACKET, record))
    if figures:
        from ..viz.lighting import exposures_figure, response_figure

        Path(figures).mkdir(parents=True, exist_ok=True)
        if merged.response is not None:
            response_figure(merged.response, Path(figures) / "response.png")
        exposures_figure(merged.radiance, Path(figures) / "exposures.png", color_space)
    return MergedBracket(Path(out), len(b.images), float(np.log2(b.times.max() / b.times.min())), b.encoded,
                         merged.clipped)


@dataclass(frozen=True)
class BallView:
    """One mirror-ball image and where the ball is: ``center`` (x, y) and ``radius`` in pixels,
    or both None to detect it; ``view_dir`` the world direction the camera looked along."""

    path: str
    center: tuple[float, float] | None = None
    radius: float | None = None
    view_dir: tuple[float, float, float] = (0.0, 0.0, -1.0)


@dataclass(frozen=True)
class UnwrappedProbe:
    out: Path
    width: int
    filled: float
    detected: tuple[str, ...]       # one line per ball found by detection

    def notes(self) -> list[str]:
        return list(self.detected)

    def detail(self) -> str:
        return f"{self.width}x{self.width // 2} lat-long, {self.filled:.1%} filled (blind spot and rim)"

    def summary(self) -> str:
        return f"wrote {self.out}: {self.detail()}"


def _ball(image: np.ndarray, view: BallView, found: list[str]) -> Ball:
    if (view.center is None) != (view.radius is None):
        raise LightingError(f"{view.path}: give both --center X,Y and --radius R, or neither (to detect the ball)")
    if view.center is None:
        centre, r = detect_ball(image)
        found.append(f"{Path(view.path).name}: ball at {centre[0]:.1f},{centre[1]:.1f} radius {r:.1f} (detected)")
        return Ball(centre, r, view.view_dir)
    return Ball(view.center, float(view.radius), view.view_dir)


MAX_WIDTH = 16384


def unwrap_probe_file(views: list[BallView], out: str | os.PathLike, width: int = 1024, reflectance: float = 1.0,
                      color_space: str = LINEAR_REC709, mask_out: str | os.PathLike | None = None,
                      figure: str | os.PathLike | None = None, max_pixels: int | None = None) -> UnwrappedProbe:
    """Unwrap one or two mirror-ball HDRs into a UsdLux lat-long probe (``usdBrdf:probe``).

    A second view, shot from another direction, fills the first one's blind spot; the
    directions no view saw are filled smoothly (:func:`usd_brdf.lighting.mirrorball.fill`).
    """
    import OpenImageIO as oiio

    if not (isinstance(width, int) and 8 <= width <= MAX_WIDTH and width % 2 == 0):
        raise LightingError(f"--width: expected an even number of pixels from 8 to {MAX_WIDTH}, found {width}")
    if not 0.0 < reflectance <= 1.0:
        raise LightingError(f"--reflectance: expected 0 < R <= 1, found {reflectance}")
    found: list[str] = []
    parts = []
    for k, view in enumerate(views):
        photo, _ = read_rgb(view.path, "mirror-ball image" if k == 0 else "second mirror-ball image", LightingError,
                            max_pixels or MAX_PIXELS)
        _finite_radiance(photo, str(view.path))
        parts.append(unwrap(photo, _ball(photo, view, found), width, reflectance=reflectance))
    result = merge_views(parts) if len(parts) > 1 else parts[0]
    probe = fill(result)
    filled = float(1.0 - result.valid.mean())
    write_image(out, probe, oiio.FLOAT, ("R", "G", "B"),
                linear_rgb(color_space, PROBE, probe_record([str(v.path) for v in views], filled, reflectance)))
    if mask_out:
        write_image(mask_out, result.valid.astype(np.uint8) * 255, oiio.UINT8)
    if figure:
        from ..viz.lighting import probe_figure

        probe_figure(probe, result.valid, figure, color_space)
    return UnwrappedProbe(Path(out), width, filled, tuple(found))
