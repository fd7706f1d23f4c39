"""Accuracy of a resampled table against a ground-truth BRDF.

``held_out_error``: relative error ``|f_table - f_true| / f_true`` (every channel) at
seeded random outgoing directions (uniform in solid angle, theta_o <= 80 deg) for
every measured incident direction: directions the scan never sampled, so the
figure is the resampling's error, not the fit's. ``leave_one_out``: each measured
incident direction in turn is dropped, interpolated from the others
(:class:`IncidentInterpolator`), and compared with the truth there: the error of
interpolating across incident directions. ``random_incident_error``: random
incident *and* outgoing directions, what a renderer's lookups see.
"""

from __future__ import annotations

import numpy as np

from ..frames import spherical_to_direction
from .incident import IncidentInterpolator, MeasuredIncident

THETA_O_MAX_DEG = 80.0


def random_outgoing(rng: np.random.Generator, n: int, theta_max_deg: float = THETA_O_MAX_DEG) -> np.ndarray:
    """``n`` directions uniform in solid angle with theta_o <= ``theta_max_deg``."""
    mu = 1.0 - rng.random(n) * (1.0 - np.cos(np.radians(theta_max_deg)))
    return spherical_to_direction(np.arccos(mu), rng.uniform(0.0, 2.0 * np.pi, n))


def relative_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    truth = np.asarray(truth, dtype=np.float64)
    return np.abs(np.asarray(estimate, dtype=np.float64) - truth) / np.maximum(truth, 1e-12)


def summary(err: np.ndarray) -> dict:
    err = np.asarray(err).ravel()
    return {"median": float(np.median(err)), "p95": float(np.percentile(err, 95)), "n": int(err.size)}


def held_out_error(table, model, incidents, n: int = 2000, seed: int = 0) -> np.ndarray:
    """Relative errors of ``table`` at random outgoing directions for each (theta_i, phi_i) in ``incidents``."""
    rng = np.random.default_rng(seed)
    errs = []
    for theta_i, phi_i in incidents:
        wo = random_outgoing(rng, n)
        wi = np.broadcast_to(spherical_to_direction(theta_i, phi_i), wo.shape)
        errs.append(relative_error(table.eval(wi, wo), model.eval(wi, wo)).ravel())
    return np.concatenate(errs)


def last_station_error(table, model, samples, tol_deg: float = 1.0) -> np.ndarray:
    """Relative errors of ``table`` at the valid samples within ``tol_deg`` of their
    incident direction's highest theta_o (the scan's last station), against ``model``."""
    from ..raw import Flag
    from ..raw.structure import incident_directions

    picks = []
    for group in incident_directions(samples):
        idx = group.index[(samples.flags[group.index] & Flag.excluded()) == 0]
        if len(idx):
            top = samples.theta_o[idx].max()
            picks.append(idx[samples.theta_o[idx] >= top - np.radians(tol_deg)])
    idx = np.concatenate(picks)
    wi = spherical_to_direction(samples.theta_i[idx], samples.phi_i[idx])
    wo = spherical_to_direction(samples.theta_o[idx], samples.phi_o[idx])
    return relative_error(table.eval(wi, wo), model.eval(wi, wo)).ravel()


def leave_one_out(measured: list[MeasuredIncident], model, n: int = 2000, seed: int = 0,
                  keep=lambda m: True, correspondence: str = "half-vector") -> np.ndarray:
    """Relative errors at each measured incident direction interpolated from all the others."""
    rng = np.random.default_rng(seed)
    errs = []
    for k, m in enumerate(measured):
        if not keep(m):
            continue
        interp = IncidentInterpolator(measured[:k] + measured[k + 1:], correspondence)
        wo = random_outgoing(rng, n)
        f, _ = interp.eval(m.theta_i, m.phi_i, wo)
        wi = np.broadcast_to(spherical_to_direction(m.theta_i, m.phi_i), wo.shape)
        errs.append(relative_error(f, model.eval(wi, wo)).ravel())
    return np.concatenate(errs) if errs else np.zeros(0)


def random_incident_error(interp: IncidentInterpolator, model, n_wi: int = 40, n_wo: int = 1500,
                          seed: int = 0) -> np.ndarray:
    """Relative errors at seeded random incident directions inside the measured theta_i range.

    Directions the scan never lit: the error of a render's lookups, interpolation
    across incidence and outgoing resampling together.
    """
    rng = np.random.default_rng(seed)
    top = float(interp.ring_theta.max())
    errs = []
    for _ in range(n_wi):
        theta = float(np.arccos(1.0 - rng.random() * (1.0 - np.cos(top))))
        phi = float(rng.uniform(0.0, 2.0 * np.pi))
        wo = random_outgoing(rng, n_wo)
        f, _ = interp.eval(theta, phi, wo)
        wi = np.broadcast_to(spherical_to_direction(theta, phi), wo.shape)
        errs.append(relative_error(f, model.eval(wi, wo)).ravel())
    return np.concatenate(errs)


class DirectAtIncidents:
    """A resampling method read directly at outgoing directions, no table in between:
    ``eval(wi, wo)`` for ``wi`` one of the scans' measured incident directions (the
    nearest is used), through :func:`usd_brdf.resample.pipeline.read_incident`, the same
    reading a table's measured incident directions are made from. So
    :func:`held_out_error` can score a method without the cost (and the lookup error)
    of a table on a fine grid; the scattered baseline evaluates 1,500 directions per
    incident direction instead of the grid's 16,200."""

    def __init__(self, scans, method: str, radius: str = "log"):
        self.scans, self.method, self.radius = list(scans), method, radius
        self._wi = np.stack([s.wi for s in self.scans])

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        from .pipeline import read_incident

        wi, wo = np.atleast_2d(wi), np.atleast_2d(wo)
        k = np.argmax(self._wi @ wi.T, axis=0)
        out = np.empty((len(wo), self.scans[0].values.shape[1]))
        for j in np.unique(k):
            rows = np.flatnonzero(k == j)
            out[rows], _ = read_incident(self.scans[j], wo[rows], self.method, self.radius)
        return out
