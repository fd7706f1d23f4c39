"""The structure of a raw scan: incident directions, and the constant-azimuth runs
the detector swept for each.

A gonioreflectometer measures, for each incident direction, runs of samples along
planes of constant outgoing azimuth phi_o with theta_o increasing. Positions carry
jitter, so directions are grouped with a tolerance (degrees): incident directions by
their angular distance, planes by azimuth with wrap-around at 360 deg. Samples near
the pole (theta_o below the tolerance) have no meaningful azimuth and belong to the
plane whose azimuth they report. Angles in and out are radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .samples import RawSamples

INCIDENT_TOLERANCE_DEG = 1.0
PLANE_TOLERANCE_DEG = 2.0


@dataclass(frozen=True)
class Run:
    """Samples of one plane of constant phi_o, ordered by theta_o."""

    phi_o: float          # the plane's mean azimuth, radians in [0, 2 pi)
    index: np.ndarray     # sample positions in the RawSamples arrays, sorted by theta_o


@dataclass(frozen=True)
class Incident:
    """The samples measured with one incident direction."""

    theta_i: float
    phi_i: float
    index: np.ndarray
    runs: tuple[Run, ...]


def _cluster_1d(x: np.ndarray, tol: float) -> np.ndarray:
    """Labels for sorted-gap clustering of ``x``: a new cluster wherever the gap exceeds ``tol``."""
    order = np.argsort(x)
    labels = np.empty(len(x), dtype=np.int64)
    labels[order] = np.concatenate([[0], np.cumsum(np.diff(x[order]) > tol)])
    return labels


def _cluster_azimuth(phi: np.ndarray, tol: float) -> np.ndarray:
    """Azimuth clusters with wrap-around: the cluster straddling 0/360 deg is merged."""
    labels = _cluster_1d(phi, tol)
    if len(phi) > 1:
        lo, hi = labels[np.argmin(phi)], labels[np.argmax(phi)]
        if lo != hi and (phi.min() + 2 * np.pi - phi.max()) <= tol:
            labels[labels == hi] = lo
    return labels


def _circular_mean(phi: np.ndarray) -> float:
    return float(np.mod(np.arctan2(np.sin(phi).mean(), np.cos(phi).mean()), 2 * np.pi))


def incident_directions(samples: RawSamples, tol_deg: float = INCIDENT_TOLERANCE_DEG) -> list[Incident]:
    """Group samples by incident direction, then into constant-azimuth runs."""
    if len(samples) == 0:
        return []
    # Cluster on theta_i first, then on azimuth within each band (phi_i is meaningless near the pole).
    tol = np.radians(tol_deg)
    bands = _cluster_1d(samples.theta_i, tol)
    groups = []
    for band in np.unique(bands):
        idx = np.flatnonzero(bands == band)
        theta = float(samples.theta_i[idx].mean())
        if theta < tol:
            sub = [idx]
        else:
            lab = _cluster_azimuth(samples.phi_i[idx], tol / max(np.sin(theta), 1e-3))
            sub = [idx[lab == k] for k in np.unique(lab)]
        for s in sub:
            groups.append(Incident(float(samples.theta_i[s].mean()), _circular_mean(samples.phi_i[s]) if theta >= tol
                                   else 0.0, s, tuple(_runs(samples, s))))
    # Azimuths a hair below 2 pi (jitter around 0) sort with 0, not after 350 deg.
    # By theta_i to 0.1 deg (jitter apart), then azimuth; a hair below 2 pi sorts with 0.
    return sorted(groups, key=lambda g: (round(float(np.degrees(g.theta_i)), 1), (g.phi_i + 1e-3) % (2 * np.pi)))


def _runs(samples: RawSamples, idx: np.ndarray) -> list[Run]:
    labels = _cluster_azimuth(samples.phi_o[idx], np.radians(PLANE_TOLERANCE_DEG))
    runs = []
    for k in np.unique(labels):
        member = idx[labels == k]
        member = member[np.argsort(samples.theta_o[member], kind="stable")]
        runs.append(Run(_circular_mean(samples.phi_o[member]), member))
    return sorted(runs, key=lambda r: r.phi_o)
