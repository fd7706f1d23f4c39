"""UsdPreviewSurface as a BRDF, its least-squares fit to a measured table, and its encoding.

The model is the reference implementation of UsdPreviewSurface (usd-core's
``usdShaders/previewSurface.glslfx``), without clearcoat:

    f = d / pi * (1 - F) + F D G / (4 cos(theta_i) cos(theta_o))

``F = F0 + (F90 - F0) (1 - wo.h)^5``; ``D`` the GGX distribution with
``alpha = roughness^2``; ``G`` the Schlick-Smith masking with ``k = alpha / 2``. In
1/sr, no cosine, colours linear in the table's colour space. The inputs give
``d, F0, F90`` by workflow (:func:`from_inputs`): specular (``useSpecularWorkflow`` 1)
``F0 = specularColor, F90 = 1, d = diffuseColor``; metallic (0)
``s = mix(1, diffuseColor, metallic)``, ``F0 = mix(R^2 s, s, metallic)``, ``F90 = s``,
``d = diffuseColor (1 - metallic)`` with ``R = (1 - ior) / (1 + ior)``.

The published fallback is fitted in the **metallic workflow with metallic 0**: diffuse
colour, a white specular of level ``F0 = R^2`` carried by ``ior``, and roughness
(:func:`fit_preview`, :func:`encoding`). Those are the inputs every importer reads as the
spec means them: Blender's, for one, puts ``specularColor`` on its Principled BSDF's
Specular Tint whatever the workflow, but reads ``diffuseColor``, ``metallic``,
``roughness`` and ``ior`` as the spec does. The price is a white specular: a coloured
sheen goes into the diffuse colour as far as least squares can put it there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from ..frames import half_vector
from ..hemisphere import cosine_hemisphere
from .base import BrdfModel, as_rgb

ROUGHNESS_MIN = 0.001       # the glslfx clamps roughness here
F0_MAX = 0.9                # the fitted specular level's bound: ior <= 37 (Blender's IOR input goes to 1000)
FIT_PAIRS = 6000
ROUGHNESS_GRID = 16         # roughness values searched before Brent's method
WORKFLOWS = ("metallic", "specular")


@dataclass(frozen=True)
class PreviewSurface(BrdfModel):
    """UsdPreviewSurface as the glslfx evaluates it: ``d`` (diffuse_color), ``F0``
    (specular_color), ``F90`` (specular_90) and roughness; see the module docstring."""

    diffuse_color: np.ndarray = field(default_factory=lambda: as_rgb(0.18))
    specular_color: np.ndarray = field(default_factory=lambda: as_rgb(0.0))
    roughness: float = 0.5
    name: str = "usdPreviewSurface"
    specular_90: np.ndarray = field(default_factory=lambda: as_rgb(1.0))

    def __post_init__(self):
        object.__setattr__(self, "diffuse_color", as_rgb(self.diffuse_color))
        object.__setattr__(self, "specular_color", as_rgb(self.specular_color))
        object.__setattr__(self, "specular_90", as_rgb(self.specular_90))

    def _eval_upper(self, wi, wo):
        return _preview_f(wi, wo, self.diffuse_color, self.specular_color, self.roughness, self.specular_90)


def _preview_f(wi, wo, diffuse, f0, roughness, f90=1.0):
    s, spec_term = _preview_terms(wi, wo, roughness)
    f90 = np.broadcast_to(np.asarray(f90, dtype=np.float64), (3,))
    F = f0[None, :] + (f90 - f0)[None, :] * s[:, None]
    return diffuse[None, :] / np.pi * (1.0 - F) + F * spec_term[:, None]


def f0_for_ior(ior: float) -> float:
    """The glslfx's dielectric reflectance at normal incidence, ``((1 - ior) / (1 + ior))^2``."""
    return float(((1.0 - ior) / (1.0 + ior)) ** 2)


def ior_for_f0(f0: float) -> float:
    """The ``ior`` >= 1 whose ``((1 - ior) / (1 + ior))^2`` is ``f0`` (in [0, 1))."""
    r = float(np.sqrt(min(max(f0, 0.0), 0.999999)))
    return (1.0 + r) / (1.0 - r)


def from_inputs(diffuse_color=(0.18, 0.18, 0.18), roughness: float = 0.5, use_specular_workflow: int = 0,
                specular_color=(0.0, 0.0, 0.0), metallic: float = 0.0, ior: float = 1.5) -> PreviewSurface:
    """The surface that UsdPreviewSurface inputs mean (defaults: the spec's), by workflow as
    the glslfx computes ``d, F0, F90`` (module docstring). Colours linear Rec.709."""
    diffuse = as_rgb(diffuse_color)
    if int(use_specular_workflow):
        return PreviewSurface(diffuse, as_rgb(specular_color), float(roughness))
    m = float(metallic)
    s = (1.0 - m) + m * diffuse
    f0 = (1.0 - m) * f0_for_ior(float(ior)) * s + m * s
    return PreviewSurface(diffuse * (1.0 - m), f0, float(roughness), specular_90=s)


def encoding(surface: PreviewSurface) -> dict[str, object]:
    """The UsdPreviewSurface inputs that publish and bind author for ``surface``, by input
    name: the metallic workflow with metallic 0 and ``ior`` for a white ``F0`` (F90 = 1), or,
    when ``F0`` is coloured, the specular workflow (read as meant by the spec, not by every
    importer). Colours as RGB tuples, linear Rec.709."""
    f0 = surface.specular_color
    common = {"diffuseColor": tuple(float(c) for c in surface.diffuse_color), "roughness": float(surface.roughness)}
    if np.ptp(f0) <= 1e-6 * max(1.0, float(f0.max())) and np.allclose(surface.specular_90, 1.0):
        return {**common, "useSpecularWorkflow": 0, "metallic": 0.0, "ior": ior_for_f0(float(f0[0]))}
    return {**common, "useSpecularWorkflow": 1, "specularColor": tuple(float(c) for c in f0)}


def tinted(surface: PreviewSurface, factor) -> PreviewSurface:
    """``surface`` for a measured BSDF multiplied by ``factor`` (RGB: tint x scale), in its own
    encoding: ``d`` times ``factor``; a coloured ``F0`` times ``factor`` (specular workflow);
    a white ``F0`` times the factor's Rec.709 luminance, since a white specular cannot carry a
    colour (clipped to :data:`F0_MAX`). F90 stays as it is."""
    from ..color.luminance import rec709_luminance

    factor = as_rgb(factor)
    diffuse = surface.diffuse_color * factor
    f0 = surface.specular_color
    if np.ptp(f0) <= 1e-6 * max(1.0, float(f0.max())) and np.allclose(surface.specular_90, 1.0):
        f0 = np.full(3, min(float(f0[0]) * float(rec709_luminance(factor)), F0_MAX))
    else:
        f0 = np.clip(f0 * factor, 0.0, 1.0)
    return PreviewSurface(diffuse, f0, surface.roughness, surface.name, surface.specular_90)


def _preview_terms(wi, wo, roughness):
    """The colour-independent parts: Schlick's ``(1 - wo.h)^5`` and ``D G / (4 cos_i cos_o)``."""
    g = _Pairs.of(wi, wo)
    return g.schlick, g.specular(roughness)


@dataclass(frozen=True)
class _Pairs:
    """The roughness-free quantities of direction pairs: ``n.h``, ``n.wi``, ``n.wo`` and
    Schlick's weight ``(1 - wo.h)^5``."""

    n_h: np.ndarray
    n_l: np.ndarray
    n_e: np.ndarray
    schlick: np.ndarray

    @staticmethod
    def of(wi, wo) -> "_Pairs":
        h = half_vector(wi, wo)
        e_h = np.clip(np.sum(wo * h, axis=1), 0.0, 1.0)
        return _Pairs(np.clip(h[:, 2], 0.0, 1.0), wi[:, 2], wo[:, 2], (1.0 - e_h) ** 5)

    def specular(self, roughness) -> np.ndarray:
        """``D G / (4 cos_i cos_o)`` at ``roughness`` (clamped to :data:`ROUGHNESS_MIN`), 1/sr."""
        r = max(float(roughness), ROUGHNESS_MIN)
        alpha = r * r
        a2 = alpha * alpha
        d = a2 / (np.pi * (self.n_h * self.n_h * (a2 - 1.0) + 1.0) ** 2)
        k = 0.5 * alpha
        g = (self.n_e / (self.n_e * (1.0 - k) + k)) * (self.n_l / (self.n_l * (1.0 - k) + k))
        return d * g / (4.0 * self.n_l * self.n_e)


@dataclass(frozen=True)
class PreviewFit:
    """The fitted fallback and how far it is from the table."""

    surface: PreviewSurface
    error: float              # relative RMS over cosine-distributed pairs (cosine-weighted), dimensionless
    pairs: int
    seed: int
    workflow: str = "metallic"

    @property
    def inputs(self) -> dict[str, object]:
        """The UsdPreviewSurface inputs of the fit (:func:`encoding`)."""
        return encoding(self.surface)


def fit_preview(f, n_channels: int = 3, pairs: int = FIT_PAIRS, seed: int = 0,
                workflow: str = "metallic") -> PreviewFit:
    """Least-squares UsdPreviewSurface parameters for ``f(wi, wo) -> (N, C)`` (1/sr, no cosine).

    ``workflow`` "metallic" (published) fits diffuse RGB, one white ``F0`` (``ior``) and
    roughness, metallic 0: what every importer reads the same; "specular" fits a coloured
    ``F0`` (``specularColor``), kept for comparison. Pairs ``(wi, wo)`` are drawn (seeded)
    from the cosine distribution on both sides, so the plain residual ``f_preview - f`` is
    weighted by ``cos(theta_i) cos(theta_o)``: what a render integrates. Colours are bounded
    to [0, 1], ``F0`` to [0, :data:`F0_MAX`] in the metallic workflow, roughness to
    [0.001, 1]. ``error`` is ``rms(f_preview - f) / rms(f)`` over the same pairs.

    Variable projection: for a fixed roughness the model is linear in the effective diffuse
    ``D = d (1 - F0)`` and in ``F0`` (:class:`_Projection`), a convex problem solved exactly
    from a few inner products of the pairs; the roughness alone is searched (a grid of
    :data:`ROUGHNESS_GRID` values, then Brent's method around the best).
    """
    if n_channels != 3:
        raise ValueError(f"the preview fit needs RGB, got {n_channels} channels")
    if workflow not in WORKFLOWS:
        raise ValueError(f"workflow: expected one of {WORKFLOWS}, found {workflow!r}")
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):     # small vectors: BLAS threads only add hand-offs
        return _fit(f, pairs, seed, workflow)


def _fit(f, pairs: int, seed: int, workflow: str) -> PreviewFit:
    rng = np.random.default_rng(seed)
    wi, wo = _cosine(rng, pairs), _cosine(rng, pairs)
    target = np.asarray(f(wi, wo), dtype=np.float64)
    scale = float(np.sqrt(np.mean(target ** 2))) or 1.0
    white = workflow == "metallic"

    geometry = _Pairs.of(wi, wo)
    yy = np.sum(target * target, axis=0)

    def solve(r):
        return _Projection.of(geometry, target, yy, r).solve(white)

    def cost(r):
        """The sum of squared residuals at roughness ``r``, from the residuals themselves (the
        inner products lose digits near an exact fit)."""
        _, d, f0 = solve(r)
        spec = geometry.specular(r)
        F = f0[None, :] + (1.0 - f0[None, :]) * geometry.schlick[:, None]
        return float(np.sum((d[None, :] / np.pi * (1.0 - F) + F * spec[:, None] - target) ** 2))

    grid = np.linspace(np.sqrt(ROUGHNESS_MIN), 1.0, ROUGHNESS_GRID) ** 2
    costs = [solve(r)[0] for r in grid]
    i = int(np.argmin(costs))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10, "maxiter": 50})
    r = float(best.x)
    for edge in (lo, hi):                   # 'bounded' never evaluates the ends (roughness 0.001 or 1)
        if cost(edge) < cost(r):
            r = float(edge)
    _, d, f0 = solve(r)
    surface = PreviewSurface(d, f0, r)
    error = float(np.sqrt(np.mean((_preview_f(wi, wo, d, f0, r) - target) ** 2))) / scale
    return PreviewFit(surface, error, pairs, seed, workflow)


@dataclass(frozen=True)
class _Projection:
    """The preview model at one roughness, ``f_c = D_c a + b0 + F0_c b1`` with
    ``a = (1 - s) / pi``, ``b0 = s S``, ``b1 = (1 - s) S`` (``s`` Schlick's weight, ``S`` the
    specular term ``D G / (4 cos_i cos_o)``) and ``D_c = d_c (1 - F0_c)``, as inner products
    of those vectors and the target (the cost of any ``(D, F0)`` without the pairs)."""

    aa: float
    ab0: float
    ab1: float
    b0b0: float
    b0b1: float
    b1b1: float
    ya: np.ndarray
    yb0: np.ndarray
    yb1: np.ndarray
    yy: np.ndarray

    @staticmethod
    def of(pairs: "_Pairs", target, yy, roughness) -> "_Projection":
        s, spec = pairs.schlick, pairs.specular(roughness)
        a, b0, b1 = (1.0 - s) / np.pi, s * spec, (1.0 - s) * spec
        return _Projection(a @ a, a @ b0, a @ b1, b0 @ b0, b0 @ b1, b1 @ b1, a @ target, b0 @ target, b1 @ target, yy)

    def diffuse(self, f0):
        """The best ``D`` for ``F0`` (per channel), in [0, 1 - F0]."""
        return np.clip((self.ya - self.ab0 - f0 * self.ab1) / max(self.aa, 1e-300), 0.0, 1.0 - f0)

    def cost(self, f0) -> np.ndarray:
        """Per channel: the sum of squared residuals at ``F0`` with its best ``D``."""
        d = self.diffuse(f0)
        return (self.yy - 2.0 * (d * self.ya + self.yb0 + f0 * self.yb1) + d * d * self.aa + self.b0b0
                + f0 * f0 * self.b1b1 + 2.0 * (d * self.ab0 + d * f0 * self.ab1 + f0 * self.b0b1))

    def solve(self, white: bool):
        """``(cost, d, F0)``: the exact optimum, one white ``F0`` in [0, F0_MAX] (``white``) or one
        per channel in [0, 1] (:func:`_argmin_piecewise`)."""
        knots = self._knots()
        if white:
            f0 = np.full(3, _argmin_piecewise(lambda x: np.sum(self.cost(x[:, None]), axis=1), knots, F0_MAX))
        else:
            f0 = np.array([_argmin_piecewise(lambda x, c=c: self.cost(x[:, None])[:, c], knots[c::3], 1.0)
                           for c in range(3)])
        d = self.diffuse(f0)
        return float(np.sum(self.cost(f0))), np.where(f0 < 1.0, d / np.maximum(1.0 - f0, 1e-300), 0.0), f0

    def _knots(self) -> np.ndarray:
        """The ``F0`` at which a channel's best ``D`` meets a bound (0, or ``1 - F0``): (6,), by bound then channel."""
        with np.errstate(divide="ignore", invalid="ignore"):
            at_zero = (self.ya - self.ab0) / self.ab1
            at_top = (self.ya - self.ab0 - self.aa) / (self.ab1 - self.aa)
        return np.nan_to_num(np.concatenate([at_zero, at_top]), nan=-1.0, posinf=-1.0, neginf=-1.0)


def _argmin_piecewise(h, knots: np.ndarray, top: float) -> float:
    """The exact minimiser over [0, ``top``] of ``h``, a function of one variable that is
    quadratic between ``knots`` (vectorised: ``h`` takes an array): the best of the ends,
    the knots and each piece's vertex (from three points of the piece)."""
    x = np.unique(np.concatenate([[0.0, top], knots[(knots > 0.0) & (knots < top)]]))
    lo, hi = x[:-1], x[1:]
    mid = 0.5 * (lo + hi)
    h_lo, h_mid, h_hi = h(lo), h(mid), h(hi)
    curvature = h_lo - 2.0 * h_mid + h_hi
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = mid - 0.25 * (hi - lo) * (h_hi - h_lo) / curvature
    vertex = np.where(curvature > 0.0, np.clip(np.nan_to_num(vertex, nan=0.0), lo, hi), lo)
    candidates = np.concatenate([x, vertex])
    return float(candidates[int(np.argmin(h(candidates)))])


def _cosine(rng: np.random.Generator, n: int) -> np.ndarray:
    """Directions distributed as cos(theta) / pi over the upper hemisphere."""
    u1, u2 = rng.random(n), rng.random(n)
    return cosine_hemisphere(u1, u2, min_cos2=1e-12)
