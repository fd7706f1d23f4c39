"""Directions, spherical angles, the local shading frame, half/difference angles.

Conventions (DESIGN.md, fixed for the whole project):

* Local frame: normal +Z, tangent +X (for fabrics, the warp thread), bitangent +Y.
* ``w = (sin(theta) cos(phi), sin(theta) sin(phi), cos(theta))`` with ``theta`` in
  [0, pi/2] measured from the normal and ``phi`` in [0, 2 pi) measured from +X toward +Y.
* ``wi`` points toward the light, ``wo`` toward the detector or camera; both point
  away from the surface.
* Angles are radians.

Every function is vectorised: directions are ``(N, 3)`` float arrays (a single
``(3,)`` direction also works), angles are arrays of matching shape.

Half/difference angles follow Rusinkiewicz, "A New Change of Variables for
Efficient BRDF Representation", EGWR 1998: ``h = normalize(wi + wo)`` has spherical
angles ``(theta_h, phi_h)``; the difference vector ``d`` is ``wi`` expressed in the
frame where ``h`` is the pole, i.e. ``d = R_y(-theta_h) R_z(-phi_h) wi``, with
angles ``(theta_d, phi_d)``. Swapping ``wi`` and ``wo`` keeps ``h`` and maps
``phi_d`` to ``phi_d + pi``.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi
HALF_PI = 0.5 * np.pi


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along ``v`` (``(..., 3)``); zero vectors stay zero."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def wrap_angle(phi: np.ndarray, period: float = TWO_PI) -> np.ndarray:
    """``phi`` folded into [0, period)."""
    out = np.mod(phi, period)
    # np.mod can return exactly ``period`` for tiny negative inputs.
    return np.where(out >= period, 0.0, out)


def spherical_to_direction(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Unit directions ``(..., 3)`` in the local frame from polar ``theta`` and azimuth ``phi``."""
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    s = np.sin(theta)
    return np.stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)], axis=-1)


def direction_to_spherical(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(theta, phi)`` of unit directions ``w`` (``(..., 3)``, local frame).

    ``theta`` in [0, pi] (below-horizon directions give theta > pi/2), ``phi`` in
    [0, 2 pi). At the pole ``phi`` is 0.
    """
    w = np.asarray(w, dtype=np.float64)
    theta = np.arccos(np.clip(w[..., 2], -1.0, 1.0))
    phi = wrap_angle(np.arctan2(w[..., 1], w[..., 0]))
    return theta, phi


# --- the local shading frame -------------------------------------------------------


TANGENT_MIN = 1e-6      # a tangent this close to parallel with the normal is replaced


def local_frame(normal: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    """Orthonormal frames ``(..., 3, 3)`` whose rows are (tangent, bitangent, normal).

    ``tangent`` is made orthogonal to ``normal`` (Gram-Schmidt, applied twice); the
    bitangent is ``normal x tangent``, so the frame is right-handed. Where the
    tangent is (within ``TANGENT_MIN``) parallel to the normal, an arbitrary
    perpendicular tangent is chosen
    (Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 2017).
    """
    n = normalize(normal)
    t = np.asarray(tangent, dtype=np.float64)
    t = t - np.sum(t * n, axis=-1, keepdims=True) * n
    t = t - np.sum(t * n, axis=-1, keepdims=True) * n        # twice: exact to rounding when t is near n
    t_len = np.linalg.norm(t, axis=-1, keepdims=True)
    fallback = _any_perpendicular(n)
    t = np.where(t_len > TANGENT_MIN, t / np.maximum(t_len, 1e-300), fallback)
    b = np.cross(n, t)
    return np.stack([t, b, n], axis=-2)


def _any_perpendicular(n: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to unit ``n`` (Duff et al. 2017, branchless)."""
    sign = np.where(n[..., 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[..., 2])
    b = n[..., 0] * n[..., 1] * a
    return np.stack([1.0 + sign * n[..., 0] ** 2 * a, sign * b, -sign * n[..., 0]], axis=-1)


def world_to_local(frame: np.ndarray, w: np.ndarray) -> np.ndarray:
    """World-space directions expressed in ``frame`` (rows tangent, bitangent, normal)."""
    return np.einsum("...ij,...j->...i", frame, w)


def local_to_world(frame: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Local-frame directions expressed in world space (inverse of :func:`world_to_local`)."""
    return np.einsum("...ji,...j->...i", frame, w)


def rotate_about_normal(w: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """Local directions rotated by ``angle`` (radians) about +Z, counter-clockwise seen from +Z."""
    w = np.asarray(w, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    x = c * w[..., 0] - s * w[..., 1]
    y = s * w[..., 0] + c * w[..., 1]
    return np.stack([x, y, w[..., 2]], axis=-1)


# --- Rusinkiewicz half/difference angles -------------------------------------------


def _rotate_z(w: np.ndarray, angle: np.ndarray) -> np.ndarray:
    return rotate_about_normal(w, angle)


def _rotate_y(w: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    x = c * w[..., 0] + s * w[..., 2]
    z = -s * w[..., 0] + c * w[..., 2]
    return np.stack([x, w[..., 1], z], axis=-1)


def half_vector(wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """Unit half vector ``normalize(wi + wo)`` (local frame)."""
    return normalize(np.asarray(wi, dtype=np.float64) + np.asarray(wo, dtype=np.float64))


def to_half_diff(
    wi: np.ndarray, wo: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rusinkiewicz angles ``(theta_h, phi_h, theta_d, phi_d)`` of direction pairs.

    ``theta_h`` in [0, pi/2] for upper-hemisphere pairs, ``phi_h`` and ``phi_d`` in
    [0, 2 pi), ``theta_d`` in [0, pi/2]. The pair must not be exactly opposite.
    """
    wi = np.asarray(wi, dtype=np.float64)
    h = half_vector(wi, wo)
    theta_h, phi_h = direction_to_spherical(h)
    d = _rotate_y(_rotate_z(wi, -phi_h), -theta_h)
    theta_d, phi_d = direction_to_spherical(d)
    return theta_h, phi_h, theta_d, phi_d


def from_half_diff(
    theta_h: np.ndarray, phi_h: np.ndarray, theta_d: np.ndarray, phi_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Directions ``(wi, wo)`` from Rusinkiewicz angles (inverse of :func:`to_half_diff`).

    Combinations whose ``wi`` or ``wo`` falls below the horizon are returned as they
    are (negative z); callers decide what that means.
    """
    d = spherical_to_direction(theta_d, phi_d)
    d_o = d * np.array([-1.0, -1.0, 1.0])  # phi_d + pi: the mirror of d about h
    wi = _rotate_z(_rotate_y(d, theta_h), phi_h)
    wo = _rotate_z(_rotate_y(d_o, theta_h), phi_h)
    return wi, wo


def delta_phi(phi_i: np.ndarray, phi_o: np.ndarray) -> np.ndarray:
    """Azimuth difference ``phi_o - phi_i`` in [0, 2 pi)."""
    return wrap_angle(np.asarray(phi_o) - np.asarray(phi_i))


def fold_delta_phi(dphi: np.ndarray) -> np.ndarray:
    """Azimuth difference mirrored into [0, pi] (isotropy: f depends on |phi_o - phi_i| only)."""
    d = wrap_angle(dphi)
    return np.where(d > np.pi, TWO_PI - d, d)
