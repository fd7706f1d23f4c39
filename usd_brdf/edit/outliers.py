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
2. The threshold is ``max(k * noise, min_log_ratio)``: ``noise`` is the sample's own
   relative sigma when the device reported one (else the run's robust residual
   scale), so the test adapts to the measurement instead of a magic constant.
3. Worst first: the sample furthest beyond its threshold is flagged, the run is
   re-examined without it, and so on; then each flagged sample is re-checked with
   the others set aside. So one outlier cannot hide, or frame, the sample next to it.
4. A candidate is kept only if the neighbouring runs (the planes either side in
   azimuth, at the same theta_o) do not show the same value: a genuine feature
   that crosses planes is not an outlier.

Values are f in 1/sr; theta in radians. Non-finite values are flagged as such by
RawSamples and never used as neighbours.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..raw import Flag, RawSamples
from ..raw.structure import Incident, Run, incident_directions

TINY = 1e-12  # 1/sr: the floor under log values (drop-outs to 0 stay finite in log space)


@dataclass(frozen=True)
class OutlierParams:
    """Detection parameters (recorded in the edit list)."""

    k: float = 8.0                 # threshold in units of the noise
    min_log_ratio: float = 0.45    # never flag a sample within a factor of e^0.45 = 1.57 of its prediction
    cross_run_log_ratio: float = 0.3  # a neighbouring run within this log ratio confirms the value

    def to_json(self) -> dict:
        return asdict(self)


def _fit_at(theta: np.ndarray, y: np.ndarray, nb: list[int], i: int, degree: int) -> np.ndarray:
    """Polynomial fit of ``y[nb]`` in theta, evaluated at ``theta[i]`` (per channel)."""
    t = theta[nb] - theta[i]
    coef, *_ = np.linalg.lstsq(np.vander(t, degree + 1), y[nb], rcond=None)
    return coef[-1]


def _residual(theta: np.ndarray, y: np.ndarray, usable: np.ndarray, i: int) -> np.ndarray | None:
    """The smallest leave-one-out residual of ``y[i]`` over several neighbour subsets, or None.

    Candidates: a quadratic through two usable neighbours on each side, a line
    through the nearest on each side, and straight-line extrapolations from two on
    the left and from two on the right. A genuine sample next to an outlier keeps at
    least one clean candidate; a true outlier disagrees with all of them.
    """
    left = [j for j in range(i - 1, -1, -1) if usable[j]][:3]
    right = [j for j in range(i + 1, len(theta)) if usable[j]][:3]
    candidates = []
    if len(left) >= 2 and len(right) >= 2:
        candidates.append(_fit_at(theta, y, left[1::-1] + right[:2], i, 2))
    if left and right:
        candidates.append(_fit_at(theta, y, [left[0], right[0]], i, 1))
    for side in (left, right):
        if len(side) >= 2:
            candidates.append(_fit_at(theta, y, side[:2], i, 1))
        if len(side) == 3:
            candidates.append(_fit_at(theta, y, side, i, 2))  # follows a lobe's curvature
    if not candidates:
        return None
    resid = y[i] - np.array(candidates)                 # (candidates, C)
    return resid[np.argmin(np.max(np.abs(resid), axis=1))]


def _one_sided(usable: np.ndarray) -> np.ndarray:
    """Samples with usable neighbours on one side only (run ends): predictions extrapolate."""
    before = np.cumsum(usable) - usable
    after = np.cumsum(usable[::-1])[::-1] - usable
    return (before == 0) | (after == 0)


def _run_residuals(samples: RawSamples, run: Run, exclude: np.ndarray) -> np.ndarray:
    """Per-sample, per-channel log residuals (NaN where no prediction was possible)."""
    idx = run.index
    theta = samples.theta_o[idx]
    y = np.log(np.maximum(samples.values[idx], TINY))
    usable = ~exclude[idx] & np.all(np.isfinite(samples.values[idx]), axis=1)
    out = np.full(y.shape, np.nan)
    for i in range(len(idx)):
        r = _residual(theta, y, usable, i)
        if r is not None:
            out[i] = r
    return out


def _noise(samples: RawSamples, idx: np.ndarray, resid: np.ndarray) -> np.ndarray:
    """Relative noise per sample: reported sigma/value, else the run's robust residual scale."""
    if samples.sigma is not None:
        v = np.maximum(np.abs(samples.values[idx]), TINY)
        return np.max(samples.sigma[idx] / v, axis=1)
    r = resid[np.isfinite(resid)]
    mad = 1.4826 * np.median(np.abs(r - np.median(r))) if len(r) else np.inf
    return np.full(len(idx), mad)


def _confirmed_by_neighbours(samples: RawSamples, group: Incident, run_pos: int, i_sample: int,
                             params: OutlierParams) -> bool:
    """True when a neighbouring run at the same theta_o holds a similar value (a real feature)."""
    runs = group.runs
    if len(runs) < 3:
        return False
    theta = samples.theta_o[i_sample]
    y = np.log(np.maximum(samples.values[i_sample], TINY))
    for d in (-1, 1):
        other = runs[(run_pos + d) % len(runs)]
        t = samples.theta_o[other.index]
        if len(t) < 2 or not t[0] <= theta <= t[-1]:
            continue
        v = np.array([np.interp(theta, t, np.log(np.maximum(samples.values[other.index, c], TINY)))
                      for c in range(samples.values.shape[1])])
        if np.all(np.abs(y - v) < params.cross_run_log_ratio):
            return True
    return False


def _ratio(samples: RawSamples, run: Run, usable_not: np.ndarray, params: OutlierParams) -> np.ndarray:
    """Per sample of ``run``: worst channel's |log residual| over its threshold (NaN: no prediction).

    At the ends of a run the prediction is an extrapolation, so the threshold doubles.
    """
    resid = _run_residuals(samples, run, usable_not)
    limit = np.maximum(params.k * _noise(samples, run.index, resid), params.min_log_ratio)
    usable = ~usable_not[run.index] & np.all(np.isfinite(samples.values[run.index]), axis=1)
    limit = np.where(_one_sided(usable), 2.0 * limit, limit)
    with np.errstate(invalid="ignore"):
        return np.max(np.abs(resid), axis=1) / limit


def _run_outliers(samples: RawSamples, run: Run, base: np.ndarray, params: OutlierParams) -> list[int]:
    """Outliers of one run, worst first, then re-checked one by one."""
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
        if not np.isfinite(ratio) or ratio > 1.0:
            kept.append(j)
    return kept


def detect_outliers(samples: RawSamples, params: OutlierParams = OutlierParams(),
                    exclude: np.ndarray | None = None) -> np.ndarray:
    """Boolean mask ``(N,)`` of automatic outliers; ``exclude`` marks samples not to trust as neighbours."""
    n = len(samples)
    base = np.zeros(n, bool) if exclude is None else np.asarray(exclude, bool).copy()
    base |= (samples.flags & (int(Flag.NON_FINITE) | int(Flag.SATURATED))) != 0
    flagged = np.zeros(n, bool)
    for group in incident_directions(samples):
        for pos, run in enumerate(group.runs):
            if len(run.index) < 3:
                continue
            for i in _run_outliers(samples, run, base, params):
                if not _confirmed_by_neighbours(samples, group, pos, i, params):
                    flagged[i] = True
    return flagged
