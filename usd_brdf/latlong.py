"""Lat-long (equirectangular) images of the sphere of directions: the one home of the convention.

The convention is UsdLux DomeLight's, the OpenEXR lat-long map, sampled as Mitsuba 3's
``envmap`` samples it. In the map's frame (the dome's frame, +Y the top pole),
latitude 0, longitude 0 is +Z and longitude +pi/2 is +X:

    d = (cos(lat) sin(lon), sin(lat), cos(lat) cos(lon))

Row ``y`` (row 0 at the top) of a ``W`` x ``H`` image lies at latitude
``pi/2 - pi y / (H - 1)``: the first and last rows sit at the poles, as the OpenEXR
map says ("pixel (min.x, min.y) has latitude +pi/2 ... (max.x, max.y) latitude -pi/2")
and as Mitsuba 3 interpolates. Column ``x`` lies at longitude ``pi - 2 pi (x + 0.5) / W``
(the texel centres, Mitsuba 3's columns). OpenEXR's text puts the first and last
columns both on the seam (longitude +pi and -pi, spacing ``2 pi / (W - 1)``), which
would show one direction twice; the two column mappings differ by under half a pixel
(at most ``pi / W`` of longitude), and this module keeps Mitsuba's, so a probe lights a
scene here as it does there.

Texture coordinates ``(u, v)`` in [0, 1]: ``u = (pi - lon) / (2 pi)`` (column centres at
``(x + 0.5) / W``), ``v = (pi/2 - lat) / pi`` (rows at ``y / (H - 1)``). Values are
looked up bilinearly between the pixels, wrapping in longitude and clamping in
latitude (as Mitsuba 3's envmap). Pixel ``(x, y)`` stands for the band of latitudes
half a row either side of its own, clipped at the poles (the first and last rows
cover half a row each): :func:`solid_angles` gives those solid angles in sr (they sum
to 4 pi), the weights for integrating a map over the sphere.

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


def latitudes(height: int) -> np.ndarray:
    """Latitude (rad) of each row, ``pi/2`` at row 0 to ``-pi/2`` at the last (0 for one row)."""
    if height < 2:
        return np.zeros(height)
    return 0.5 * np.pi - np.pi * np.arange(height) / (height - 1)


def longitudes(width: int) -> np.ndarray:
    """Longitude (rad) of each column centre, from ``pi - pi / W`` down to ``-pi + pi / W``."""
    return np.pi - 2.0 * np.pi * (np.arange(width) + 0.5) / width


def directions(width: int, height: int) -> np.ndarray:
    """Unit directions ``(H, W, 3)`` of the pixels, in the map's frame."""
    la, lo = np.meshgrid(latitudes(height), longitudes(width), indexing="ij")
    return np.stack([np.cos(la) * np.sin(lo), np.sin(la), np.cos(la) * np.cos(lo)], axis=-1)


def solid_angles(width: int, height: int) -> np.ndarray:
    """Solid angle (sr) each pixel stands for, ``(H, W)``: a column's ``2 pi / W`` of longitude
    times the band of latitudes within half a row of the pixel's (clipped at the poles);
    they sum to 4 pi."""
    if height < 2:
        return np.full((height, width), 4.0 * np.pi / width)
    half = 0.5 * np.pi / (height - 1)
    lat = latitudes(height)
    band = np.sin(np.minimum(lat + half, 0.5 * np.pi)) - np.sin(np.maximum(lat - half, -0.5 * np.pi))
    return np.broadcast_to((2.0 * np.pi / width) * band[:, None], (height, width)).copy()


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
    """Bilinear RGB of the image ``flat`` ``(H * W, 3)`` at ``(u, v)`` into ``out[k]``: columns
    at ``u = (x + 0.5) / W`` (wrapping), rows at ``v = y / (H - 1)`` (the poles: clamped)."""
    x = u * w - 0.5
    y = min(max(v * (h - 1), 0.0), h - 1.0)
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
