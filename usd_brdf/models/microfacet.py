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


def conductor_fresnel(cos_i: np.ndarray, eta: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance of a conductor with complex IOR ``eta + i k`` per
    channel, ``(N, 3)``; exact (the formula of Mitsuba 3's ``fresnel_conductor``)."""
    c = np.clip(cos_i, 0.0, 1.0)[:, None]
    c2 = c * c
    s2 = 1.0 - c2
    s4 = s2 * s2
    t1 = eta[None, :] ** 2 - k[None, :] ** 2 - s2
    a2_b2 = np.sqrt(np.maximum(t1 * t1 + 4.0 * (k[None, :] * eta[None, :]) ** 2, 0.0))
    a = np.sqrt(np.maximum(0.5 * (a2_b2 + t1), 0.0))
    term1, term2 = a2_b2 + c2, 2.0 * c * a
    r_s = (term1 - term2) / np.maximum(term1 + term2, 1e-300)
    term3, term4 = a2_b2 * c2 + s4, term2 * s2
    r_p = r_s * (term3 - term4) / np.maximum(term3 + term4, 1e-300)
    return 0.5 * (r_s + r_p)


@dataclass(frozen=True)
class RoughConductor(BrdfModel):
    """A rough metal: isotropic or anisotropic GGX, *separable* Smith masking
    ``G1(wi) G1(wo)`` and the exact conductor Fresnel for complex IOR ``eta + i k``.

    The same BRDF as Mitsuba 3's ``roughconductor`` (``distribution='ggx'``), so the
    two renderers can be compared on it. Defaults: gold-like RGB IOR.
    """

    alpha_x: float = 0.3
    alpha_y: float = 0.3
    eta: np.ndarray = field(default_factory=lambda: np.array([0.143, 0.374, 1.442]))
    k: np.ndarray = field(default_factory=lambda: np.array([3.983, 2.385, 1.603]))
    name: str = "rough_conductor"

    def __post_init__(self):
        if not (0.0 < self.alpha_x <= 1.0 and 0.0 < self.alpha_y <= 1.0):
            raise ModelError(f"rough_conductor: alpha must be in (0, 1], got {self.alpha_x}, {self.alpha_y}")
        object.__setattr__(self, "eta", as_rgb(self.eta))
        object.__setattr__(self, "k", as_rgb(self.k))

    def _eval_upper(self, wi, wo):
        h = half_vector(wi, wo)
        d = ggx_ndf(h, self.alpha_x, self.alpha_y)
        g = 1.0 / ((1.0 + smith_lambda(wi, self.alpha_x, self.alpha_y))
                   * (1.0 + smith_lambda(wo, self.alpha_x, self.alpha_y)))
        fr = conductor_fresnel(np.sum(wi * h, axis=1), self.eta, self.k)
        return fr * (d * g / (4.0 * wi[:, 2] * wo[:, 2]))[:, None]
