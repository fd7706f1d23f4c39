"""Reading and writing images with OpenImageIO, checked.

OpenImageIO never raises: a corrupt or truncated file shows only as ``has_error`` or
a ``None`` read. :func:`read_rgb` turns every such case into the caller's error class
with the file's name, and :func:`write_image` writes atomically
(:func:`usd_brdf.atomic.atomic_path`), so no reader sees half a file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .atomic import atomic_path

MAX_PIXELS = 16384 * 16384


def read_rgb(path: str | os.PathLike, what: str, error: type[Exception]) -> tuple[np.ndarray, object]:
    """RGB float32 pixels (H, W, 3) as stored (grey repeated, alpha dropped) and the OIIO spec.

    Missing, unreadable, oversized, corrupt or truncated files and non-finite pixels
    raise ``error`` with a one-line message naming the file and ``what`` it is.
    """
    import OpenImageIO as oiio

    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {what} not found")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise error(f"{path}: {what} cannot be opened as an image: {oiio.geterror() or 'unknown format'}")
    try:
        spec = inp.spec()
        if spec.width * spec.height > MAX_PIXELS or spec.width < 1 or spec.height < 1:
            raise error(f"{path}: {what} is {spec.width}x{spec.height}; expected 1..{MAX_PIXELS} pixels")
        pixels = inp.read_image(0, 0, 0, min(spec.nchannels, 3), oiio.FLOAT)
        if pixels is None or inp.has_error:
            raise error(f"{path}: {what} is corrupt or truncated: {inp.geterror() or 'pixels unreadable'}")
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, -1)
    if pixels.shape[2] < 3:
        pixels = np.repeat(pixels[:, :, :1], 3, axis=2)
    if not np.all(np.isfinite(pixels)):
        raise error(f"{path}: {what} has non-finite pixels")
    return pixels, spec


def write_image(path: str | os.PathLike, pixels: np.ndarray, pixel_format, channels: tuple[str, ...] | None = None,
                attributes: dict | None = None, error: type[Exception] = OSError) -> None:
    """``pixels`` (H, W, C) to ``path`` (format from the extension), atomically.

    ``attributes`` become header metadata: strings and ints as they are, anything else
    as JSON (OIIO drops doubles and long int arrays from EXR headers).
    """
    import OpenImageIO as oiio

    path = Path(path)
    pixels = np.ascontiguousarray(pixels)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, pixel_format)
    if channels:
        spec.channelnames = tuple(channels)
    for key, value in (attributes or {}).items():
        spec.attribute(key, value if isinstance(value, (str, int)) else json.dumps(value))
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise error(f"{path}: cannot create an image writer: {oiio.geterror()}")
        ok = out.open(str(tmp), spec) and out.write_image(pixels)
        err = out.geterror()
        out.close()
        if not ok:
            raise error(f"{path}: image write failed: {err}")
