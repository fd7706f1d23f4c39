"""Outliers of sparse scans, judged on the outgoing hemisphere instead of along runs.

When the theta_o stations of an incident direction are far apart (median run step
above ``SPARSE_STEP_DEG``), a prediction along the run extrapolates over 10 deg and
needs a floor above a x3 spike. Such scans usually have many azimuths, so the
nearest samples *across* planes are closer than those along a run. Here, per incident
direction, each sample's log f is predicted from its ``NEIGHBOURS`` nearest outgoing
directions (the sample itself left out) by a weighted least-squares quadratic in the
projected disk coordinates ``(x, y)`` of ``wo`` (local frame, normal +Z), tricube
weights in distance. Worst-first is replaced by rounds: the samples beyond the
threshold are set aside and the rest re-predicted without them, until nothing changes.

A sample is an outlier when

* its |log residual| (worst channel) exceeds ``max(k * noise, SPARSE_LOG_RATIO)``,
  times ``OUTER_FACTOR`` on the scan's outer theta_o station, where the fit
  extrapolates outward;
* its own run does not predict it within the same threshold (times ``OUTER_FACTOR``
  at run ends): a genuine feature that the hemisphere fit misses is smooth along
  theta_o. At the pole (theta_o below ``POLE_DEG``) every run measures the same
  direction, so when more than ``POLE_REPLICAS`` samples sit there the hemisphere fit
  is a comparison with replicates, not an extrapolation, and the run is not asked;
  Near the specular lobe (half vector within ``LOBE_DEG`` of the normal) the run is
  not asked: a run with 10 deg stations crosses the lobe in one or two samples, so it
  "predicts" a x4-x8 spike there as readily as the lobe. The judge there is the lobe
  itself (:func:`_lobe_suspects`): the same leave-one-out local quadratic, in rounds,
  over the near-specular samples of the direction only, in the disk coordinates
  ``(h_x, h_y)`` of the half vector, of ``log(f cos theta_o)``. In those coordinates
  a microfacet lobe is round and smooth (``D(h)`` times slowly varying terms, the
  ``1 / cos theta_o`` of the BRDF taken out), where in ``wo`` it is stretched at
  grazing; a spike is not smooth in either. Its threshold is ``LOBE_FACTOR`` times
  the one above (the lobe is sampled coarsely, and its fit is looser), without the
  outer station's ``OUTER_FACTOR``: the lobe's prediction is never taken past the range
  of the neighbours it is fitted to (:func:`_bounded_residuals`; a quadratic over a
  steep lobe's edge overshoots the peak, and flagged genuine samples 4.9 deg from the
  mirror direction), so there it does not extrapolate outward. Scans whose runs are
  further apart than ``LOBE_PLANE_GAP_DEG`` in azimuth (median; the tidy quick plan's
  8 planes), or whose lobe holds ``NEIGHBOURS`` samples or fewer, leave it to the run
  as before;
* it is not a *spike* (above its prediction) whose half vector lies within
  ``MIRROR_DEG`` of the normal: a coarsely sampled specular peak (whose lobe
  stretches in wo at grazing) and a spike on it look the same, and only the first is
  common. Drop-outs there are still found.

Values are f in 1/sr; angles radians unless named ``_DEG``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..frames import half_vector, spherical_to_direction
from ..raw import RawSamples
from ..raw.structure import Incident
from .run_fit import median_step, one_sided, residuals

TINY = 1e-12
SPARSE_STEP_DEG = 5.0    # runs coarser than this are judged on the hemisphere
SPARSE_LOG_RATIO = 0.7   # floor: a factor of e^0.7 = 2.0 from the prediction
NEIGHBOURS = 12          # nearest outgoing directions in each local fit (6 unknowns)
MIRROR_DEG = 3.0         # spikes whose half vector is this close to the normal are not flagged
OUTER_STATION_DEG = 1.0  # samples within this of the highest theta_o are on the outer station
MAX_ROUNDS = 6
OUTER_FACTOR = 1.5       # the threshold on the outer station, where the fit extrapolates outward
POLE_DEG = 0.5           # theta_o below this: the normal direction, where every run starts
POLE_REPLICAS = 4        # more samples than this at the pole: one there is judged without its run
LOBE_DEG = 16.0          # half vector this close to the normal: judged against the lobe, not the run
LOBE_FACTOR = 1.5        # the lobe fit's threshold, relative to the hemisphere fit's
LOBE_PLANE_GAP_DEG = 15.0  # ... when the runs are this close in azimuth (median), so several cross the lobe


def is_sparse(samples: RawSamples, group: Incident) -> bool:
    """True when the group's runs are coarser than ``SPARSE_STEP_DEG`` in theta_o (median over runs)."""
    steps = [median_step(samples.theta_o[r.index]) for r in group.runs if len(r.index) > 2]
    return bool(steps) and np.degrees(np.median(steps)) > SPARSE_STEP_DEG


def _local_quadratic(xy: np.ndarray, y: np.ndarray, trusted: np.ndarray) -> np.ndarray:
    """Leave-one-out prediction ``(n, C)`` of ``y`` at each ``xy`` from its trusted neighbours."""
    return _local_fit(xy, y, trusted)[0]


def _local_fit(xy: np.ndarray, y: np.ndarray, trusted: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(prediction, lo, hi)``, each ``(n, C)``: the leave-one-out weighted quadratic at each
    ``xy`` and the range of the trusted neighbours' ``y`` it was fitted to."""
    pool = np.flatnonzero(trusted)
    k = min(NEIGHBOURS + 1, len(pool))
    dist, j = cKDTree(xy[pool]).query(xy, k=k)
    j = pool[j]
    self_last = np.argsort(j == np.arange(len(xy))[:, None], axis=1, kind="stable")[:, :k - 1]
    j, dist = np.take_along_axis(j, self_last, 1), np.take_along_axis(dist, self_last, 1)
    d = xy[j] - xy[:, None, :]
    a = np.stack([np.ones_like(d[..., 0]), d[..., 0], d[..., 1], d[..., 0] ** 2, d[..., 0] * d[..., 1],
                  d[..., 1] ** 2], axis=-1)
    w = (1.0 - (dist / (1.01 * dist.max(axis=1, keepdims=True) + 1e-12)) ** 3) ** 3
    ata = np.einsum("nk,nki,nkj->nij", w, a, a) + 1e-9 * np.eye(6)
    aty = np.einsum("nk,nki,nkc->nic", w, a, y[j])
    return np.linalg.solve(ata, aty)[:, 0, :], y[j].min(axis=1), y[j].max(axis=1)


def _bounded_residuals(xy: np.ndarray, y: np.ndarray, trusted: np.ndarray) -> np.ndarray:
    """Leave-one-out log residuals ``(n, C)`` against the local quadratic or, where that
    overshoots the range of the neighbours it was fitted to, against that range, whichever
    the sample agrees with better (worst channel). At the edge of a steep lobe a quadratic
    extrapolates beyond the peak. Against the same neighbours a residual never grows, so
    a round sets nothing aside that the quadratic alone would keep; where the quadratic
    stays within its neighbours' range (almost everywhere) the two are the same."""
    pred, lo, hi = _local_fit(xy, y, trusted)
    fitted, bounded = y - pred, y - np.clip(pred, lo, hi)
    use = np.max(np.abs(bounded), axis=1) < np.max(np.abs(fitted), axis=1)
    return np.where(use[:, None], bounded, fitted)


def _limits(samples: RawSamples, idx: np.ndarray, k: float, outer_factor: float = OUTER_FACTOR) -> np.ndarray:
    """Per-sample log threshold: ``max(k * relative sigma, floor)``, times ``outer_factor`` on the outer station."""
    noise = 0.0
    if samples.sigma is not None:
        noise = np.max(samples.sigma[idx] / np.maximum(np.abs(samples.values[idx]), TINY), axis=1)
    limit = np.maximum(k * noise, SPARSE_LOG_RATIO)
    outer = samples.theta_o[idx] >= samples.theta_o[idx].max() - np.radians(OUTER_STATION_DEG)
    return np.where(outer, outer_factor * limit, limit)


def _hemisphere_suspects(samples: RawSamples, idx: np.ndarray, usable: np.ndarray, k: float):
    """Rounds of the local fit: ``(suspect mask, signed worst residual)`` over ``idx``."""
    wo = spherical_to_direction(samples.theta_o[idx], samples.phi_o[idx])
    xy, y = wo[:, :2], np.log(np.maximum(samples.values[idx], TINY))
    limit = _limits(samples, idx, k)
    trusted = usable.copy()
    for _ in range(MAX_ROUNDS):
        resid = y - _local_quadratic(xy, y, trusted)
        worst = resid[np.arange(len(idx)), np.argmax(np.abs(resid), axis=1)]
        again = usable & (np.abs(worst) <= limit)
        if np.array_equal(again, trusted):
            break
        trusted = again
    return usable & ~trusted, worst


def _run_agrees(samples: RawSamples, group: Incident, trusted: np.ndarray, k_limit: float) -> np.ndarray:
    """Per sample (global mask): its run predicts it within ``k_limit`` (times ``OUTER_FACTOR`` at run ends)."""
    agree = np.zeros(len(samples), bool)
    y = np.log(np.maximum(samples.values, TINY))
    for run in group.runs:
        ri = run.index
        if len(ri) < 3:
            continue
        theta = samples.theta_o[ri]
        max_gap = max(4.0 * median_step(theta), np.radians(10.0))
        r = np.max(np.abs(residuals(theta, y[ri], trusted[ri], max_gap)), axis=1)
        limit = np.where(one_sided(trusted[ri]), OUTER_FACTOR * k_limit, k_limit)
        agree[ri] = np.isfinite(r) & (r <= limit)
    return agree


def _near_mirror(samples: RawSamples, idx: np.ndarray) -> np.ndarray:
    """The half vector within ``MIRROR_DEG`` of the normal (the specular core, stretched at grazing)."""
    wi = spherical_to_direction(samples.theta_i[idx], samples.phi_i[idx])
    wo = spherical_to_direction(samples.theta_o[idx], samples.phi_o[idx])
    h = half_vector(wi, wo)
    return np.degrees(np.arccos(np.clip(h[:, 2], -1.0, 1.0))) < MIRROR_DEG


def _plane_gap_deg(group: Incident) -> float:
    """The median azimuth gap between the group's runs (degrees, periodic)."""
    phi = np.sort([r.phi_o for r in group.runs])
    if len(phi) < 2:
        return 360.0
    return float(np.degrees(np.median(np.diff(np.concatenate([phi, [phi[0] + 2.0 * np.pi]])))))


def _half_vectors(samples: RawSamples, idx: np.ndarray) -> np.ndarray:
    wi = spherical_to_direction(samples.theta_i[idx], samples.phi_i[idx])
    return half_vector(wi, spherical_to_direction(samples.theta_o[idx], samples.phi_o[idx]))


def _lobe_suspects(samples: RawSamples, idx: np.ndarray, usable: np.ndarray, near: np.ndarray,
                   k: float) -> np.ndarray | None:
    """Rounds of the local fit over the usable ``near`` samples (the specular lobe) in the
    half vector's disk coordinates, of ``log(f cos theta_o)``: the suspect mask over ``idx``
    (None when the lobe holds too few samples for a fit: then the run judges it)."""
    sel = np.flatnonzero(near & usable)
    out = np.zeros(len(idx), bool)
    if len(sel) <= NEIGHBOURS:
        return None
    xy = _half_vectors(samples, idx[sel])[:, :2]
    cos_o = np.maximum(np.cos(samples.theta_o[idx[sel]]), 1e-3)
    y = np.log(np.maximum(samples.values[idx[sel]], TINY)) + np.log(cos_o)[:, None]
    limit = LOBE_FACTOR * _limits(samples, idx, k, outer_factor=1.0)[sel]
    trusted = np.ones(len(sel), bool)
    for _ in range(MAX_ROUNDS):
        resid = _bounded_residuals(xy, y, trusted)
        again = np.max(np.abs(resid), axis=1) <= limit
        if np.array_equal(again, trusted):
            break
        trusted = again
    out[sel] = ~trusted
    return out


def sparse_outliers(samples: RawSamples, group: Incident, base: np.ndarray, k: float) -> np.ndarray:
    """Indices of the outliers of one sparse incident direction (see the module docstring).

    ``base`` marks samples never to trust (saturated, non-finite, excluded).
    """
    idx = group.index
    usable = ~base[idx] & np.all(np.isfinite(samples.values[idx]), axis=1)
    if usable.sum() < 2 * NEIGHBOURS:
        return np.zeros(0, int)
    suspect, worst = _hemisphere_suspects(samples, idx, usable, k)
    trusted = np.zeros(len(samples), bool)
    trusted[idx[usable & ~suspect]] = True
    pole = samples.theta_o[idx] < np.radians(POLE_DEG)
    replicated = pole & (np.count_nonzero(pole & usable) > POLE_REPLICAS)
    near = np.degrees(np.arccos(np.clip(_half_vectors(samples, idx)[:, 2], -1.0, 1.0))) < LOBE_DEG
    lobe = _lobe_suspects(samples, idx, usable, near, k) if _plane_gap_deg(group) <= LOBE_PLANE_GAP_DEG else None
    runs = replicated | ~_run_agrees(samples, group, trusted, SPARSE_LOG_RATIO)[idx]
    keep = suspect & (runs if lobe is None else np.where(near, lobe, runs))
    keep &= ~((worst > 0) & _near_mirror(samples, idx))
    return idx[keep]
