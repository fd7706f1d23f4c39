"""UsdUVTexture: an image looked up by texture coordinates, as UsdPreviewSurface reads it.

``st`` (0, 0) is the image's bottom-left corner and (1, 1) its top-right (USD's
convention), lookups are bilinear between pixel centres, ``wrapS``/``wrapT`` are
``repeat``, ``mirror``, ``clamp`` or ``black``, and the result is
``texel * scale + bias`` (RGB of the float4s). 8-bit images and ``sourceColorSpace =
sRGB`` are decoded from the sRGB transfer function; ``raw`` is used as stored. The
texels are converted to the render working space once, on load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SceneError

WRAPS = ("repeat", "mirror", "clamp", "black")


@dataclass(frozen=True)
class Texture:
    texels: np.ndarray                  # (H, W, 3) float32, linear, working space; row 0 is the top
    wrap_s: str = "repeat"
    wrap_t: str = "repeat"
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    varname: str = "st"
    name: str = "texture"

    def mean(self) -> np.ndarray:
        return self.texels.reshape(-1, 3).mean(axis=0) * np.asarray(self.scale) + np.asarray(self.bias)

    def lookup(self, st: np.ndarray) -> np.ndarray:
        """RGB ``(N, 3)`` at texture coordinates ``st`` ``(N, 2)``."""
        h, w, _ = self.texels.shape
        x = st[:, 0] * w - 0.5
        y = (1.0 - st[:, 1]) * h - 0.5
        x0 = np.floor(x).astype(np.int64)
        y0 = np.floor(y).astype(np.int64)
        fx, fy = (x - x0)[:, None], (y - y0)[:, None]
        out = np.zeros((len(st), 3))
        for dy, wy in ((0, 1.0 - fy), (1, fy)):
            for dx, wx in ((0, 1.0 - fx), (1, fx)):
                xi, okx = _wrap(x0 + dx, w, self.wrap_s)
                yi, oky = _wrap(y0 + dy, h, self.wrap_t)
                out += wx * wy * np.where((okx & oky)[:, None], self.texels[yi, xi], 0.0)
        return np.maximum(out * np.asarray(self.scale) + np.asarray(self.bias), 0.0)


def _wrap(i: np.ndarray, n: int, mode: str) -> tuple[np.ndarray, np.ndarray]:
    if mode == "repeat":
        return np.mod(i, n), np.ones(len(i), bool)
    if mode == "mirror":
        period = np.mod(i, 2 * n)
        return np.where(period < n, period, 2 * n - 1 - period), np.ones(len(i), bool)
    if mode == "black":
        return np.clip(i, 0, n - 1), (i >= 0) & (i < n)
    return np.clip(i, 0, n - 1), np.ones(len(i), bool)          # clamp


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The sRGB transfer function inverted (IEC 61966-2-1)."""
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def read_texture(path: str, source_color_space: str = "auto") -> np.ndarray:
    """RGB texels (H, W, 3) float32, linear (sRGB decoded for 8-bit or ``sRGB`` sources)."""
    import OpenImageIO as oiio

    from ..imageio import read_rgb

    pixels, spec = read_rgb(path, "texture", SceneError, bomb_check=False)
    encoded = source_color_space == "sRGB" or (source_color_space == "auto" and spec.format == oiio.UINT8)
    return srgb_to_linear(pixels) if encoded else pixels
