"""Rough diffuse reflection: the Oren-Nayar model.

Oren & Nayar, "Generalization of Lambert's Reflectance Model", SIGGRAPH 1994 (the
qualitative model, their eq. 30). A Lambertian-facet V-groove surface with slope
deviation ``sigma`` (radians) back-scatters: it is brighter toward the light
(retro-reflection), which a Lambertian or UsdPreviewSurface cannot express.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from .base import BrdfModel, as_rgb


@dataclass(frozen=True)
class OrenNayar(BrdfModel):
    """``f = albedo / pi * (A + B max(0, cos(phi_i - phi_o)) sin(alpha) tan(beta))`` in 1/sr.

    ``alpha = max(theta_i, theta_o)``, ``beta = min(theta_i, theta_o)``. Symmetric in
    ``wi`` and ``wo`` (reciprocal). ``sigma = 0`` is Lambertian.
    """

    albedo: np.ndarray = field(default_factory=lambda: as_rgb(0.5))
    sigma: float = 0.3
    name: str = "oren_nayar"

    def __post_init__(self):
        if not 0.0 <= self.sigma <= np.pi / 2:
            raise ModelError(f"oren_nayar: sigma must be in [0, pi/2] rad, got {self.sigma}")
        object.__setattr__(self, "albedo", as_rgb(self.albedo))

    def _eval_upper(self, wi, wo):
        s2 = self.sigma**2
        a = 1.0 - 0.5 * s2 / (s2 + 0.33)
        b = 0.45 * s2 / (s2 + 0.09)
        cos_i, cos_o = wi[:, 2], wo[:, 2]
        # sin(theta_i) sin(theta_o) cos(phi_i - phi_o) is the tangential dot product.
        tangential = wi[:, 0] * wo[:, 0] + wi[:, 1] * wo[:, 1]
        # sin(alpha) tan(beta) * cos(dphi) = tangential / max(cos_i, cos_o).
        term = np.maximum(tangential, 0.0) / np.maximum(cos_i, cos_o)
        return (self.albedo / np.pi)[None, :] * (a + b * term)[:, None]
