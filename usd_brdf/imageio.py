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
from .readers import check_inflation, open_regular

#: The most pixels an image read may declare (2^25, 33.5 M: 8K UHD, a 30 MP camera), checked
#: from the header before decoding; decoding takes 12 bytes a pixel. ``max_pixels`` raises it.
MAX_PIXELS = 1 << 25
#: Decoded pixels are float32 RGB.
DECODED_BYTES_PER_PIXEL = 12
#: Images decoding to at most 128 MiB (11 M pixels: a 4K plate or matte) are read whatever their
#: compression; larger ones may decode to at most MAX_IMAGE_INFLATION times their size on disk. Photographs
#: compress 5-60:1 against float RGB; a flat matte of 6K or more, or a bomb, beyond (raise ``max_pixels``).
FREE_DECODED_IMAGE_BYTES = 1 << 27
MAX_IMAGE_INFLATION = 256
#: How far from the end of a PNG or JPEG its end marker (IEND chunk, EOI) is looked for.
END_MARKER_WINDOW = 1 << 16
_END_MARKERS = {"png": b"IEND\xaeB`\x82", "jpeg": b"\xff\xd9"}


def check_end_marker(path: Path, format_name: str, what: str, error: type[Exception]) -> None:
    """A PNG must hold its whole IEND chunk, a JPEG its EOI marker, near the end: a file cut there still
    decodes, so OpenImageIO does not see it."""
    marker = _END_MARKERS.get(format_name)
    if marker is None:
        return
    with open_regular(path, what, error) as f:
        size = os.fstat(f.fileno()).st_size
        f.seek(max(0, size - END_MARKER_WINDOW))
        tail = f.read(END_MARKER_WINDOW)
    if marker not in tail:
        raise error(f"{path}: {what} is truncated: no {format_name.upper()} end marker ({marker!r})")


def _oiio_error(source) -> str:
    """OpenImageIO's pending error message of ``source`` (the module or an ImageInput/Output);
    a damaged file can make it bytes that are not UTF-8, which the binding cannot decode."""
    try:
        return source.geterror()
    except UnicodeDecodeError:
        return "(an error message that is not UTF-8)"


def read_rgb(path: str | os.PathLike, what: str, error: type[Exception],
             max_pixels: int = MAX_PIXELS, bomb_check: bool = True) -> tuple[np.ndarray, object]:
    """RGB float32 pixels (H, W, 3) as stored (grey repeated, alpha dropped) and the OIIO spec.

    ``bomb_check`` refuses a small file that decodes to far more than its size (see
    :data:`MAX_IMAGE_INFLATION`; a raised ``max_pixels`` lifts it too). Render textures skip it:
    a flat 4K texture is an ordinary asset, and the scene's own limits bound a render.

    Missing, unreadable, oversized (more than ``max_pixels``, from the header), corrupt or
    truncated files (a PNG or JPEG without its end marker too), files that are not regular
    files, and non-finite pixels raise ``error`` with a one-line message naming the file
    and ``what`` it is.
    """
    import OpenImageIO as oiio

    path = Path(path)
    if not path.exists():
        raise error(f"{path}: {what} not found")
    open_regular(path, what, error).close()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise error(f"{path}: {what} cannot be opened as an image: {_first_line(_oiio_error(oiio)) or 'unknown format'}")
    try:
        spec = inp.spec()
        if spec.width * spec.height > max_pixels or spec.width < 1 or spec.height < 1:
            raise error(f"{path}: {what} is {spec.width}x{spec.height}; expected 1..{max_pixels} pixels "
                        f"(raise the limit with max_pixels)")
        if bomb_check and max_pixels <= MAX_PIXELS:
            check_inflation(path, what, error, DECODED_BYTES_PER_PIXEL * spec.width * spec.height,
                            MAX_IMAGE_INFLATION, f"raise the limit above {MAX_PIXELS} pixels (--max-pixels, max_pixels)",
                            FREE_DECODED_IMAGE_BYTES)
        check_end_marker(path, inp.format_name(), what, error)
        pixels = inp.read_image(0, 0, 0, min(spec.nchannels, 3), oiio.FLOAT)
        if pixels is None or inp.has_error:
            raise error(f"{path}: {what} is corrupt or truncated: {_first_line(_oiio_error(inp)) or 'pixels unreadable'}")
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, -1)
    if pixels.shape[2] < 3:
        pixels = np.repeat(pixels[:, :, :1], 3, axis=2)
    if not np.all(np.isfinite(pixels)):
        raise error(f"{path}: {what} has non-finite pixels")
    return pixels, spec


def _first_line(text: str) -> str:
    return (text or "").strip().splitlines()[0][:300] if (text or "").strip() else ""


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
            raise error(f"{path}: cannot create an image writer: {_oiio_error(oiio)}")
        ok = out.open(str(tmp), spec) and out.write_image(pixels)
        err = _oiio_error(out)
        out.close()
        if not ok:
            raise error(f"{path}: image write failed: {err}")
