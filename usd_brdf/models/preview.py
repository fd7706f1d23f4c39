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
from scipy.optimize import least_squares

from ..frames import half_vector
from ..hemisphere import cosine_hemisphere
from .base import BrdfModel, as_rgb

ROUGHNESS_MIN = 0.001       # the glslfx clamps roughness here
F0_MAX = 0.9                # the fitted specular level's bound: ior <= 37 (Blender's IOR input goes to 1000)
FIT_PAIRS = 6000
FIT_STARTS = (0.15, 0.35, 0.6)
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
    [0.001, 1]; the best of a few roughness starts is kept. ``error`` is
    ``rms(f_preview - f) / rms(f)`` over the same pairs.
    """
    if n_channels != 3:
        raise ValueError(f"the preview fit needs RGB, got {n_channels} channels")
    if workflow not in WORKFLOWS:
        raise ValueError(f"workflow: expected one of {WORKFLOWS}, found {workflow!r}")
    rng = np.random.default_rng(seed)
    wi, wo = _cosine(rng, pairs), _cosine(rng, pairs)
    target = np.asarray(f(wi, wo), dtype=np.float64)
    scale = float(np.sqrt(np.mean(target ** 2))) or 1.0
    white = workflow == "metallic"
    n_f0 = 1 if white else 3
    n = 3 + n_f0 + 1

    def unpack(p):
        return p[0:3], np.broadcast_to(p[3:3 + n_f0], (3,)), p[-1]

    def residual(p):
        d, f0, r = unpack(p)
        return ((_preview_f(wi, wo, d, f0, r) - target) / scale).ravel()

    def jacobian(p):
        # f is bilinear in (d, F0) per channel: those columns are exact; roughness by a
        # forward difference (what least_squares would do for all of them).
        d, f0, r = unpack(p)
        s, spec_term = _preview_terms(wi, wo, r)
        F = f0[None, :] + (1.0 - f0[None, :]) * s[:, None]
        jac = np.zeros((pairs, 3, n))
        for c in range(3):
            jac[:, c, c] = (1.0 - F[:, c]) / np.pi
            jac[:, c, 3 + (0 if white else c)] = (1.0 - s) * (spec_term - d[c] / np.pi)
        step = 1e-6 * max(1.0, abs(r))
        r_step = r + step if r + step <= 1.0 else r - step
        jac[:, :, -1] = (_preview_f(wi, wo, d, f0, r_step) - _preview_f(wi, wo, d, f0, r)) / (r_step - r)
        return jac.reshape(pairs * 3, n) / scale

    albedo = np.clip(np.pi * np.median(target, axis=0), 0.0, 1.0)
    lower = [0.0] * (3 + n_f0) + [ROUGHNESS_MIN]
    upper = [1.0] * 3 + [F0_MAX if white else 1.0] * n_f0 + [1.0]
    best = None
    for r0 in FIT_STARTS:
        x0 = np.concatenate([albedo, np.full(n_f0, 0.04), [r0]])
        sol = least_squares(residual, x0, bounds=(lower, upper), x_scale="jac", jac=jacobian, tr_solver="lsmr")
        if best is None or sol.cost < best.cost:
            best = sol
    p = best.x
    error = float(np.sqrt(np.mean(residual(p) ** 2)))
    d, f0, r = unpack(p)
    return PreviewFit(PreviewSurface(d.copy(), np.array(f0, dtype=np.float64), float(r)), error, pairs, seed,
                      workflow)


def _cosine(rng: np.random.Generator, n: int) -> np.ndarray:
    """Directions distributed as cos(theta) / pi over the upper hemisphere."""
    u1, u2 = rng.random(n), rng.random(n)
    return cosine_hemisphere(u1, u2, min_cos2=1e-12)
