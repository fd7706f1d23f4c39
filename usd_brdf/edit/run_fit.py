"""Leave-one-out predictions along a 1-D sequence of samples (a run of constant phi_o).

Values are log f per channel; the coordinate is theta_o (radians) along a run, or any
other 1-D coordinate. Used by the outlier detectors of :mod:`usd_brdf.edit.outliers`.
"""

from __future__ import annotations

import numpy as np


def neighbours(usable: np.ndarray, depth: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(n, depth)`` of the nearest usable samples before and after each sample (-1: none)."""
    n = len(usable)
    pos = np.where(usable, np.arange(n), -1)
    before = np.concatenate([[-1], np.maximum.accumulate(pos)[:-1]])
    rpos = np.where(usable[::-1], np.arange(n), -1)
    after_r = np.concatenate([[-1], np.maximum.accumulate(rpos)[:-1]])
    after = np.where(after_r[::-1] >= 0, n - 1 - after_r[::-1], -1)
    prev, nxt = [before], [after]
    for _ in range(depth - 1):
        prev.append(np.where(prev[-1] >= 0, before[np.maximum(prev[-1], 0)], -1))
        nxt.append(np.where(nxt[-1] >= 0, after[np.maximum(nxt[-1], 0)], -1))
    return np.stack(prev, axis=1), np.stack(nxt, axis=1)


@np.errstate(divide="ignore", invalid="ignore")  # coincident nodes: that candidate is invalid anyway
def lagrange_at_zero(t: list[np.ndarray], y: list[np.ndarray]) -> np.ndarray:
    """Polynomial through points ``(t_k, y_k)`` (arrays over samples) evaluated at t = 0."""
    out = 0.0
    for k in range(len(t)):
        w = 1.0
        for m in range(len(t)):
            if m != k:
                w = w * (-t[m]) / (t[k] - t[m])
        out = out + w[:, None] * y[k]
    return out


def quadratic_ls_at_zero(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares quadratic through ``(n, 4)`` points per sample, at t = 0: ``(n, C)``."""
    a = np.stack([t * t, t, np.ones_like(t)], axis=-1)                  # (n, 4, 3)
    ata = np.einsum("nki,nkj->nij", a, a) + 1e-15 * np.eye(3)
    aty = np.einsum("nki,nkc->nic", a, y)
    return np.linalg.solve(ata, aty)[:, 2, :]


def residuals(theta: np.ndarray, y: np.ndarray, usable: np.ndarray, max_gap: float = np.inf) -> np.ndarray:
    """The smallest leave-one-out log residual per sample over several neighbour subsets.

    Candidates: a least-squares quadratic through two usable neighbours on each side,
    a line through the nearest on each side, and line and quadratic extrapolations
    from two or three neighbours on one side. A genuine sample next to an outlier
    keeps at least one clean candidate; a true outlier disagrees with all of them.
    Neighbours further than ``max_gap`` (radians) are not used. NaN where no
    candidate exists.
    """
    prev, nxt = neighbours(usable)
    far = lambda j: np.where(j >= 0, np.abs(theta[np.maximum(j, 0)] - theta[:, None]) > max_gap, False)  # noqa: E731
    prev, nxt = (np.where(np.maximum.accumulate(far(j), axis=1), -1, j) for j in (prev, nxt))
    def t(j):  # offsets in theta from each sample to its neighbour(s) j
        return theta[np.maximum(j, 0)] - (theta[:, None] if j.ndim == 2 else theta)

    def v(j):
        return y[np.maximum(j, 0)]

    cands, valid = [], []
    both2 = (prev[:, 1] >= 0) & (nxt[:, 1] >= 0)
    nb = np.stack([prev[:, 1], prev[:, 0], nxt[:, 0], nxt[:, 1]], axis=1)
    quad = np.full(y.shape, np.nan)
    quad[both2] = quadratic_ls_at_zero(t(nb)[both2], v(nb)[both2])
    cands.append(quad)
    valid.append(both2)
    cands.append(lagrange_at_zero([t(prev[:, 0]), t(nxt[:, 0])], [v(prev[:, 0]), v(nxt[:, 0])]))
    valid.append((prev[:, 0] >= 0) & (nxt[:, 0] >= 0))
    for side in (prev, nxt):
        cands.append(lagrange_at_zero([t(side[:, 0]), t(side[:, 1])], [v(side[:, 0]), v(side[:, 1])]))
        valid.append(side[:, 1] >= 0)
        cands.append(lagrange_at_zero([t(side[:, k]) for k in range(3)], [v(side[:, k]) for k in range(3)]))
        valid.append(side[:, 2] >= 0)
    with np.errstate(all="ignore"):
        resid = y[None] - np.stack(cands)                              # (candidates, n, C)
        score = np.where(np.stack(valid), np.max(np.abs(resid), axis=2), np.inf)
    best = np.argmin(score, axis=0)
    out = resid[best, np.arange(len(theta))]
    out[~np.isfinite(score.min(axis=0))] = np.nan
    return out


def one_sided(usable: np.ndarray) -> np.ndarray:
    """Samples with usable neighbours on one side only (run ends): predictions extrapolate."""
    before = np.cumsum(usable) - usable
    after = np.cumsum(usable[::-1])[::-1] - usable
    return (before == 0) | (after == 0)


def median_step(theta: np.ndarray) -> float:
    """The run's typical theta_o spacing (radians; 0 for a single sample)."""
    return float(np.median(np.diff(theta))) if len(theta) > 1 else 0.0
