"""Isotropy: mirror symmetry of the outgoing azimuth about the plane of incidence.

For an isotropic material, ``f(theta_i, phi_i, theta_o, phi_o)`` depends on
``phi_o - phi_i`` only through its cosine, so ``f`` is unchanged when ``phi_o`` is
mirrored about the plane of incidence: ``phi_o' = 2 phi_i - phi_o``. Real scans of
isotropic samples use this and measure one half of the outgoing hemisphere only; the
other half is the mirror image. :func:`mirror_isotropic` adds the mirror image of
every sample whose mirrored azimuth the scan did not measure, so every method (and
the table's coverage confidence) sees the whole hemisphere.
:func:`half_hemisphere` tells whether a scan measured one half only, which is how
``resample --isotropic auto`` detects such scans. Angles in radians.
"""

from __future__ import annotations

import numpy as np

from ..raw import RawSamples
from ..raw.structure import PLANE_TOLERANCE_DEG, incident_directions

POLE_DEG = 1.0          # samples this close to the pole have no azimuth to mirror
HALF_MARGIN_DEG = 2.0   # azimuths this far past the incidence plane still count as one half


def relative_azimuth(phi_o: np.ndarray, phi_i: float) -> np.ndarray:
    """``phi_o - phi_i`` in [0, 2 pi)."""
    return np.mod(np.asarray(phi_o) - phi_i, 2.0 * np.pi)


def half_hemisphere(samples: RawSamples) -> bool:
    """True when, at every incident direction off the pole, the samples away from the
    outgoing pole lie on one side of the plane of incidence (``phi_o - phi_i`` within
    [0, 180] or [180, 360] deg, give or take :data:`HALF_MARGIN_DEG`)."""
    margin = np.radians(HALF_MARGIN_DEG)
    groups = [g for g in incident_directions(samples) if g.theta_i > np.radians(POLE_DEG)]
    if not groups:
        return False
    for g in groups:
        off = g.index[samples.theta_o[g.index] > np.radians(POLE_DEG)]
        rel = relative_azimuth(samples.phi_o[off], g.phi_i)
        upper = np.all((rel <= np.pi + margin) | (rel >= 2 * np.pi - margin))
        lower = np.all((rel >= np.pi - margin) | (rel <= margin))
        if not (upper or lower):
            return False
    return True


def mirror_isotropic(samples: RawSamples) -> tuple[RawSamples, int]:
    """``samples`` plus the mirror images (about each incident direction's plane of
    incidence) of the samples whose mirrored azimuth lies farther than the run tolerance
    from every measured azimuth at that incident direction; returns them and how many
    were added. Mirror images get new ids above the measured ones, the same values,
    sigma and flags, and provenance ``mirrored_samples``."""
    tol = np.radians(PLANE_TOLERANCE_DEG)
    add: list[np.ndarray] = []
    mirrored_phi: list[np.ndarray] = []
    for g in incident_directions(samples):
        off = g.index[samples.theta_o[g.index] > np.radians(POLE_DEG)]
        if g.theta_i <= np.radians(POLE_DEG) or len(off) == 0:
            continue
        phi = np.mod(2.0 * g.phi_i - samples.phi_o[off], 2.0 * np.pi)
        measured = np.sort(samples.phi_o[off])
        keep = _circular_distance_to_set(phi, measured) > tol
        add.append(off[keep])
        mirrored_phi.append(phi[keep])
    if not add or sum(len(a) for a in add) == 0:
        return samples, 0
    idx, phi = np.concatenate(add), np.concatenate(mirrored_phi)
    ids = np.concatenate([samples.ids, samples.ids.max() + 1 + np.arange(len(idx))])
    cat = lambda a: np.concatenate([a, a[idx]])
    provenance = {**samples.provenance, "mirrored_samples": int(len(idx))}
    out = RawSamples(cat(samples.theta_i), cat(samples.phi_i), cat(samples.theta_o),
                     np.concatenate([samples.phi_o, phi]), cat(samples.values), samples.channels,
                     samples.color_space, None if samples.sigma is None else cat(samples.sigma), ids,
                     cat(samples.flags), provenance)
    return out, int(len(idx))


def _circular_distance_to_set(phi: np.ndarray, sorted_set: np.ndarray) -> np.ndarray:
    """The azimuthal distance from each ``phi`` to the nearest element of ``sorted_set``."""
    ext = np.concatenate([sorted_set - 2 * np.pi, sorted_set, sorted_set + 2 * np.pi])
    k = np.clip(np.searchsorted(ext, phi), 1, len(ext) - 1)
    return np.minimum(np.abs(phi - ext[k - 1]), np.abs(ext[k] - phi))
