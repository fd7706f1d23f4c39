"""BSDF adapters for the tracer: evaluate, sample and give the density of reflection.

Everything here is in the local shading frame (normal +Z, tangent +X) and vectorised
over ``(N, 3)`` arrays. A :class:`Bsdf` is a value function ``f(wi, wo)`` (1/sr, no
cosine, ``(N, 3)`` RGB in the render working space) and a mixture of sampling
*lobes* chosen with fixed probabilities; its density is the mixture's, so the
one-sample estimator is the balance heuristic over the lobes (Veach 1997, 9.2.4).
Measured tables are sampled by their own tabulated lobe plus a cosine lobe, analytic
models by GGX visible-normal lobes plus a cosine lobe.

``sample`` returns "no sample" explicitly: ``valid`` False (and pdf 0) where a lobe
produced a direction below the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Protocol

import numpy as np

from ..hemisphere import cosine_hemisphere, cosine_hemisphere_pdf
from ..models.microfacet import GGX, RoughConductor, ggx_ndf, smith_lambda
from ..models.base import BrdfModel, SumModel
from ..models.lambert import Lambert
from ..models.preview import ROUGHNESS_MIN, PreviewSurface
from .sampling import ggx_visible_normal, reflect
from . import compiled_bsdf as cb

MIN_COSINE_WEIGHT = 0.1     # every mixture keeps some cosine sampling: no region of the hemisphere is unsampled


class Lobe(Protocol):
    def sample(self, wo: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
        """Local incident directions (possibly below the horizon: the caller rejects those)."""

    def pdf(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Density per steradian of sampling ``wi`` given ``wo``."""


class CosineLobe:
    """cos(theta_i)/pi."""

    def sample(self, wo, u1, u2):
        return cosine_hemisphere(u1, u2)

    def pdf(self, wi, wo):
        return cosine_hemisphere_pdf(wi)


@dataclass(frozen=True)
class GgxLobe:
    """Reflection about GGX visible normals: pdf = G1(wo) D(h) / (4 cos(theta_o))."""

    alpha_x: float
    alpha_y: float

    def sample(self, wo, u1, u2):
        wo_up = np.where(wo[:, 2:3] > 0.0, wo, np.array([0.0, 0.0, 1.0]))
        h = ggx_visible_normal(wo_up, self.alpha_x, self.alpha_y, u1, u2)
        return reflect(wo_up, h)

    def pdf(self, wi, wo):
        h = wi + wo
        norm = np.linalg.norm(h, axis=-1, keepdims=True)
        h = h / np.maximum(norm, 1e-300)
        ok = (wi[:, 2] > 0.0) & (wo[:, 2] > 0.0) & (norm[:, 0] > 0.0)
        cos_o = np.maximum(wo[:, 2], 1e-300)
        g1 = 1.0 / (1.0 + smith_lambda(wo, self.alpha_x, self.alpha_y))
        return np.where(ok, g1 * ggx_ndf(h, self.alpha_x, self.alpha_y) / (4.0 * cos_o), 0.0)


@dataclass(frozen=True)
class KernelSpec:
    """What the compiled kernel (:mod:`.compiled_bsdf`) needs to evaluate a :class:`Bsdf`:
    value components ``(COMP_* kind, parameters)`` summed (a table component's parameter
    is the table itself), times ``factor`` per channel, then the colour ``matrix`` (row
    vectors, negatives clipped) when set. The sampling lobes are the Bsdf's own."""

    components: tuple
    factor: np.ndarray = field(default_factory=lambda: np.ones(3))
    matrix: np.ndarray | None = None


def model_components(model) -> tuple | None:
    """The compiled components of an analytic model, or None when the kernel has none for it."""
    parts = model.lobes if isinstance(model, SumModel) else (model,)
    out = []
    for part in parts:
        if isinstance(part, Lambert):
            out.append((cb.COMP_LAMBERT, tuple(part.albedo)))
        elif isinstance(part, RoughConductor):
            out.append((cb.COMP_CONDUCTOR, (part.alpha_x, part.alpha_y, *part.eta, *part.k)))
        elif isinstance(part, GGX):
            out.append((cb.COMP_GGX, (part.alpha_x, part.alpha_y, *part.f0, *part.weight)))
        elif isinstance(part, PreviewSurface):
            out.append((cb.COMP_PREVIEW, (*part.diffuse_color, *part.specular_color, *part.specular_90,
                                          part.roughness)))
        else:
            return None
    return tuple(out) if 0 < len(out) <= cb.MAX_COMPONENTS else None


@dataclass(frozen=True)
class Bsdf:
    """``f`` (1/sr, no cosine, local frame) with a mixture of sampling lobes."""

    f: Callable[..., np.ndarray]
    lobes: tuple[tuple[float, Lobe], ...]
    name: str = "bsdf"
    params: np.ndarray | None = None    # per-hit parameters (a texture's colour), aligned with wo; f(wi, wo, params)
    kernel: KernelSpec | None = None    # the compiled form (:mod:`.compiled_bsdf`); None: numpy only

    def __post_init__(self):
        total = sum(w for w, _ in self.lobes)
        if not self.lobes or abs(total - 1.0) > 1e-9:
            raise ValueError(f"{self.name}: lobe weights must sum to 1, got {total}")

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """``f(wi, wo)`` in 1/sr, no cosine, ``(N, 3)``; 0 where either is below the horizon."""
        up = (wi[:, 2] > 0.0) & (wo[:, 2] > 0.0)
        if up.all():
            return np.asarray(self._f(wi, wo, self.params), dtype=np.float64)
        out = np.zeros((wi.shape[0], 3))
        if np.any(up):
            out[up] = self._f(wi[up], wo[up], None if self.params is None else self.params[up])
        return out

    def _f(self, wi, wo, params):
        return self.f(wi, wo) if params is None else self.f(wi, wo, params)

    def subset(self, rows) -> "Bsdf":
        """This BSDF for the hits ``rows`` of the ones it was bound to (itself when not per-hit)."""
        return self if self.params is None else replace(self, params=self.params[rows])

    def bind(self, params: np.ndarray) -> "Bsdf":
        return replace(self, params=params)

    def pdf(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Density per steradian of :meth:`sample` producing ``wi`` given ``wo``."""
        total = np.zeros(wi.shape[0])
        for weight, lobe in self.lobes:
            total += weight * lobe.pdf(wi, wo)
        return np.where((wi[:, 2] > 0.0) & (wo[:, 2] > 0.0), total, 0.0)

    def sample(self, wo: np.ndarray, u_lobe: np.ndarray, u1: np.ndarray, u2: np.ndarray):
        """Incident directions ``wi``, their mixture density and a validity mask."""
        wi = np.empty_like(wo)
        edges = np.cumsum([w for w, _ in self.lobes])
        choice = np.minimum(np.searchsorted(edges, u_lobe, side="right"), len(self.lobes) - 1)
        for k, (_, lobe) in enumerate(self.lobes):
            sel = choice == k
            if np.any(sel):
                wi[sel] = lobe.sample(wo[sel], u1[sel], u2[sel])
        pdf = self.pdf(wi, wo)
        valid = (wi[:, 2] > 0.0) & (wo[:, 2] > 0.0) & (pdf > 0.0) & np.all(np.isfinite(wi), axis=1)
        return wi, np.where(valid, pdf, 0.0), valid


def model_bsdf(model: BrdfModel, scale: np.ndarray | float = 1.0) -> Bsdf:
    """An analytic model with GGX visible-normal lobes for its microfacet parts, plus cosine."""
    parts = model.lobes if isinstance(model, SumModel) else (model,)
    lobes: list[tuple[float, Lobe]] = []
    specular = 0.0
    for part in parts:
        if isinstance(part, (GGX, RoughConductor)):
            strength = float(np.mean(part.f0 * part.weight)) if isinstance(part, GGX) else 0.9
            lobes.append((strength, GgxLobe(part.alpha_x, part.alpha_y)))
            specular += strength
    diffuse_share = 1.0 if not lobes else max(MIN_COSINE_WEIGHT, 1.0 - specular) if len(parts) > 1 else \
        MIN_COSINE_WEIGHT
    total = sum(w for w, _ in lobes) + diffuse_share
    mixture = tuple((w / total, lobe) for w, lobe in lobes) + ((diffuse_share / total, CosineLobe()),)
    factor = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
    components = model_components(model)
    spec = None if components is None else KernelSpec(components, factor.copy())
    return Bsdf(lambda wi, wo: model._eval_upper(wi, wo) * factor, mixture, getattr(model, "name", "model"),
                kernel=spec)


def preview_bsdf(surface: PreviewSurface) -> Bsdf:
    """UsdPreviewSurface: its GGX lobe (alpha = roughness^2) and cosine, weighted by their colours."""
    alpha = max(float(surface.roughness), ROUGHNESS_MIN) ** 2
    spec = float(np.mean(surface.specular_color))
    diff = float(np.mean(surface.diffuse_color))
    w_spec = spec / (spec + diff) if spec + diff > 0 else 0.0
    w_spec = min(max(w_spec, 0.0), 1.0 - MIN_COSINE_WEIGHT)
    return Bsdf(surface._eval_upper, ((w_spec, GgxLobe(alpha, alpha)), (1.0 - w_spec, CosineLobe())),
                "UsdPreviewSurface", kernel=KernelSpec(model_components(surface)))


def textured_preview_bsdf(surface: PreviewSurface, mean_diffuse: np.ndarray) -> Bsdf:
    """UsdPreviewSurface whose diffuseColor comes per hit (``params``, (N, 3)) from a texture;
    the lobe weights use the texture's mean colour."""
    from ..models.preview import _preview_f

    f0, f90, rough = surface.specular_color, surface.specular_90, surface.roughness
    sampling = preview_bsdf(PreviewSurface(mean_diffuse, f0, rough, specular_90=f90))
    zero = np.zeros(3)

    def f(wi, wo, diffuse):
        spec = _preview_f(wi, wo, zero, f0, rough, f90)                     # F D G / (4 cos cos)
        white = _preview_f(wi, wo, np.ones(3), f0, rough, f90) - spec     # (1 - F) / pi
        return diffuse * white + spec

    spec = KernelSpec(((cb.COMP_PREVIEW_TEXTURED, (0.0, 0.0, 0.0, *f0, *np.broadcast_to(f90, (3,)), rough)),))
    return Bsdf(f, sampling.lobes, "UsdPreviewSurface (textured)", kernel=spec)
