"""Integrals over, and sampling of, the hemisphere of local-frame directions (normal +Z).

Quadrature nodes and weights in solid angle, the directional albedo of any BRDF
given as a callable ``f(wi, wo) -> (N, C)`` in 1/sr without the cosine, and
cosine-weighted sampling (the one home of that warp).
"""

from __future__ import annotations

import numpy as np

from .frames import TWO_PI, spherical_to_direction

INV_PI = 1.0 / np.pi


def hemisphere_quadrature(n_mu: int = 128, n_phi: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Directions ``(M, 3)`` and solid-angle weights ``(M,)`` over the upper hemisphere.

    Gauss-Legendre in ``mu = cos(theta)`` on [0, 1] times the midpoint rule in
    ``phi``: ``sum(weights * g(w))`` approximates the integral of ``g`` over the
    hemisphere in sr (``sum(weights) = 2 pi``). No cosine is included: multiply by
    ``w[:, 2]`` for projected solid angle.
    """
    x, wx = np.polynomial.legendre.leggauss(n_mu)
    mu = 0.5 * (x + 1.0)
    w_mu = 0.5 * wx
    phi = (np.arange(n_phi) + 0.5) * (TWO_PI / n_phi)
    mu_g, phi_g = np.meshgrid(mu, phi, indexing="ij")
    theta = np.arccos(mu_g)
    dirs = spherical_to_direction(theta, phi_g).reshape(-1, 3)
    weights = np.repeat(w_mu * (TWO_PI / n_phi), n_phi)
    return dirs, weights


def cosine_hemisphere(u1: np.ndarray, u2: np.ndarray, min_cos2: float = 0.0) -> np.ndarray:
    """Unit directions ``(..., 3)`` in the local frame with density ``cos(theta) / pi`` per
    steradian over the upper hemisphere, from uniform ``u1``, ``u2`` in [0, 1) (Malley's
    method: a uniform point on the unit disk lifted onto the hemisphere).

    ``cos(theta) = sqrt(max(1 - u1, min_cos2))``: a small positive ``min_cos2`` keeps the
    directions off the horizon (they are then not exactly unit there).
    """
    r, phi = np.sqrt(u1), TWO_PI * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1.0 - u1, min_cos2))], axis=-1)


def cosine_hemisphere_pdf(w: np.ndarray) -> np.ndarray:
    """Density per steradian of :func:`cosine_hemisphere` at local ``w``: ``cos(theta) / pi``
    above the horizon, else 0."""
    return np.maximum(w[..., 2], 0.0) * INV_PI


def directional_albedo(
    f, wo: np.ndarray, n_mu: int = 192, n_phi: int = 384, chunk: int = 1 << 20
) -> np.ndarray:
    """Directional albedo ``rho(wo) = integral of f(wi, wo) cos(theta_i) dwi`` over the hemisphere.

    ``f`` is any callable ``(wi, wo) -> (N, C)`` with values in 1/sr (a model's or a
    table's ``eval``). Returns ``(len(wo), C)``, dimensionless; energy conservation
    requires ``rho <= 1``. By reciprocity this also equals the albedo for light from ``wo``.
    """
    wo = np.atleast_2d(np.asarray(wo, dtype=np.float64))
    dirs, weights = hemisphere_quadrature(n_mu, n_phi)
    projected = weights * dirs[:, 2]
    rows = []
    for w in wo:
        acc = 0.0
        for s in range(0, len(dirs), chunk):
            wi = dirs[s : s + chunk]
            vals = np.asarray(f(wi, np.broadcast_to(w, wi.shape)), dtype=np.float64)
            acc = acc + projected[s : s + chunk] @ vals
        rows.append(acc)
    return np.array(rows)
