"""UsdPreviewSurface as a BRDF, and its least-squares fit to a measured table.

The model is the reference implementation of UsdPreviewSurface (usd-core's
``usdShaders/previewSurface.glslfx``), specular workflow, without clearcoat:

    f = diffuseColor / pi * (1 - F) + F D G / (4 cos(theta_i) cos(theta_o))

``F = F0 + (1 - F0) (1 - wo.h)^5`` with ``F0 = specularColor``; ``D`` the GGX
distribution with ``alpha = roughness^2``; ``G`` the Schlick-Smith masking with
``k = alpha / 2``. In 1/sr, no cosine, colours linear in the table's colour space.
The published material's universal-context fallback is this model fitted to the
measurement, so usdview and every other USD client show a sensible approximation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..frames import half_vector
from ..hemisphere import cosine_hemisphere
from .base import BrdfModel, as_rgb

ROUGHNESS_MIN = 0.001       # the glslfx clamps roughness here
FIT_PAIRS = 6000
FIT_STARTS = (0.15, 0.35, 0.6)


@dataclass(frozen=True)
class PreviewSurface(BrdfModel):
    """UsdPreviewSurface (specular workflow): diffuse + one GGX lobe; see the module docstring."""

    diffuse_color: np.ndarray = field(default_factory=lambda: as_rgb(0.18))
    specular_color: np.ndarray = field(default_factory=lambda: as_rgb(0.0))
    roughness: float = 0.5
    name: str = "usdPreviewSurface"

    def __post_init__(self):
        object.__setattr__(self, "diffuse_color", as_rgb(self.diffuse_color))
        object.__setattr__(self, "specular_color", as_rgb(self.specular_color))

    def _eval_upper(self, wi, wo):
        return _preview_f(wi, wo, self.diffuse_color, self.specular_color, self.roughness)


def _preview_f(wi, wo, diffuse, f0, roughness):
    s, spec_term = _preview_terms(wi, wo, roughness)
    F = f0[None, :] + (1.0 - f0[None, :]) * s[:, None]
    return diffuse[None, :] / np.pi * (1.0 - F) + F * spec_term[:, None]


def _preview_terms(wi, wo, roughness):
    """The colour-independent parts: Schlick's ``(1 - wo.h)^5`` and ``D G / (4 cos_i cos_o)``."""
    r = max(float(roughness), ROUGHNESS_MIN)
    alpha = r * r
    h = half_vector(wi, wo)
    n_h = np.clip(h[:, 2], 0.0, 1.0)
    e_h = np.clip(np.sum(wo * h, axis=1), 0.0, 1.0)
    n_l, n_e = wi[:, 2], wo[:, 2]
    a2 = alpha * alpha
    d = a2 / (np.pi * (n_h * n_h * (a2 - 1.0) + 1.0) ** 2)
    k = 0.5 * alpha
    g = (n_e / (n_e * (1.0 - k) + k)) * (n_l / (n_l * (1.0 - k) + k))
    return (1.0 - e_h) ** 5, d * g / (4.0 * n_l * n_e)


@dataclass(frozen=True)
class PreviewFit:
    """The fitted fallback and how far it is from the table."""

    surface: PreviewSurface
    error: float              # relative RMS over cosine-distributed pairs (cosine-weighted), dimensionless
    pairs: int
    seed: int


def fit_preview(f, n_channels: int = 3, pairs: int = FIT_PAIRS, seed: int = 0) -> PreviewFit:
    """Least-squares UsdPreviewSurface parameters for ``f(wi, wo) -> (N, C)`` (1/sr, no cosine).

    Pairs ``(wi, wo)`` are drawn (seeded) from the cosine distribution on both sides,
    so the plain residual ``f_preview - f`` is weighted by ``cos(theta_i) cos(theta_o)``:
    what a render integrates. Parameters are bounded to [0, 1] (colours) and
    [0.001, 1] (roughness); the best of a few roughness starts is kept. ``error`` is
    ``rms(f_preview - f) / rms(f)`` over the same pairs.
    """
    if n_channels != 3:
        raise ValueError(f"the preview fit needs RGB, got {n_channels} channels")
    rng = np.random.default_rng(seed)
    wi, wo = _cosine(rng, pairs), _cosine(rng, pairs)
    target = np.asarray(f(wi, wo), dtype=np.float64)
    scale = float(np.sqrt(np.mean(target ** 2))) or 1.0

    def residual(p):
        return ((_preview_f(wi, wo, p[0:3], p[3:6], p[6]) - target) / scale).ravel()

    def jacobian(p):
        # f is bilinear in (diffuse, F0) per channel: those columns are exact; roughness by
        # a forward difference (what least_squares would do for all seven).
        s, spec_term = _preview_terms(wi, wo, p[6])
        F = p[3:6][None, :] + (1.0 - p[3:6][None, :]) * s[:, None]
        jac = np.zeros((pairs, 3, 7))
        for c in range(3):
            jac[:, c, c] = (1.0 - F[:, c]) / np.pi
            jac[:, c, 3 + c] = (1.0 - s) * (spec_term - p[c] / np.pi)
        step = 1e-6 * max(1.0, abs(p[6]))
        p_step = p.copy()
        p_step[6] = p[6] + step if p[6] + step <= 1.0 else p[6] - step
        jac[:, :, 6] = (_preview_f(wi, wo, p_step[0:3], p_step[3:6], p_step[6])
                        - _preview_f(wi, wo, p[0:3], p[3:6], p[6])) / (p_step[6] - p[6])
        return jac.reshape(pairs * 3, 7) / scale

    albedo = np.clip(np.pi * np.median(target, axis=0), 0.0, 1.0)
    best = None
    for r0 in FIT_STARTS:
        x0 = np.concatenate([albedo, np.full(3, 0.04), [r0]])
        sol = least_squares(residual, x0, bounds=([0.0] * 6 + [ROUGHNESS_MIN], [1.0] * 7), x_scale="jac",
                            jac=jacobian, tr_solver="lsmr")
        if best is None or sol.cost < best.cost:
            best = sol
    p = best.x
    error = float(np.sqrt(np.mean(residual(p) ** 2)))
    return PreviewFit(PreviewSurface(p[0:3], p[3:6], float(p[6])), error, pairs, seed)


def _cosine(rng: np.random.Generator, n: int) -> np.ndarray:
    """Directions distributed as cos(theta) / pi over the upper hemisphere."""
    u1, u2 = rng.random(n), rng.random(n)
    return cosine_hemisphere(u1, u2, min_cos2=1e-12)
