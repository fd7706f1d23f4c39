"""Bracketed exposures to one linear HDR image: camera response recovery and merging.

**Response.** For display-encoded brackets (8- or 16-bit JPEG/PNG/TIFF), the camera
response is recovered with Debevec & Malik's method ("Recovering High Dynamic Range
Radiance Maps from Photographs", SIGGRAPH 1997), as OpenCV's photo module
implements it (``cv2.createCalibrateDebevec``). It solves for ``g(z) = ln E + ln t``
on 256 codes with a smoothness prior, on ``samples`` pixel positions spread over the
frame. 16-bit brackets are calibrated on their 8-bit quantisation, and the response
is interpolated for the merge. Linear EXR brackets need no response.

**Merge.** ``E = sum_k w(z_k) f^-1(z_k) / t_k / sum_k w(z_k)`` per pixel and channel.
The weight is Debevec's hat ``w(z) = min(z, 1 - z)`` on normalised codes, and is 0
within ``CLIP_MARGIN`` of black or white, so clipped and noise-floor values never
count. A pixel clipped in every exposure takes the darkest exposure's value, and is
counted in ``clipped``. The result is relative radiance (the response is pinned at its
mid code, see :func:`recover_response`); an absolute scale comes from plate calibration.

Exposure times come from a list file (one ``file seconds`` pair, or one number, per
line, in bracket order) or from each file's EXIF ``ExposureTime``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..readers import read_regular_text
from . import LightingError

CLIP_MARGIN = 2.0 / 255.0
DEBEVEC_SAMPLES = 400
DEBEVEC_LAMBDA = 30.0
MID_CODE = 128
MID_LINEAR = ((128 / 255 + 0.055) / 1.055) ** 2.4      # sRGB-decoded code 128: 0.2158


@dataclass(frozen=True)
class Bracket:
    images: list[np.ndarray]        # (H, W, 3) float32: codes in [0, 1] (encoded) or linear values (EXR)
    times: np.ndarray               # exposure times in seconds, one per image
    encoded: bool                   # True for display-encoded files (a response to recover)
    bits: int                       # 8, 16, or 32 (float)
    paths: list[str]


@dataclass(frozen=True)
class Merged:
    radiance: np.ndarray            # (H, W, 3) float32, relative scene-linear
    response: np.ndarray | None     # (256, 3) f^-1 at codes 0..255 (None for linear brackets)
    clipped: float                  # fraction of pixels clipped in every exposure
    times: np.ndarray


#: Exposure times outside this range (seconds) are not a camera's: 1/10,000,000 s to a day.
TIME_RANGE_S = (1e-7, 86400.0)
MAX_TIMES_BYTES = 1 << 20


def read_times(path: str | os.PathLike, files: list[str]) -> np.ndarray:
    """Exposure times from a list file: ``file seconds`` or ``seconds`` per line (fractions allowed)."""
    path = Path(path)
    text = read_regular_text(path, "exposure-time list", LightingError, MAX_TIMES_BYTES)
    lines = [ln.split("#")[0].strip() for ln in text.splitlines()]
    rows = [ln.split() for ln in lines if ln]
    by_name = {r[0]: r[1] for r in rows if len(r) == 2}
    values = []
    for k, f in enumerate(files):
        text = by_name.get(Path(f).name) or (rows[k][0] if k < len(rows) and len(rows[k]) == 1 else None)
        if text is None:
            raise LightingError(f"{path}: no exposure time for {Path(f).name} (line {k + 1})")
        values.append(_seconds(text, f"{path}: {Path(f).name}"))
    return np.array(values)


def _seconds(text: str, where: str) -> float:
    try:
        if "/" in text:
            num, den = text.split("/")
            value = float(num) / float(den)
        else:
            value = float(text)
    except (ValueError, ZeroDivisionError):
        raise LightingError(f"{where}: exposure time {text!r} is not a number of seconds") from None
    lo, hi = TIME_RANGE_S
    if not lo <= value <= hi:
        raise LightingError(f"{where}: exposure time {text} s outside {lo:g} to {hi:g} s")
    return value


def read_bracket(files: list[str | os.PathLike], times_file: str | os.PathLike | None = None,
                 max_pixels: int | None = None) -> Bracket:
    """The bracket's images (checked: distinct files, same size, same kind) and exposure times
    (from ``times_file``, else EXIF; each within :data:`TIME_RANGE_S`, all different)."""
    import OpenImageIO as oiio

    from ..imageio import MAX_PIXELS, read_rgb

    if len(files) < 2:
        raise LightingError(f"a bracket needs at least 2 exposures, found {len(files)}")
    seen = {}
    for f in files:
        key = os.path.realpath(f)
        if key in seen:
            raise LightingError(f"{f}: given twice in the bracket (also as {seen[key]})")
        seen[key] = f
    images, exif_times, kinds = [], [], set()
    for f in files:
        pixels, spec = read_rgb(f, "bracket exposure", LightingError, max_pixels or MAX_PIXELS)
        bits = 8 if spec.format in (oiio.UINT8, oiio.INT8) else 16 if spec.format in (oiio.UINT16, oiio.INT16) \
            else 32
        kinds.add(bits)
        images.append(pixels)
        t = spec.getattribute("ExposureTime") or spec.getattribute("Exif:ExposureTime")
        exif_times.append(_seconds(str(t), f"{f}: EXIF ExposureTime") if t else None)
    if len(kinds) != 1:
        raise LightingError(f"bracket mixes bit depths {sorted(kinds)}: {', '.join(map(str, files))}")
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise LightingError(f"bracket images differ in size: {sorted(s[:2] for s in shapes)}")
    if times_file is not None:
        times = read_times(times_file, [str(f) for f in files])
    elif all(t is not None for t in exif_times):
        times = np.array(exif_times)
    else:
        missing = [str(f) for f, t in zip(files, exif_times) if t is None]
        raise LightingError(f"{missing[0]}: no EXIF ExposureTime; give --times FILE")
    if len(set(times.tolist())) != len(times):
        raise LightingError(f"bracket: exposure times repeat: {times.tolist()}")
    bits = kinds.pop()
    return Bracket(images, times, bits != 32, bits, [str(f) for f in files])


def recover_response(images: list[np.ndarray], times: np.ndarray, samples: int = DEBEVEC_SAMPLES,
                     smoothness: float = DEBEVEC_LAMBDA) -> np.ndarray:
    """f^-1 (256, 3) at codes 0..255 (Debevec & Malik via OpenCV), normalised per channel to
    ``MID_LINEAR`` at code ``MID_CODE`` (the response is only known up to a scale)."""
    import cv2

    codes = [np.ascontiguousarray(np.round(np.clip(im, 0, 1) * 255)[:, :, ::-1]).astype(np.uint8) for im in images]
    calibrate = cv2.createCalibrateDebevec(samples=samples, lambda_=smoothness, random=False)
    response = np.asarray(calibrate.process(codes, np.asarray(times, np.float32)), dtype=np.float64)[:, 0, ::-1]
    # g is known up to a constant per channel: pin each channel's mid code to what the
    # sRGB decoding gives there, so an sRGB-like camera yields sRGB-like linear values.
    return response / response[MID_CODE] * MID_LINEAR


def merge(bracket: Bracket, response: np.ndarray | None = None) -> Merged:
    """The bracket merged to relative linear radiance (see the module docstring)."""
    if bracket.encoded and response is None:
        response = recover_response(bracket.images, bracket.times)
    h, w, _ = bracket.images[0].shape
    num = np.zeros((h, w, 3))
    den = np.zeros((h, w, 3))
    darkest = int(np.argmin(bracket.times))
    peak = max(float(im.max()) for im in bracket.images) if not bracket.encoded else 1.0
    for image, t in zip(bracket.images, bracket.times):
        z = image.astype(np.float64) / peak                    # normalised codes (linear EXRs: by the peak)
        weight = np.minimum(z, 1.0 - z)
        weight[(z <= CLIP_MARGIN) | (z >= 1.0 - CLIP_MARGIN)] = 0.0
        linear = _apply_response(z, response, bracket.bits) if bracket.encoded else z
        num += weight * linear / t
        den += weight
    radiance = num / np.maximum(den, 1e-300)
    never = den <= 0
    if np.any(never):
        z = bracket.images[darkest].astype(np.float64) / peak
        fallback = (_apply_response(z, response, bracket.bits) if bracket.encoded else z) / bracket.times[darkest]
        radiance[never] = fallback[never]
    if not bracket.encoded:
        radiance *= peak
    clipped = float(np.mean(np.all(never, axis=2)))
    return Merged(radiance.astype(np.float32), response, clipped, bracket.times)


def _apply_response(z: np.ndarray, response: np.ndarray, bits: int) -> np.ndarray:
    """f^-1 of normalised codes ``z`` in [0, 1]: linear between the 256 nodes of ``response``.
    8-bit codes sit on the nodes, so they are looked up rather than interpolated."""
    if bits == 8:
        codes = np.clip(np.rint(z * 255.0), 0, 255).astype(np.intp)
        return np.take_along_axis(response, codes.reshape(-1, 3), axis=0).reshape(z.shape)
    nodes = np.arange(256) / 255.0
    out = np.empty_like(z)
    for c in range(3):
        out[..., c] = np.interp(z[..., c], nodes, response[:, c])
    return out
