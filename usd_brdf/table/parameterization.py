"""The four table parameterizations of DESIGN.md: axes, domains, and direction maps.

A parameterization maps a local-frame direction pair ``(wi, wo)`` (normal +Z,
tangent +X; see :mod:`usd_brdf.frames`) to coordinates on its named axes, folded
into the canonical domain, and back. Angles are radians.

=========================== ============================== ================================
name                        axes                           folding
=========================== ============================== ================================
incidentOutgoing            theta_i, phi_i, theta_o, phi_o phi axes periodic (2 pi)
incidentOutgoingIsotropic   theta_i, theta_o, delta_phi    delta_phi mirrored into [0, pi]
halfDifference              theta_h, phi_h, theta_d, phi_d phi axes periodic (2 pi)
halfDifferenceIsotropic     theta_h, theta_d, phi_d        phi_d periodic (pi), as MERL
=========================== ============================== ================================

theta axes clamp to their first and last node. ``halfDifferenceIsotropic`` folds
``phi_d`` with period pi, which is reciprocity for isotropic materials (swapping
``wi`` and ``wo`` adds pi to ``phi_d``), exactly as the MERL format does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import frames
from ..errors import TableError

HALF_PI = 0.5 * np.pi
TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class AxisDomain:
    """The domain of one axis: ``[lo, hi]``; ``period`` is set for periodic axes (then hi = lo + period)."""

    name: str
    lo: float
    hi: float
    period: float | None = None


@dataclass(frozen=True)
class Parameterization:
    """A named set of axes with maps between direction pairs and folded coordinates."""

    name: str
    domains: tuple[AxisDomain, ...]

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.domains)

    @property
    def ndim(self) -> int:
        return len(self.domains)

    def coords(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Folded coordinates ``(N, ndim)`` of direction pairs ``(N, 3)``."""
        return _COORDS[self.name](np.atleast_2d(wi), np.atleast_2d(wo))

    def directions(self, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Direction pairs ``(wi, wo)`` for coordinates ``(N, ndim)``; may fall below the horizon."""
        coords = np.atleast_2d(np.asarray(coords, dtype=np.float64))
        return _DIRECTIONS[self.name](coords)


_THETA = (0.0, HALF_PI)
PARAMETERIZATIONS: dict[str, Parameterization] = {
    p.name: p
    for p in (
        Parameterization(
            "incidentOutgoing",
            (
                AxisDomain("theta_i", *_THETA),
                AxisDomain("phi_i", 0.0, TWO_PI, TWO_PI),
                AxisDomain("theta_o", *_THETA),
                AxisDomain("phi_o", 0.0, TWO_PI, TWO_PI),
            ),
        ),
        Parameterization(
            "incidentOutgoingIsotropic",
            (
                AxisDomain("theta_i", *_THETA),
                AxisDomain("theta_o", *_THETA),
                AxisDomain("delta_phi", 0.0, np.pi),
            ),
        ),
        Parameterization(
            "halfDifference",
            (
                AxisDomain("theta_h", *_THETA),
                AxisDomain("phi_h", 0.0, TWO_PI, TWO_PI),
                AxisDomain("theta_d", *_THETA),
                AxisDomain("phi_d", 0.0, TWO_PI, TWO_PI),
            ),
        ),
        Parameterization(
            "halfDifferenceIsotropic",
            (
                AxisDomain("theta_h", *_THETA),
                AxisDomain("theta_d", *_THETA),
                AxisDomain("phi_d", 0.0, np.pi, np.pi),
            ),
        ),
    )
}


def get_parameterization(name: str) -> Parameterization:
    """The parameterization called ``name``; an unknown name lists the known ones."""
    try:
        return PARAMETERIZATIONS[name]
    except KeyError:
        known = ", ".join(PARAMETERIZATIONS)
        raise TableError(f"unknown parameterization {name!r}; known: {known}") from None


# --- coordinate maps (numpy reference implementations; lookup.py fuses them) -------


def _coords_io(wi, wo):
    ti, pi_ = frames.direction_to_spherical(wi)
    to, po = frames.direction_to_spherical(wo)
    return np.stack([ti, pi_, to, po], axis=-1)


def _coords_io_iso(wi, wo):
    ti, pi_ = frames.direction_to_spherical(wi)
    to, po = frames.direction_to_spherical(wo)
    return np.stack([ti, to, frames.fold_delta_phi(po - pi_)], axis=-1)


def _coords_hd(wi, wo):
    return np.stack(frames.to_half_diff(wi, wo), axis=-1)


def _coords_hd_iso(wi, wo):
    th, _, td, pd = frames.to_half_diff(wi, wo)
    return np.stack([th, td, frames.wrap_angle(pd, np.pi)], axis=-1)


def _dirs_io(c):
    return frames.spherical_to_direction(c[:, 0], c[:, 1]), frames.spherical_to_direction(c[:, 2], c[:, 3])


def _dirs_io_iso(c):
    zero = np.zeros(len(c))
    return frames.spherical_to_direction(c[:, 0], zero), frames.spherical_to_direction(c[:, 1], c[:, 2])


def _dirs_hd(c):
    return frames.from_half_diff(c[:, 0], c[:, 1], c[:, 2], c[:, 3])


def _dirs_hd_iso(c):
    return frames.from_half_diff(c[:, 0], np.zeros(len(c)), c[:, 1], c[:, 2])


_COORDS = {
    "incidentOutgoing": _coords_io,
    "incidentOutgoingIsotropic": _coords_io_iso,
    "halfDifference": _coords_hd,
    "halfDifferenceIsotropic": _coords_hd_iso,
}
_DIRECTIONS = {
    "incidentOutgoing": _dirs_io,
    "incidentOutgoingIsotropic": _dirs_io_iso,
    "halfDifference": _dirs_hd,
    "halfDifferenceIsotropic": _dirs_hd_iso,
}
