"""The Lambertian BRDF ``f = albedo / pi`` (Lambert, Photometria, 1760)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .base import BrdfModel, as_rgb


@dataclass(frozen=True)
class Lambert(BrdfModel):
    """Ideal diffuse reflector: ``f(wi, wo) = albedo / pi`` in 1/sr, directional albedo = ``albedo``."""

    albedo: np.ndarray = field(default_factory=lambda: as_rgb(0.5))
    name: str = "lambert"

    def __post_init__(self):
        object.__setattr__(self, "albedo", as_rgb(self.albedo))

    def _eval_upper(self, wi, wo):
        return np.broadcast_to(self.albedo / np.pi, (wi.shape[0], 3)).copy()
