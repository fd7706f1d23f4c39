"""The least-squares fit of OpenPBR Surface to a measured (or any) BRDF.

The same objective as the UsdPreviewSurface fit (:func:`usd_brdf.models.preview.fit_preview`):
pairs ``(wi, wo)`` drawn (seeded) from the cosine distribution on both sides, so the
plain residual ``f_openpbr - f`` is weighted by ``cos(theta_i) cos(theta_o)``, what a
render integrates; ``error = rms(f_openpbr - f) / rms(f)`` over the same pairs. Local
frame normal +Z, tangent +X (the authored tangent); f in 1/sr without the cosine.

Fitted (bounded): base colour and diffuse roughness; specular colour, roughness,
anisotropy, the rotation of its tangent about the normal and its F0 (authored as
``specular_ior``); fuzz weight, colour and roughness. The coat (weight, colour,
roughness, anisotropy, its own tangent rotation, F0) is then tried from the no-coat
optimum and kept only where it lowers the error by :data:`COAT_GAIN` or more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .openpbr import Geometry, OpenPbrSurface, f0_to_ior, ior_to_f0, openpbr_f
from .preview import FIT_PAIRS, _cosine

SEARCH_PAIRS = 1000        # pairs for the starts and the coat trial
POLISH_PAIRS = 3000        # pairs for the polish (the error is reported on all of them)
SEARCH_EVALS = 30
POLISH_EVALS = 20
COAT_GAIN = 0.02            # relative error reduction the coat must bring to be kept
ROUGHNESS_MIN = 0.02        # below this a lobe is a mirror the tracer cannot sample from a table's view
ANISOTROPY_MAX = 0.98
F0_MAX = 0.95
# parameter vector: name, lower, upper (colours take 3 slots)
BASE = (("base_color", 0.0, 1.0, 3), ("base_diffuse_roughness", 0.0, 1.0, 1),
        ("specular_color", 0.0, 1.0, 3), ("specular_roughness", ROUGHNESS_MIN, 1.0, 1),
        ("specular_roughness_anisotropy", 0.0, ANISOTROPY_MAX, 1), ("specular_rotation", -np.pi, np.pi, 1),
        ("specular_f0", 0.0, F0_MAX, 1),
        ("fuzz_weight", 0.0, 1.0, 1), ("fuzz_color", 0.0, 1.0, 3), ("fuzz_roughness", 0.01, 1.0, 1))
COAT = (("coat_weight", 0.0, 1.0, 1), ("coat_color", 0.0, 1.0, 3), ("coat_roughness", ROUGHNESS_MIN, 1.0, 1),
        ("coat_roughness_anisotropy", 0.0, ANISOTROPY_MAX, 1), ("coat_rotation", -np.pi, np.pi, 1),
        ("coat_f0", 0.0, F0_MAX, 1))


@dataclass(frozen=True)
class OpenPbrFit:
    """The fitted OpenPBR Surface and how far it is from the target."""

    surface: OpenPbrSurface
    error: float              # relative RMS over cosine-distributed pairs (cosine-weighted), dimensionless
    error_without_coat: float  # the same for the best fit without a coat (== error when no coat is kept)
    pairs: int
    seed: int

    @property
    def coat(self) -> bool:
        return self.surface.coat_weight > 0.0


def fit_openpbr(f, n_channels: int = 3, pairs: int = FIT_PAIRS, seed: int = 0) -> OpenPbrFit:
    """Least-squares OpenPBR Surface parameters for ``f(wi, wo) -> (N, C)`` (1/sr, no cosine).

    The starts (two tangent rotations 90 degrees apart) and the coat trial run on the
    first :data:`SEARCH_PAIRS` pairs, the polish on the first :data:`POLISH_PAIRS`; the
    error is reported on all ``pairs`` (the preview fit's pairs for the same seed).
    """
    if n_channels != 3:
        raise ValueError(f"the OpenPBR fit needs RGB, got {n_channels} channels")
    rng = np.random.default_rng(seed)
    wi, wo = _cosine(rng, pairs), _cosine(rng, pairs)
    target = np.asarray(f(wi, wo), dtype=np.float64)
    scale = float(np.sqrt(np.mean(target ** 2))) or 1.0
    full = _Objective(Geometry.of(wi, wo), target, scale)
    m = min(POLISH_PAIRS, pairs)
    polish = _Objective(Geometry.of(wi[:m], wo[:m]), target[:m], scale)
    n = min(SEARCH_PAIRS, pairs)
    search = _Objective(Geometry.of(wi[:n], wo[:n]), target[:n], scale)

    base = np.clip(np.pi * np.quantile(target, 0.2, axis=0), 0.0, 1.0)
    best = None
    for rotation in (0.0, 0.5 * np.pi):
        x0 = vector({"base_color": base, "base_diffuse_roughness": 0.3, "specular_color": np.full(3, 0.8),
                     "specular_roughness": 0.4, "specular_roughness_anisotropy": 0.5,
                     "specular_rotation": rotation, "specular_f0": 0.05, "fuzz_weight": 0.2,
                     "fuzz_color": np.full(3, 0.2), "fuzz_roughness": 0.5}, BASE)
        sol = _solve(search.residual(BASE), x0, BASE, SEARCH_EVALS)
        if best is None or sol.cost < best.cost:
            best = sol
    values = dict(unpack(best.x, BASE))
    values.update({"coat_weight": 0.5, "coat_color": np.ones(3), "coat_roughness": 0.4,
                   "coat_roughness_anisotropy": 0.5, "coat_rotation": _wrap(values["specular_rotation"] + 0.5 * np.pi),
                   "coat_f0": 0.1})
    coated = _solve(search.residual(BASE + COAT), vector(values, BASE + COAT), BASE + COAT, SEARCH_EVALS)
    plain = _solve(polish.residual(BASE), best.x, BASE, POLISH_EVALS)
    plain_error = full.error(plain.x, BASE)
    if 2.0 * coated.cost <= (1.0 - COAT_GAIN) ** 2 * 2.0 * best.cost:    # the coat helps on the search pairs
        coated = _solve(polish.residual(BASE + COAT), coated.x, BASE + COAT, POLISH_EVALS)
        coated_error = full.error(coated.x, BASE + COAT)
        if coated_error <= (1.0 - COAT_GAIN) * plain_error:
            return OpenPbrFit(surface_of(coated.x, BASE + COAT), coated_error, plain_error, pairs, seed)
    return OpenPbrFit(surface_of(plain.x, BASE), plain_error, plain_error, pairs, seed)


@dataclass(frozen=True)
class _Objective:
    """The scaled residual ``(f_openpbr - target) / rms(target)`` on a set of pairs."""

    geometry: Geometry
    target: np.ndarray
    scale: float

    def residual(self, layout):
        cache: dict = {}

        def residual(p):
            return ((openpbr_f(self.geometry, surface_of(p, layout), cache) - self.target) / self.scale).ravel()
        return residual

    def error(self, p, layout) -> float:
        return _rms(self.residual(layout)(p))


def _solve(residual, x0, layout, max_nfev):
    lower, upper = bounds(layout)
    return least_squares(residual, np.clip(x0, lower, upper), bounds=(lower, upper), x_scale="jac",
                         max_nfev=max_nfev, diff_step=1e-4)


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r ** 2)))


def _wrap(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


def bounds(layout) -> tuple[np.ndarray, np.ndarray]:
    lower = np.concatenate([np.full(n, lo) for _, lo, _, n in layout])
    upper = np.concatenate([np.full(n, hi) for _, _, hi, n in layout])
    return lower, upper


def vector(values: dict, layout) -> np.ndarray:
    return np.concatenate([np.broadcast_to(np.asarray(values[name], dtype=np.float64), (n,)) for name, _, _, n in layout])


def unpack(p: np.ndarray, layout):
    at = 0
    for name, _, _, n in layout:
        yield name, (p[at:at + n].copy() if n > 1 else float(p[at]))
        at += n


def surface_of(p: np.ndarray, layout) -> OpenPbrSurface:
    """The surface a parameter vector describes (F0s authored as IORs, rotations wrapped)."""
    values = dict(unpack(p, layout))
    values["specular_ior"] = f0_to_ior(values.pop("specular_f0"))
    values["specular_rotation"] = _wrap(values["specular_rotation"])
    if "coat_f0" in values:
        values["coat_ior"] = f0_to_ior(values.pop("coat_f0"))
        values["coat_rotation"] = _wrap(values["coat_rotation"])
    return OpenPbrSurface(**values)


__all__ = ["OpenPbrFit", "fit_openpbr", "surface_of", "ior_to_f0"]
