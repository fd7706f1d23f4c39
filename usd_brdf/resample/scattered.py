"""The baseline: scattered-data interpolation of each incident direction's samples.

What a user would otherwise reach for: scipy's ``RBFInterpolator`` (thin-plate
spline, local with the 64 nearest samples) on the azimuthal equidistant projection
of the outgoing directions, ``p = theta_o (cos phi_o, sin phi_o)`` (continuous
through the pole, distances along runs preserved). It interpolates the same
compressed radius ``log(1 + f / f_s)`` as the NURBS method's default, so that the
comparison is between the two ways of covering the hemisphere, not between value
transforms. No knowledge of runs, poles or noise is used.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import RBFInterpolator

from .nurbs import Radius
from .scan import IncidentScan

NEIGHBOURS = 64
SMOOTHING = 1e-6          # keeps the system regular where runs meet at the pole (coincident samples)


def _project(wo: np.ndarray) -> np.ndarray:
    theta = np.arccos(np.clip(wo[:, 2], -1.0, 1.0))
    rho = np.hypot(wo[:, 0], wo[:, 1])
    scale = np.where(rho > 1e-12, theta / np.maximum(rho, 1e-12), 1.0)
    return wo[:, :2] * scale[:, None]


def resample_incident(scan: IncidentScan, wo: np.ndarray, radius: str = "log") -> tuple[np.ndarray, dict]:
    """f at outgoing directions ``wo`` (N, 3) for one measured incident direction: ``(N, C)``."""
    f = scan.values
    scales = [0.01 * float(np.median(col[col > 0])) if np.any(col > 0) else 1.0 for col in f.T]
    radii = [Radius(radius, s) for s in scales]
    r = np.stack([rad.forward(f[:, c]) for c, rad in enumerate(radii)], axis=1)
    rbf = RBFInterpolator(_project(scan.wo), r, neighbors=min(NEIGHBOURS, len(r)), kernel="thin_plate_spline",
                          smoothing=SMOOTHING)
    est = rbf(_project(np.asarray(wo, dtype=np.float64)))
    out = np.stack([rad.inverse(est[:, c]) for c, rad in enumerate(radii)], axis=1)
    return out, {}
