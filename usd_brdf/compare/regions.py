"""Regions of interest: the whole frame (under the optional mask) and named rectangles.

``--mask MASK.png``: pixels with value > 0.5 (first channel, normalised) take part
in every region; ``--roi NAME=x,y,w,h`` in pixels from the top-left corner.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from . import CompareError

ROI = re.compile(r"^([A-Za-z_][A-Za-z0-9_-]*)=(\d+),(\d+),(\d+),(\d+)$")


@dataclass(frozen=True)
class Region:
    name: str
    mask: np.ndarray            # (H, W) bool
    rect: tuple[int, int, int, int] | None = None

    @property
    def pixels(self) -> int:
        return int(self.mask.sum())


def parse_roi(text: str, width: int, height: int) -> tuple[str, tuple[int, int, int, int]]:
    m = ROI.match(text.strip())
    if not m:
        raise CompareError(f"--roi: expected NAME=x,y,w,h (pixels), found {text!r}")
    name, (x, y, w, h) = m.group(1), map(int, m.groups()[1:])
    if w < 1 or h < 1 or x + w > width or y + h > height:
        raise CompareError(f"--roi {name}: {x},{y},{w},{h} does not fit the {width}x{height} image")
    return name, (x, y, w, h)


def load_mask(path, width: int, height: int) -> np.ndarray:
    from .images import read_pixels

    pixels, spec = read_pixels(path, "mask")
    if (spec.width, spec.height) != (width, height):
        raise CompareError(f"{path}: mask is {spec.width}x{spec.height}, the images are {width}x{height}")
    return pixels[:, :, 0] > 0.5


def build_regions(width: int, height: int, rois: list[str], mask: np.ndarray | None) -> list[Region]:
    base = np.ones((height, width), bool) if mask is None else mask
    regions = [Region("frame", base)]
    for text in rois:
        name, (x, y, w, h) = parse_roi(text, width, height)
        if name == "frame" or any(r.name == name for r in regions):
            raise CompareError(f"--roi {name}: the name is used twice (or is the reserved 'frame')")
        m = np.zeros_like(base)
        m[y:y + h, x:x + w] = True
        regions.append(Region(name, m & base, (x, y, w, h)))
    for r in regions:
        if r.pixels == 0:
            raise CompareError(f"region {r.name}: no pixels (outside the mask)")
    return regions
