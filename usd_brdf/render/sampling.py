"""Warps from the unit square to directions, with their densities; the MIS heuristic.

All directions are unit vectors in the local frame (normal +Z) unless a function says
world; densities are per steradian. Cosine-weighted hemisphere sampling is
:func:`usd_brdf.hemisphere.cosine_hemisphere`.
"""

from __future__ import annotations

import numpy as np


def uniform_cone(u1: np.ndarray, u2: np.ndarray, cos_max: float) -> np.ndarray:
    """Directions uniform in the cone about +Z of half-angle acos(cos_max)."""
    cos_t = 1.0 - u1 * (1.0 - cos_max)
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    phi = 2.0 * np.pi * u2
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)


def uniform_cone_pdf(cos_max: float) -> float:
    """Density of :func:`uniform_cone`: 1 / (2 pi (1 - cos_max))."""
    return 1.0 / (2.0 * np.pi * (1.0 - cos_max))


def ggx_visible_normal(wo: np.ndarray, alpha_x: float, alpha_y: float, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Microfacet normals with density D_wo(h) = G1(wo) max(0, wo.h) D(h) / cos(theta_o)
    (Heitz, "Sampling the GGX Distribution of Visible Normals", JCGT 2018)."""
    vh = np.stack([alpha_x * wo[:, 0], alpha_y * wo[:, 1], wo[:, 2]], axis=-1)
    vh /= np.linalg.norm(vh, axis=-1, keepdims=True)
    lensq = vh[:, 0] ** 2 + vh[:, 1] ** 2
    inv = np.where(lensq > 0.0, 1.0 / np.sqrt(np.maximum(lensq, 1e-300)), 0.0)
    t1 = np.where(lensq[:, None] > 0.0, np.stack([-vh[:, 1] * inv, vh[:, 0] * inv, np.zeros_like(inv)], -1),
                  np.array([1.0, 0.0, 0.0]))
    t2 = np.cross(vh, t1)
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    p1, p2 = r * np.cos(phi), r * np.sin(phi)
    s = 0.5 * (1.0 + vh[:, 2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(1.0 - p1 * p1, 0.0)) + s * p2
    p3 = np.sqrt(np.maximum(1.0 - p1 * p1 - p2 * p2, 0.0))
    nh = p1[:, None] * t1 + p2[:, None] * t2 + p3[:, None] * vh
    h = np.stack([alpha_x * nh[:, 0], alpha_y * nh[:, 1], np.maximum(nh[:, 2], 1e-9)], axis=-1)
    return h / np.linalg.norm(h, axis=-1, keepdims=True)


def reflect(w: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``w`` mirrored about ``h``: ``2 (w.h) h - w``."""
    return 2.0 * np.sum(w * h, axis=-1, keepdims=True) * h - w


def power_heuristic(pdf_a: np.ndarray, pdf_b: np.ndarray) -> np.ndarray:
    """Veach's power heuristic (beta = 2) weight of strategy a against b; 1 where b is 0."""
    a2, b2 = pdf_a * pdf_a, pdf_b * pdf_b
    return np.where(a2 > 0.0, a2 / np.maximum(a2 + b2, 1e-300), 0.0)
