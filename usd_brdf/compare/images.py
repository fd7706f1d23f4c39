"""Reading the two sides of a comparison into the working colour space.

A render is a linear EXR (its colour space from ``usdBrdf:colorSpace``, else
``oiio:ColorSpace`` when the config knows it, else linear Rec.709); a photograph is
an 8- or 16-bit sRGB-encoded JPEG/PNG/TIFF (``sRGB Encoded Rec.709 (sRGB)``) or a
linear EXR. ``--cg-colorspace``/``--photo-colorspace`` override. Every read is
checked: OpenImageIO never raises, so ``has_error`` and ``None`` reads are errors
here, and a truncated or corrupt file never reaches the metrics.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..color.names import LINEAR_REC709
from ..imageio import MAX_PIXELS, read_rgb
from . import CompareError

SRGB_ENCODED = "sRGB Encoded Rec.709 (sRGB)"


@dataclass(frozen=True)
class LoadedImage:
    path: Path
    pixels: np.ndarray          # (H, W, 3) float32 in the working space, scene-linear
    source_space: str           # the colour space the file was read as
    working_space: str
    sha256: str
    bit_depth: str

    @property
    def size(self) -> tuple[int, int]:
        return self.pixels.shape[1], self.pixels.shape[0]


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_pixels(path: str | os.PathLike, what: str, max_pixels: int = MAX_PIXELS) -> tuple[np.ndarray, object]:
    """RGB float32 pixels (H, W, 3) as stored, and the OIIO spec; every failure is a CompareError.

    Images declaring more than ``max_pixels`` (:data:`usd_brdf.imageio.MAX_PIXELS`) are refused
    from their header; so are PNG and JPEG files cut before their end marker, and non-regular files."""
    return read_rgb(path, what, CompareError, max_pixels)


def default_space(spec, config) -> str:
    import OpenImageIO as oiio

    if spec.format in (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16):
        return SRGB_ENCODED
    for key in ("usdBrdf:colorSpace", "oiio:ColorSpace"):
        name = spec.get_string_attribute(key)
        if name and config.getColorSpace(name) is not None:
            return config.getColorSpace(name).getName()
        if name == "lin_ap1_scene":                       # OIIO's interop name for ACEScg
            return "ACEScg"
    return LINEAR_REC709


def load_image(path: str | os.PathLike, what: str, colorspace: str | None = None, ocio: str | None = None,
               working: str | None = None, max_pixels: int = MAX_PIXELS) -> LoadedImage:
    from ..color.ocio import ColorError, convert, get_config, working_space

    pixels, spec = read_pixels(path, what, max_pixels)
    config = get_config(ocio)
    space = colorspace or default_space(spec, config)
    working = working or working_space(ocio)
    try:
        linear = convert(pixels, space, working, ocio)
    except ColorError as exc:
        raise CompareError(f"{path}: {what}: {exc}") from None
    return LoadedImage(Path(path), linear, space, working, file_digest(Path(path)), str(spec.format))
