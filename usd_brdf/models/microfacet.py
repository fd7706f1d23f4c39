"""Anisotropic Trowbridge-Reitz (GGX) microfacet reflection.

``f(wi, wo) = F(wi.h) D(h) G2(wi, wo) / (4 cos(theta_i) cos(theta_o))`` in 1/sr, no
cosine included, local frame (tangent +X carries ``alpha_x``).

* D: anisotropic Trowbridge-Reitz distribution (Trowbridge & Reitz 1975; Walter et
  al., "Microfacet Models for Refraction through Rough Surfaces", EGSR 2007).
* G2: height-correlated Smith masking-shadowing ``1 / (1 + Lambda(wi) + Lambda(wo))``
  (Heitz, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs",
  JCGT 2014).
* F: Schlick's approximation with a per-channel ``f0`` (Schlick 1994).

With ``f0 <= 1`` the lobe is reciprocal and its single-scattering albedo is <= 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from ..frames import half_vector
from .base import BrdfModel, as_rgb


def ggx_ndf(h: np.ndarray, alpha_x: float, alpha_y: float) -> np.ndarray:
    """Anisotropic GGX ``D(h)`` in 1/sr; normalised so that ``integral D(h) cos(theta_h) dh = 1``."""
    denom = (h[:, 0] / alpha_x) ** 2 + (h[:, 1] / alpha_y) ** 2 + h[:, 2] ** 2
    return 1.0 / (np.pi * alpha_x * alpha_y * denom**2)


def smith_lambda(w: np.ndarray, alpha_x: float, alpha_y: float) -> np.ndarray:
    """Smith ``Lambda(w)`` for the anisotropic GGX distribution (Heitz 2014, eq. 86)."""
    z2 = np.maximum(w[:, 2] ** 2, 1e-300)
    a2_tan2 = ((alpha_x * w[:, 0]) ** 2 + (alpha_y * w[:, 1]) ** 2) / z2
    return 0.5 * (np.sqrt(1.0 + a2_tan2) - 1.0)


def schlick_fresnel(f0: np.ndarray, cos_d: np.ndarray) -> np.ndarray:
    """Schlick's Fresnel ``f0 + (1 - f0)(1 - cos)^5`` per channel, ``(N, 3)``."""
    m = (1.0 - np.clip(cos_d, 0.0, 1.0))[:, None] ** 5
    return f0[None, :] + (1.0 - f0[None, :]) * m


@dataclass(frozen=True)
class GGX(BrdfModel):
    """Anisotropic GGX lobe with Schlick Fresnel and height-correlated Smith masking.

    ``alpha_x``/``alpha_y`` are the roughnesses along the tangent (+X) and the
    bitangent (+Y); ``f0`` is the normal-incidence reflectance per channel and
    ``weight`` scales the lobe (colour), both in [0, 1].
    """

    alpha_x: float = 0.2
    alpha_y: float = 0.2
    f0: np.ndarray = field(default_factory=lambda: as_rgb(0.04))
    weight: np.ndarray = field(default_factory=lambda: as_rgb(1.0))
    name: str = "ggx"

    def __post_init__(self):
        if not (0.0 < self.alpha_x <= 1.0 and 0.0 < self.alpha_y <= 1.0):
            raise ModelError(
                f"ggx: alpha must be in (0, 1], got alpha_x={self.alpha_x}, alpha_y={self.alpha_y}"
            )
        object.__setattr__(self, "f0", as_rgb(self.f0))
        object.__setattr__(self, "weight", as_rgb(self.weight))

    def _eval_upper(self, wi, wo):
        h = half_vector(wi, wo)
        d = ggx_ndf(h, self.alpha_x, self.alpha_y)
        g2 = 1.0 / (
            1.0 + smith_lambda(wi, self.alpha_x, self.alpha_y) + smith_lambda(wo, self.alpha_x, self.alpha_y)
        )
        fr = schlick_fresnel(self.f0, np.sum(wi * h, axis=1))
        scalar = d * g2 / (4.0 * wi[:, 2] * wo[:, 2])
        return fr * scalar[:, None] * self.weight[None, :]
