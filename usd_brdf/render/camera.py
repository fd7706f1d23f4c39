"""A pinhole camera from UsdGeom.Camera, and its primary rays.

USD cameras look down their local -Z with +Y up. The horizontal aperture is kept and
the vertical one follows the image's aspect ratio (so the horizontal field of view is
the camera's, as Mitsuba's ``fov_axis='x'``). Focal length and apertures are in the
same unit (USD authors tenths of a scene unit; only their ratio matters here). Rays
start on the near clipping plane and end at the far one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    to_world: np.ndarray            # 4x4, row-vector convention (USD's): p_world = [p, 1] @ to_world
    focal_length: float
    horizontal_aperture: float
    clipping: tuple[float, float] = (0.01, 1e7)
    name: str = "camera"

    @property
    def position(self) -> np.ndarray:
        return self.to_world[3, :3].copy()

    def horizontal_fov_deg(self) -> float:
        return float(np.degrees(2.0 * np.arctan(0.5 * self.horizontal_aperture / self.focal_length)))

    def rays(self, px: np.ndarray, py: np.ndarray, width: int, height: int):
        """World origins and unit directions through film positions ``(px, py)`` in pixels
        (0..width from the left, 0..height from the top), and each ray's far distance."""
        half_w = 0.5 * self.horizontal_aperture / self.focal_length
        half_h = half_w * height / width
        x = (2.0 * px / width - 1.0) * half_w
        y = (1.0 - 2.0 * py / height) * half_h
        local = np.stack([x, y, -np.ones_like(x)], axis=-1)
        m = self.to_world[:3, :3]
        d = local @ m
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        near, far = self.clipping
        forward = -m[2] / np.linalg.norm(m[2])
        cos_axis = np.maximum(d @ forward, 1e-6)
        o = self.position[None, :] + d * (near / cos_axis)[:, None]
        return o, d, (far - near) / cos_axis
