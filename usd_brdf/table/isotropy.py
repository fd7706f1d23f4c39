"""How much of a table an isotropic format loses: the table against its azimuthal average.

An isotropic BRDF is unchanged when both directions turn together about the normal.
Its azimuthal average ``f_iso(wi, wo) = mean over psi of f(R_psi wi, R_psi wo)``
(``R_psi`` a turn by ``psi`` about +Z) is what an isotropic format (MERL, ``.mbsdf``)
can store. :func:`isotropy_loss` measures ``|f - f_iso| / f_iso`` at seeded random
pairs, directions uniform in projected solid angle, every channel: the median and p95
of what converting would lose. Tables in an isotropic parameterization lose nothing.
"""

from __future__ import annotations

import numpy as np

from ..frames import spherical_to_direction

ISOTROPIC = ("incidentOutgoingIsotropic", "halfDifferenceIsotropic")
N_PAIRS, N_TURNS = 4000, 24
#: A table is anisotropic (an isotropic format would change it) when its loss exceeds either
#: bound. A grid's own azimuthal interpolation of an isotropic material stays well below them
#: (GGX alpha 0.2 on a 16 x 32 x 32 x 64 grid: 0.14% median, 2.8% p95; silk: 68%, 340%).
ANISOTROPIC_MEDIAN, ANISOTROPIC_P95 = 0.01, 0.10


def is_anisotropic(loss: dict) -> bool:
    return loss["median"] > ANISOTROPIC_MEDIAN or loss["p95"] > ANISOTROPIC_P95


def _cosine_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    r, phi = np.sqrt(rng.random(n)), rng.uniform(0.0, 2.0 * np.pi, n)
    return spherical_to_direction(np.arcsin(np.clip(r, 0.0, 1.0)), phi)


def _turn(w: np.ndarray, psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([c * w[:, 0] - s * w[:, 1], s * w[:, 0] + c * w[:, 1], w[:, 2]], axis=1)


def isotropy_loss(table, seed: int = 0) -> dict:
    """``{"median", "p95"}`` of ``|f - f_iso| / f_iso`` (see the module docstring)."""
    if table.parameterization in ISOTROPIC:
        return {"median": 0.0, "p95": 0.0}
    rng = np.random.default_rng(seed)
    wi, wo = _cosine_directions(rng, N_PAIRS), _cosine_directions(rng, N_PAIRS)
    f = table.eval(wi, wo).astype(np.float64)
    turns = np.arange(N_TURNS) * (2.0 * np.pi / N_TURNS)
    f_iso = sum(table.eval(_turn(wi, psi), _turn(wo, psi)).astype(np.float64) for psi in turns) / N_TURNS
    keep = f_iso > 1e-6 * max(float(f_iso.max()), 1e-30)
    err = np.abs(f - f_iso)[keep] / f_iso[keep]
    return {"median": float(np.median(err)), "p95": float(np.percentile(err, 95))}
