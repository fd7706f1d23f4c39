"""Lat-long (equirectangular) images of the sphere of directions: the one home of the convention.

The convention is UsdLux DomeLight's, the OpenEXR lat-long map. In the map's frame
(the dome's frame, +Y the top pole), pixel column ``x`` of a ``W`` x ``H`` image is
longitude ``pi - 2 pi (x + 0.5) / W`` and row ``y`` (row 0 at the top) latitude
``pi/2 - pi (y + 0.5) / H``; latitude 0, longitude 0 is +Z and longitude +pi/2 is +X:

    d = (cos(lat) sin(lon), sin(lat), cos(lat) cos(lon))

Texture coordinates ``(u, v)`` in [0, 1] run with the columns and rows (``u = (x +
0.5) / W`` at a pixel centre). Values are looked up bilinearly between pixel
centres, wrapping in longitude and clamping in latitude (as Mitsuba 3's envmap).
A pixel covers the solid angle ``(2 pi / W) (pi / H) cos(lat)`` sr (no other cosine).

The per-direction kernels (:func:`direction_to_uv`, :func:`uv_to_direction`,
:func:`bilinear`) are numba functions for other kernels to inline; :func:`directions`,
:func:`lookup` and :func:`read_latlong` work on whole arrays. The render's
importance-sampled environment (:mod:`usd_brdf.render.environment`) and the
mirror-ball unwrapping (:mod:`usd_brdf.lighting.mirrorball`) both build on this module.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import SceneError


def directions(width: int, height: int) -> np.ndarray:
    """Unit directions ``(H, W, 3)`` at the pixel centres, in the map's frame."""
    lon = np.pi - 2.0 * np.pi * (np.arange(width) + 0.5) / width
    lat = 0.5 * np.pi - np.pi * (np.arange(height) + 0.5) / height
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    return np.stack([np.cos(la) * np.sin(lo), np.sin(la), np.cos(la) * np.cos(lo)], axis=-1)


def lookup(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bilinear values ``(N, 3)`` of an ``(H, W, 3)`` lat-long image at unit directions
    ``d`` ``(N, 3)`` given in the map's frame (float64)."""
    h, w = image.shape[:2]
    flat = np.ascontiguousarray(image, dtype=np.float32).reshape(-1, 3)
    out = np.empty((len(d), 3))
    _lookup(flat, w, h, np.ascontiguousarray(d, np.float64), out)
    return out


def read_latlong(path: str, error: type[Exception] = SceneError) -> np.ndarray:
    """An RGB lat-long image ``(H, W, 3)`` float32, linear as stored (negatives clipped to 0),
    read with OpenImageIO; an unreadable file raises ``error``."""
    from .imageio import read_rgb

    pixels, _ = read_rgb(path, "lat-long image", error)
    return np.maximum(pixels, 0.0)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def direction_to_uv(x, y, z):
    """Texture coordinates ``(u, v)`` of the unit direction ``(x, y, z)`` (map's frame), and
    ``cos(lat)`` (the pixel's solid-angle factor)."""
    lon = np.arctan2(x, z)
    lat = np.arcsin(min(max(y, -1.0), 1.0))
    return (np.pi - lon) / (2.0 * np.pi), (0.5 * np.pi - lat) / np.pi, np.cos(lat)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def uv_to_direction(u, v):
    """The unit direction ``(x, y, z)`` (map's frame) at texture coordinates ``(u, v)``, and ``cos(lat)``."""
    lon = np.pi - 2.0 * np.pi * u
    lat = 0.5 * np.pi - np.pi * v
    cl = np.cos(lat)
    return cl * np.sin(lon), np.sin(lat), cl * np.cos(lon), cl


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def bilinear(flat, w, h, u, v, out, k):
    """Bilinear RGB of the image ``flat`` ``(H * W, 3)`` at ``(u, v)`` into ``out[k]``: pixel
    centres at ``(x + 0.5) / W``, wrapping in longitude and clamping in latitude."""
    x = u * w - 0.5
    y = min(max(v * h - 0.5, 0.0), h - 1.0)
    x0 = int(np.floor(x))
    y0 = min(int(np.floor(y)), h - 1)
    fx, fy = x - x0, y - y0
    x1 = (x0 + 1) % w
    x0 = x0 % w
    y1 = min(y0 + 1, h - 1)
    for a in range(3):
        top = (1.0 - fx) * flat[y0 * w + x0, a] + fx * flat[y0 * w + x1, a]
        bottom = (1.0 - fx) * flat[y1 * w + x0, a] + fx * flat[y1 * w + x1, a]
        out[k, a] = (1.0 - fy) * top + fy * bottom


@njit(cache=True, nogil=True, error_model="numpy")
def _lookup(flat, w, h, d, out):
    for k in range(len(d)):
        u, v, _ = direction_to_uv(d[k, 0], d[k, 1], d[k, 2])
        bilinear(flat, w, h, u, v, out, k)
