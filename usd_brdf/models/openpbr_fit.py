"""The least-squares fit of OpenPBR Surface to a measured (or any) BRDF, by variable projection.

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

**Variable projection.** Once the lobe shapes are fixed (the *shape* parameters:
roughnesses, anisotropies, rotations, F0s, fuzz and coat weights, coat colour), each
channel of the model is, with ``x`` its base colour, ``s`` its specular colour and ``z``
its fuzz weight times fuzz colour::

    f = z P + C + U(x) (s Q + x S + m(x) M)

``P`` the fuzz lobe, ``C`` the coat lobe (white), ``Q`` the specular lobe and ``S, M`` the
EON diffuse's single- and multiple-scattering shapes, each under the throughputs of the
layers above it (:mod:`usd_brdf.models.openpbr_basis`); ``m(x) = x^2 E_avg / (1 - x (1 -
E_avg))`` (EON's multiple-scattering colour) and ``U(x)`` the coat's colour and darkening
(1 without a coat). The colours are solved per channel from the 4 x 4 inner products of
``P, Q, S, M`` and their products with the target (:mod:`usd_brdf.models.openpbr_colours`),
so only the shape parameters go to ``scipy.optimize.least_squares`` (7 without a coat,
15 with one), on the projected residual.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from .openpbr import Geometry, OpenPbrSurface, f0_to_ior, ior_to_f0, modulated_ior, openpbr_anisotropy, openpbr_f
from .openpbr_basis import Lobes
from .openpbr_colours import projected_residual
from .preview import FIT_PAIRS, _cosine

SEARCH_PAIRS = 1000        # pairs for the starts and the coat trial
POLISH_PAIRS = 6000        # pairs for the polish (the error is reported on all the pairs)
START_EVALS = 4            # least-squares iterations (each with a finite-difference Jacobian) of each start,
SEARCH_EVALS = 12          # then of the best start, and of the coat trial
COAT_EVALS = 20
COAT_TRIAL_EVALS = 6        # the coat goes on to COAT_EVALS only if it helps by COAT_GAIN after these
POLISH_EVALS = 6
# The relative error reduction a coat must bring to be kept. OpenPBR's coat reflection is
# achromatic, so the Material's tint and scale (multiplies on the graph's colours) do not
# reach it: a coat costs override fidelity, and must earn it (5%: the shipped silk's gains 52%,
# the demo's measured silk 22%; a 2.6% coat on a coarse 8 x 10 x 18 x 36 silk is dropped).
COAT_GAIN = 0.05
ROUGHNESS_MIN = 0.02        # below this a lobe is a mirror the tracer cannot sample from a table's view
ANISOTROPY_MAX = 0.98
F0_MAX = 0.95
COAT_DARKENING = 1.0        # the spec's default, authored as is
# shape parameters: name, lower, upper, size (the coat colour takes 3 slots)
BASE = (("base_diffuse_roughness", 0.0, 1.0, 1), ("specular_roughness", ROUGHNESS_MIN, 1.0, 1),
        ("specular_roughness_anisotropy", 0.0, ANISOTROPY_MAX, 1), ("specular_rotation", -np.pi, np.pi, 1),
        ("specular_f0", 0.0, F0_MAX, 1), ("fuzz_weight", 0.0, 1.0, 1), ("fuzz_roughness", 0.01, 1.0, 1))
COAT = (("coat_weight", 0.0, 1.0, 1), ("coat_color", 0.0, 1.0, 3), ("coat_roughness", ROUGHNESS_MIN, 1.0, 1),
        ("coat_roughness_anisotropy", 0.0, ANISOTROPY_MAX, 1), ("coat_rotation", -np.pi, np.pi, 1),
        ("coat_f0", 0.0, F0_MAX, 1))
START = {"base_diffuse_roughness": 0.3, "specular_roughness": 0.4, "specular_roughness_anisotropy": 0.5,
         "specular_f0": 0.05, "fuzz_weight": 0.2, "fuzz_roughness": 0.5}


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

    The starts (two tangent rotations 90 degrees apart, :data:`START_EVALS` iterations
    each; the better one goes on) and the coat trial run on the first :data:`SEARCH_PAIRS` pairs, the polish on the first :data:`POLISH_PAIRS`; the
    error is reported on all ``pairs`` (the preview fit's pairs for the same seed).
    """
    if n_channels != 3:
        raise ValueError(f"the OpenPBR fit needs RGB, got {n_channels} channels")
    with threadpool_limits(limits=1, user_api="blas"):     # small vectors: BLAS threads only add hand-offs
        return _fit(f, pairs, seed)


def _fit(f, pairs: int, seed: int) -> OpenPbrFit:
    rng = np.random.default_rng(seed)
    wi, wo = _cosine(rng, pairs), _cosine(rng, pairs)
    target = np.asarray(f(wi, wo), dtype=np.float64)
    scale = float(np.sqrt(np.mean(target ** 2))) or 1.0
    full = Geometry.of(wi, wo)
    search = _Projected.of(wi, wo, target, scale, min(SEARCH_PAIRS, pairs))
    polish = _Projected.of(wi, wo, target, scale, min(POLISH_PAIRS, pairs))

    starts = [search.solve(vector({**START, "specular_rotation": rotation}, BASE), BASE, START_EVALS)
              for rotation in (0.0, 0.5 * np.pi)]
    best = search.solve(min(starts, key=lambda sol: sol.cost).x, BASE, SEARCH_EVALS)
    values = dict(unpack(best.x, BASE))
    values.update({"coat_weight": 0.5, "coat_color": np.ones(3), "coat_roughness": 0.4,
                   "coat_roughness_anisotropy": 0.5, "coat_rotation": _wrap(values["specular_rotation"] + 0.5 * np.pi),
                   "coat_f0": 0.1})
    coated = search.solve(vector(values, BASE + COAT), BASE + COAT, COAT_TRIAL_EVALS)
    if coated.cost <= (1.0 - COAT_GAIN) ** 2 * best.cost:    # promising: go on
        coated = search.solve(coated.x, BASE + COAT, COAT_EVALS - COAT_TRIAL_EVALS)
    plain = polish.solve(best.x, BASE, POLISH_EVALS)
    plain_surface = polish.surface(plain.x, BASE)
    plain_error = _error(full, plain_surface, target, scale)
    if coated.cost <= (1.0 - COAT_GAIN) ** 2 * best.cost:    # the coat helps on the search pairs
        coated = polish.solve(coated.x, BASE + COAT, POLISH_EVALS)
        coated_surface = polish.surface(coated.x, BASE + COAT)
        coated_error = _error(full, coated_surface, target, scale)
        if coated_error <= (1.0 - COAT_GAIN) * plain_error:
            return OpenPbrFit(coated_surface, coated_error, plain_error, pairs, seed)
    return OpenPbrFit(plain_surface, plain_error, plain_error, pairs, seed)


def _error(g: Geometry, surface: OpenPbrSurface, target: np.ndarray, scale: float) -> float:
    """``rms(f_openpbr - target) / scale``, ``f_openpbr`` evaluated by the model itself."""
    return float(np.sqrt(np.mean((openpbr_f(g, surface) - target) ** 2))) / scale


@dataclass(frozen=True)
class _Projected:
    """The projected problem on a set of pairs: the residual of the best colours for shape
    parameters (with the buffers the compiled kernels fill)."""

    lobes: Lobes
    target: np.ndarray
    scale: float
    buffers: tuple = field(repr=False)

    @staticmethod
    def of(wi, wo, target, scale, n) -> "_Projected":
        t = np.ascontiguousarray(target[:n], dtype=np.float64)
        return _Projected(Lobes(wi[:n], wo[:n]), t, scale, (np.empty((n, 4)), np.empty(n), np.empty((n, 3))))

    def solve(self, x0, layout, max_nfev):
        lower, upper = bounds(layout)
        return least_squares(lambda p: self.residual(p, layout)[0].ravel().copy(), np.clip(x0, lower, upper),
                             bounds=(lower, upper), x_scale="jac", max_nfev=max_nfev, diff_step=1e-4,
                             tr_solver="lsmr")

    def residual(self, p, layout):
        """``(residual (N, 3), (x, s, z))`` for shape parameters ``p``: the scaled residual of
        the best colours (base, specular, fuzz weight times fuzz colour; each (3,))."""
        v = dict(unpack(p, layout))
        spec_r, eta = v["specular_roughness"], f0_to_ior(v["specular_f0"])
        cw = v.get("coat_weight", 0.0)
        coat, coat_ior = None, 1.5
        if cw > 0.0:            # the coat roughens the specular and divides its IOR, as openpbr_f does
            coat_ior = f0_to_ior(v["coat_f0"])
            coated_r = min(1.0, 2.0 * v["coat_roughness"] ** 4 + spec_r ** 4) ** 0.25
            spec_r = spec_r + cw * (coated_r - spec_r)
            ratio = eta / coat_ior
            ratio = ratio if ratio > 1.0 else coat_ior / eta
            eta = eta + cw * (ratio - eta)
            coat = (cw, *openpbr_anisotropy(v["coat_roughness"], v["coat_roughness_anisotropy"]), v["coat_rotation"],
                    coat_ior)
        ax, ay = openpbr_anisotropy(spec_r, v["specular_roughness_anisotropy"])
        basis, fixed, residual = self.buffers
        _, _, e_avg = self.lobes.columns((ax, ay, v["specular_rotation"], modulated_ior(eta, 1.0)), coat,
                                         v["base_diffuse_roughness"], (v["fuzz_weight"], v["fuzz_roughness"]),
                                         (basis, fixed))
        coat_color = np.asarray(v.get("coat_color", np.ones(3)), dtype=np.float64)
        colours = projected_residual(basis, fixed, self.target, self.scale, v["fuzz_weight"], cw, coat_color,
                                     coat_ior, COAT_DARKENING, e_avg, residual)
        return residual, colours

    def surface(self, p, layout) -> OpenPbrSurface:
        """The surface of shape parameters ``p`` with its best colours."""
        values = dict(unpack(p, layout))
        x, s, z = self.residual(p, layout)[1]
        w = values["fuzz_weight"]
        values.update(base_color=x, specular_color=s, fuzz_color=np.clip(z / w, 0.0, 1.0) if w > 0.0 else np.ones(3))
        return surface_of(values)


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


def surface_of(values: dict) -> OpenPbrSurface:
    """The surface of fitted values by name (F0s authored as IORs, rotations wrapped)."""
    values = dict(values)
    values["specular_ior"] = f0_to_ior(values.pop("specular_f0"))
    values["specular_rotation"] = _wrap(values["specular_rotation"])
    if "coat_f0" in values:
        values["coat_ior"] = f0_to_ior(values.pop("coat_f0"))
        values["coat_rotation"] = _wrap(values["coat_rotation"])
        values["coat_darkening"] = COAT_DARKENING
    return OpenPbrSurface(**values)


__all__ = ["OpenPbrFit", "fit_openpbr", "surface_of", "ior_to_f0"]
