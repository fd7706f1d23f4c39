"""OpenPBR Surface for the tracer: its value function and a lobe mixture to sample it.

The value is :class:`usd_brdf.models.openpbr.OpenPbrSurface` (1/sr, no cosine, local
frame normal +Z, tangent +X, the lobes' tangents rotated as the graph authors them).
Sampling mixes GGX visible-normal lobes for the specular and the coat, each in its own
rotated tangent frame (:class:`RotatedLobe`), and a cosine lobe for the diffuse and the
fuzz; the mixture weights follow each lobe's normal-incidence strength, and the cosine
lobe always keeps at least :data:`usd_brdf.render.bsdf.MIN_COSINE_WEIGHT`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..models.openpbr import OpenPbrSurface, ior_to_f0, modulated_ior, openpbr_anisotropy
from .bsdf import MIN_COSINE_WEIGHT, Bsdf, CosineLobe, GgxLobe


def _rotate(w: np.ndarray, c: float, s: float) -> np.ndarray:
    """``w`` rotated by the angle (cos ``c``, sin ``s``) counter-clockwise about +Z."""
    return np.stack([c * w[:, 0] - s * w[:, 1], s * w[:, 0] + c * w[:, 1], w[:, 2]], axis=1)


@dataclass(frozen=True)
class RotatedLobe:
    """A lobe defined in a frame whose tangent is +X rotated by ``angle`` (radians, CCW)."""

    lobe: object
    angle: float

    def sample(self, wo, u1, u2):
        c, s = np.cos(self.angle), np.sin(self.angle)
        return _rotate(self.lobe.sample(_rotate(wo, c, -s), u1, u2), c, s)

    def pdf(self, wi, wo):
        c, s = np.cos(self.angle), np.sin(self.angle)
        return self.lobe.pdf(_rotate(wi, c, -s), _rotate(wo, c, -s))


def openpbr_bsdf(surface: OpenPbrSurface) -> Bsdf:
    """The tracer's BSDF of ``surface`` (values in the surface's colour space)."""
    spec_r = surface.specular_roughness
    if surface.coat_weight > 0.0:
        coated_r = min(1.0, 2.0 * surface.coat_roughness**4 + spec_r**4) ** 0.25
        spec_r = spec_r + surface.coat_weight * (coated_r - spec_r)
    f0 = ior_to_f0(modulated_ior(surface.specular_ior, surface.specular_weight))
    spec = float(np.mean(np.maximum(surface.specular_color, 0.0))) * min(1.0, f0 + 0.05) if f0 > 0.0 else 0.0
    coat = surface.coat_weight * min(1.0, ior_to_f0(surface.coat_ior) + 0.05)
    diffuse = surface.base_weight * float(np.mean(np.maximum(surface.base_color, 0.0))) * (1.0 - f0)
    fuzz = surface.fuzz_weight * float(np.mean(surface.fuzz_color))
    lobes = []
    if spec > 0.0:
        lobes.append((spec, RotatedLobe(GgxLobe(*openpbr_anisotropy(spec_r, surface.specular_roughness_anisotropy)),
                                        surface.specular_rotation)))
    if coat > 0.0:
        lobes.append((coat, RotatedLobe(GgxLobe(*openpbr_anisotropy(surface.coat_roughness,
                                                                    surface.coat_roughness_anisotropy)),
                                        surface.coat_rotation)))
    total = sum(w for w, _ in lobes)
    cosine = max(diffuse + fuzz, MIN_COSINE_WEIGHT * (total + diffuse + fuzz), 1e-12)
    if total > 0.0 and cosine / (total + cosine) < MIN_COSINE_WEIGHT:
        cosine = MIN_COSINE_WEIGHT / (1.0 - MIN_COSINE_WEIGHT) * total
    norm = total + cosine
    mixture = tuple((w / norm, lobe) for w, lobe in lobes) + ((cosine / norm, CosineLobe()),)
    return Bsdf(surface._eval_upper, mixture, "OpenPBR Surface")
