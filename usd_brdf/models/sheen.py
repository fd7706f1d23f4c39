"""Cloth sheen and retro-reflective fuzz lobes.

* :class:`CharlieSheen`: Estevez & Kulla, "Production Friendly Microfacet Sheen
  BRDF", SIGGRAPH 2017 course (the "Charlie" distribution
  ``D = (2 + 1/r) sin(theta_h)^(1/r) / (2 pi)``), with the reciprocal visibility
  ``1 / (4 (cos_i + cos_o - cos_i cos_o))`` of Neubelt & Pettineo, "Crafting a
  Next-Gen Material Pipeline for The Order: 1886", SIGGRAPH 2013 course. Fibres
  standing off the surface catch light at grazing angles.
* :class:`RetroLobe`: a generalised cosine lobe ``(wi . wo)^n`` of Lafortune et al.,
  "Non-Linear Approximation of Reflectance Functions", SIGGRAPH 1997, with
  ``C_x = C_y = C_z = 1``: a lobe around the retro-reflection direction, the
  back-scatter of fuzzy wool.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from ..frames import half_vector
from .base import BrdfModel, as_rgb


@dataclass(frozen=True)
class CharlieSheen(BrdfModel):
    """Charlie sheen in 1/sr, no cosine; ``roughness`` r in (0, 1], ``color`` per channel."""

    color: np.ndarray = field(default_factory=lambda: as_rgb(0.2))
    roughness: float = 0.5
    name: str = "charlie_sheen"

    def __post_init__(self):
        if not 0.0 < self.roughness <= 1.0:
            raise ModelError(f"charlie_sheen: roughness must be in (0, 1], got {self.roughness}")
        object.__setattr__(self, "color", as_rgb(self.color))

    def _eval_upper(self, wi, wo):
        inv_r = 1.0 / self.roughness
        h = half_vector(wi, wo)
        sin_h = np.sqrt(np.maximum(1.0 - h[:, 2] ** 2, 0.0))
        d = (2.0 + inv_r) * sin_h**inv_r / (2.0 * np.pi)
        ci, co = wi[:, 2], wo[:, 2]
        v = 1.0 / (4.0 * (ci + co - ci * co))
        return self.color[None, :] * (d * v)[:, None]


@dataclass(frozen=True)
class RetroLobe(BrdfModel):
    """Lafortune retro-reflective lobe ``albedo (n + 1) / (2 pi) max(0, wi . wo)^n`` in 1/sr.

    The normalisation bounds the directional albedo by ``albedo``: the integral of
    ``(wi . wo)^n cos(theta_i)`` over the hemisphere is at most ``2 pi / (n + 1)``.
    """

    albedo: np.ndarray = field(default_factory=lambda: as_rgb(0.1))
    exponent: float = 8.0
    name: str = "retro_lobe"

    def __post_init__(self):
        if self.exponent <= 0.0:
            raise ModelError(f"retro_lobe: exponent must be > 0, got {self.exponent}")
        object.__setattr__(self, "albedo", as_rgb(self.albedo))

    def _eval_upper(self, wi, wo):
        c = np.maximum(np.sum(wi * wo, axis=1), 0.0) ** self.exponent
        k = (self.exponent + 1.0) / (2.0 * np.pi)
        return (self.albedo * k)[None, :] * c[:, None]
