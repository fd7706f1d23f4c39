"""A raw scan prepared for resampling: per measured incident direction, the valid
samples, their uncertainties, their constant-azimuth runs, the scan's regular
spacing, and the coverage confidence of any outgoing direction.

Frames and units as :mod:`usd_brdf.raw`: local frame (normal +Z, tangent +X), angles
in radians, f in 1/sr without the cosine. Samples flagged by ``clean`` (outliers,
manual exclusions, saturated and non-finite readings; :meth:`Flag.excluded`) are left
out here, so no method ever sees them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ResampleError
from ..frames import spherical_to_direction
from ..raw import Flag, RawSamples
from ..raw.structure import incident_directions

MIN_RUN_SAMPLES = 4        # a cubic curve needs k + 1 points
SIGMA_FLOOR = 1e-3         # relative: no sample is trusted beyond 0.1 %


@dataclass(frozen=True)
class ScanRun:
    """One constant-azimuth run of valid samples, ordered by theta_o."""

    phi_o: float
    index: np.ndarray          # positions in the IncidentScan arrays
    #: theta_o of every sample the run recorded, valid or excluded (sorted): a gap left by
    #: excluded samples is told from a hole where nothing was recorded (nurbs.run_coverage)
    theta_recorded: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class IncidentScan:
    """The valid samples of one measured incident direction."""

    theta_i: float
    phi_i: float
    wo: np.ndarray             # (n, 3) outgoing directions, local frame
    theta_o: np.ndarray        # (n,)
    phi_o: np.ndarray          # (n,)
    values: np.ndarray         # (n, C) f in 1/sr
    sigma: np.ndarray          # (n, C) one standard deviation, 1/sr
    runs: tuple[ScanRun, ...]
    theta_step: float          # median theta_o spacing along runs
    plane_gap: float           # median azimuth gap between adjacent runs
    n_excluded: int

    @property
    def wi(self) -> np.ndarray:
        return spherical_to_direction(self.theta_i, self.phi_i)

    def spacing(self, theta_o: np.ndarray) -> np.ndarray:
        """Half-diagonal of the scan's regular sampling cell at ``theta_o`` (radians).

        The largest distance from any direction to its nearest sample when the scan
        has no holes: runs ``plane_gap`` apart in azimuth, samples ``theta_step`` apart.
        """
        return 0.5 * np.hypot(self.theta_step, self.plane_gap * np.sin(theta_o))

    def confidence(self, wo: np.ndarray) -> np.ndarray:
        """Coverage confidence in [0, 1] of outgoing directions ``wo`` (N, 3).

        ``min(1, spacing(theta_o) / d)`` with ``d`` the angle to the nearest valid
        sample: 1 wherever the scan sampled at its regular density, falling off as
        1/d inside holes (the retro-reflection blind spot, missing runs, excluded
        samples). Beyond the highest theta_o the scan reached (grazing angles, which
        the fit extrapolates) it is also at most ``(theta_step / 2) / (theta_o - top)``.
        """
        tree = cKDTree(self.wo)
        chord, _ = tree.query(np.asarray(wo, dtype=np.float64), k=1)
        d = 2.0 * np.arcsin(np.clip(chord / 2.0, 0.0, 1.0))
        theta = np.arccos(np.clip(np.asarray(wo)[:, 2], -1.0, 1.0))
        conf = np.minimum(1.0, self.spacing(theta) / np.maximum(d, 1e-12))
        beyond = theta - self.theta_o.max()
        conf = np.minimum(conf, 0.5 * self.theta_step / np.maximum(beyond, 1e-12))
        return conf.astype(np.float32)


def prepare_scan(samples: RawSamples, where: str = "raw samples") -> list[IncidentScan]:
    """The valid samples of ``samples`` grouped per incident direction and run."""
    if len(samples) == 0:
        raise ResampleError(f"{where}: no samples")
    excluded = (samples.flags & Flag.excluded()) != 0 if samples.flags is not None else np.zeros(len(samples), bool)
    valid_values = np.all(np.isfinite(samples.values), axis=1) & np.all(samples.values >= 0, axis=1)
    usable = ~excluded & valid_values
    groups = incident_directions(samples)
    sigma = _sigma(samples, usable, groups, where)
    scans = []
    for group in groups:
        keep = usable[group.index]
        idx = group.index[keep]
        if len(idx) < MIN_RUN_SAMPLES:
            continue
        local = {int(g): k for k, g in enumerate(idx)}
        runs = []
        for run in group.runs:
            members = np.array([local[int(g)] for g in run.index if int(g) in local], dtype=np.int64)
            if len(members) >= MIN_RUN_SAMPLES:
                runs.append(ScanRun(run.phi_o, members, np.sort(samples.theta_o[run.index])))
        theta_o, phi_o = samples.theta_o[idx], samples.phi_o[idx]
        scans.append(IncidentScan(
            theta_i=group.theta_i, phi_i=group.phi_i,
            wo=spherical_to_direction(theta_o, phi_o), theta_o=theta_o, phi_o=phi_o,
            values=samples.values[idx], sigma=sigma[idx], runs=tuple(runs),
            theta_step=_theta_step(theta_o, runs), plane_gap=_plane_gap(runs),
            n_excluded=int(len(group.index) - len(idx))))
    if not scans:
        raise ResampleError(f"{where}: no incident direction has {MIN_RUN_SAMPLES} or more valid samples")
    return scans


def _sigma(samples: RawSamples, usable: np.ndarray, groups, where: str) -> np.ndarray:
    """Per-sample uncertainty: the device's where it is finite and >= 0, else estimated from the scatter."""
    f = np.abs(samples.values)
    sigma = None if samples.sigma is None else np.asarray(samples.sigma, dtype=np.float64)
    unusable = None if sigma is None else ~(np.isfinite(sigma) & (sigma >= 0))
    if sigma is None or np.any(unusable[usable]):
        estimate = estimate_relative_noise(samples, usable, where, groups) * f
        sigma = estimate if sigma is None else np.where(unusable, estimate, sigma)
    return np.maximum(sigma, SIGMA_FLOOR * f + 1e-12)


def estimate_relative_noise(samples: RawSamples, usable: np.ndarray, where: str = "raw samples",
                            groups=None) -> float:
    """Relative noise of the readings, from second differences of log f along runs.

    For independent noise of relative size s, ``log f_k - (log f_(k-1) + log f_(k+1)) / 2``
    has standard deviation ``s * sqrt(1.5)``; the median absolute deviation of it over
    all runs (robust to the lobes' curvature and to stray outliers) estimates ``s``.
    """
    dev = []
    for group in groups if groups is not None else incident_directions(samples):
        for run in group.runs:
            idx = run.index[usable[run.index]]
            if len(idx) < 3:
                continue
            logf = np.log(np.maximum(samples.values[idx], 1e-12))
            dev.append(logf[1:-1] - 0.5 * (logf[:-2] + logf[2:]))
    if not dev:
        raise ResampleError(f"{where}: sigma is missing and no run has 3 valid samples to estimate the noise from")
    d = np.concatenate(dev)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(1.5))


def _theta_step(theta_o: np.ndarray, runs: list[ScanRun]) -> float:
    steps = [np.diff(theta_o[r.index]) for r in runs if len(r.index) > 1]
    steps = np.concatenate(steps) if steps else np.array([])
    steps = steps[steps > 1e-4]
    return float(np.median(steps)) if len(steps) else np.radians(5.0)


def _plane_gap(runs: list[ScanRun]) -> float:
    if len(runs) < 2:
        return 2.0 * np.pi
    phi = np.sort([r.phi_o for r in runs])
    gaps = np.diff(np.concatenate([phi, [phi[0] + 2.0 * np.pi]]))
    return float(np.median(gaps))
