"""Automatic outlier detection along constant-azimuth runs, robust to steep lobes.

Each run (the samples of one incident direction on one plane of constant phi_o,
ordered by theta_o; see :mod:`usd_brdf.raw.structure`) is examined in log space,
where a multiplicative spike or drop-out is a large step but a specular lobe is a
smooth, roughly quadratic bump:

1. For every sample, the value is predicted from its neighbours *excluding itself*,
   several ways (a quadratic in theta_o through two neighbours on each side, a line
   through one on each side, line extrapolations from either side), and the
   residual is the log ratio of the sample to the prediction it agrees with best,
   per channel.
2. The threshold is ``max(k * noise, floor)``: ``noise`` is the sample's own
   relative sigma when the device reported one (else the run's robust residual
   scale), so the test adapts to the measurement instead of a magic constant; the
   floor is ``min_log_ratio``, scaled up in proportion on runs sampled more coarsely
   than ``validated_step_deg`` (a polynomial's error grows with the spacing).
3. Worst first: the sample furthest beyond its threshold is flagged, the run is
   re-examined without it, and so on; then each flagged sample is re-checked with
   the others set aside. So one outlier cannot hide, or frame, the sample next to it.
4. A candidate is kept only if the neighbouring runs (the planes either side in
   azimuth, at the same theta_o) do not show the same value: a genuine feature
   that crosses planes is not an outlier.

Incident directions whose runs are coarser than 5 deg in theta_o are judged on the
outgoing hemisphere instead, across planes (:mod:`usd_brdf.edit.sparse`).

Runs are the planes of :mod:`usd_brdf.raw.structure` (2 deg tolerance), split again
at ``PLANE_SPLIT_DEG`` (0.5 deg, five times a real instrument's 0.1 deg positioning
jitter) so that two close azimuths of an irregular scan are not read as one
zig-zagging run. Neighbours further than ``MAX_GAP_STEPS`` run steps (at least
``MIN_GAP_DEG``) away, across a hole, predict nothing: a sample alone beyond a hole
is never judged along its run.

Values are f in 1/sr; theta in radians. Non-finite values are flagged as such by
RawSamples and never used as neighbours.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from ..raw import Flag, RawSamples
from ..raw.structure import Incident, Run, _cluster_azimuth, incident_directions
from .run_fit import median_step, one_sided, residuals
from .sparse import is_sparse, sparse_outliers

TINY = 1e-12  # 1/sr: the floor under log values (drop-outs to 0 stay finite in log space)
PLANE_SPLIT_DEG = 0.5   # azimuths further apart than this are different planes
POLE_DEG = 2.0          # samples this close to the pole belong to every plane through it
MAX_GAP_STEPS = 4.0     # neighbours beyond this many median steps (a hole) predict nothing ...
MIN_GAP_DEG = 10.0      # ... but a gap below this is never a hole


@dataclass(frozen=True)
class OutlierParams:
    """Detection parameters (recorded in the edit list)."""

    k: float = 8.0                 # threshold in units of the noise
    min_log_ratio: float = 0.45    # never flag a sample within a factor of e^0.45 = 1.57 of its prediction
    cross_run_log_ratio: float = 0.3  # a neighbouring run within this log ratio confirms the value
    validated_step_deg: float = 2.5   # theta_o spacing the floor was validated at; coarser runs scale it up

    def to_json(self) -> dict:
        return asdict(self)


def _run_residuals(samples: RawSamples, run: Run, exclude: np.ndarray) -> np.ndarray:
    """Per-sample, per-channel log residuals along ``run`` (NaN where no prediction was possible)."""
    idx = run.index
    y = np.log(np.maximum(samples.values[idx], TINY))
    usable = ~exclude[idx] & np.all(np.isfinite(samples.values[idx]), axis=1)
    theta = samples.theta_o[idx]
    max_gap = max(MAX_GAP_STEPS * median_step(theta), np.radians(MIN_GAP_DEG))
    return residuals(theta, y, usable, max_gap)


def _noise(samples: RawSamples, idx: np.ndarray, resid: np.ndarray) -> np.ndarray:
    """Relative noise per sample: reported sigma/value, else the run's robust residual scale."""
    if samples.sigma is not None:
        v = np.maximum(np.abs(samples.values[idx]), TINY)
        return np.max(samples.sigma[idx] / v, axis=1)
    r = resid[np.isfinite(resid)]
    mad = 1.4826 * np.median(np.abs(r - np.median(r))) if len(r) else np.inf
    return np.full(len(idx), mad)


def _confirmed_by_neighbours(samples: RawSamples, group: Incident, run_pos: int, i_sample: int,
                             params: OutlierParams, candidates: np.ndarray) -> bool:
    """True when a neighbouring run at the same theta_o holds a similar value (a real feature).

    Only samples that are not candidates themselves may confirm: two outliers side by
    side in neighbouring planes must not vouch for each other.
    """
    runs = group.runs
    if len(runs) < 3:
        return False
    theta = samples.theta_o[i_sample]
    y = np.log(np.maximum(samples.values[i_sample], TINY))
    for d in (-1, 1):
        other = runs[(run_pos + d) % len(runs)]
        other_index = other.index[~candidates[other.index]]
        t = samples.theta_o[other_index]
        if len(t) < 2 or not t[0] <= theta <= t[-1]:
            continue
        v = np.array([np.interp(theta, t, np.log(np.maximum(samples.values[other_index, c], TINY)))
                      for c in range(samples.values.shape[1])])
        if np.all(np.abs(y - v) < params.cross_run_log_ratio):
            return True
    return False


def _ratio(samples: RawSamples, run: Run, usable_not: np.ndarray, params: OutlierParams) -> np.ndarray:
    """Per sample of ``run``: worst channel's |log residual| over its threshold (NaN: no prediction).

    At the ends of a run the prediction is an extrapolation, so the threshold doubles.
    """
    resid = _run_residuals(samples, run, usable_not)
    # A local polynomial's error grows with the sample spacing: on coarser runs the floor
    # grows in proportion, so a coarsely sampled highlight is never taken for a spike.
    step = np.degrees(median_step(samples.theta_o[run.index]))
    floor = params.min_log_ratio * max(1.0, step / params.validated_step_deg)
    limit = np.maximum(params.k * _noise(samples, run.index, resid), floor)
    usable = ~usable_not[run.index] & np.all(np.isfinite(samples.values[run.index]), axis=1)
    limit = np.where(one_sided(usable), 2.0 * limit, limit)
    with np.errstate(invalid="ignore"):
        return np.max(np.abs(resid), axis=1) / limit


def _run_outliers(samples: RawSamples, run: Run, base: np.ndarray, params: OutlierParams) -> list[int]:
    """Outliers of one run, worst first, then re-checked one by one.

    The re-check keeps a sample only when its run, with the other candidates set aside,
    still predicts it and disagrees: a run end whose neighbours were the outliers, and
    whose next genuine neighbours are beyond ``MIN_GAP_DEG``, is not judged (as a sample
    alone beyond a hole is not)."""
    out: list[int] = []
    taken = base.copy()
    for _ in range(len(run.index) // 3):  # at most a third of a run can be outliers
        ratio = _ratio(samples, run, taken, params)
        ratio[taken[run.index]] = np.nan
        if np.all(np.isnan(ratio)) or np.nanmax(ratio) <= 1.0:
            break
        j = int(run.index[np.nanargmax(ratio)])
        out.append(j)
        taken[j] = True
    kept = []
    for j in out:
        others = taken.copy()
        others[j] = False
        ratio = _ratio(samples, run, others, params)[np.flatnonzero(run.index == j)[0]]
        if np.isfinite(ratio) and ratio > 1.0:
            kept.append(j)
    return kept


def _split_planes(samples: RawSamples, group: Incident) -> Incident:
    """``group`` with each run split where its azimuths form separate planes ``PLANE_SPLIT_DEG`` apart.

    Samples within ``POLE_DEG`` of the pole join every part; a part needs 3 samples of
    its own, else the run stays whole.
    """
    runs = []
    for run in group.runs:
        pole = run.index[samples.theta_o[run.index] < np.radians(POLE_DEG)]
        rest = run.index[samples.theta_o[run.index] >= np.radians(POLE_DEG)]
        labels = _cluster_azimuth(samples.phi_o[rest], np.radians(PLANE_SPLIT_DEG)) if len(rest) else np.zeros(0, int)
        parts = [rest[labels == k] for k in np.unique(labels)]
        if len(parts) < 2 or min(len(p) for p in parts) < 3:
            runs.append(run)
            continue
        for part in parts:
            member = np.concatenate([pole, part])
            member = member[np.argsort(samples.theta_o[member], kind="stable")]
            runs.append(Run(float(np.mean(samples.phi_o[part])), member))
    return replace(group, runs=tuple(sorted(runs, key=lambda r: r.phi_o)))


def detect_outliers(samples: RawSamples, params: OutlierParams = OutlierParams(),
                    exclude: np.ndarray | None = None) -> np.ndarray:
    """Boolean mask ``(N,)`` of automatic outliers; ``exclude`` marks samples not to trust as neighbours."""
    n = len(samples)
    base = np.zeros(n, bool) if exclude is None else np.asarray(exclude, bool).copy()
    base |= (samples.flags & (int(Flag.NON_FINITE) | int(Flag.SATURATED))) != 0
    groups = [_split_planes(samples, g) for g in incident_directions(samples)]
    candidates, sparse = np.zeros(n, bool), np.zeros(n, bool)
    for group in groups:
        if is_sparse(samples, group):
            sparse[sparse_outliers(samples, group, base, params.k)] = True
            continue
        for run in group.runs:
            if len(run.index) >= 3:
                candidates[_run_outliers(samples, run, base, params)] = True
    flagged = candidates.copy()
    untrusted = candidates | sparse | base  # may not confirm anything
    for group in groups:
        for pos, run in enumerate(group.runs):
            for i in run.index[candidates[run.index]]:
                if _confirmed_by_neighbours(samples, group, pos, i, params, untrusted):
                    flagged[i] = False
    return flagged | sparse
