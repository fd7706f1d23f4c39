"""Energy conservation of a table: the directional albedo, checked where tables are written.

For light from ``wi``, the fraction reflected is the directional albedo
``rho(wi) = integral of f(wi, wo) cos(theta_o) dwo`` over the outgoing hemisphere
(f in 1/sr without the cosine; the cosine is the quadrature's). A physical material
has ``rho <= 1`` in every channel; resampling, coarse grids and interpolation near
grazing angles can exceed it. :func:`check_energy` integrates ``rho`` at the table's
own incident nodes (its theta_i and phi_i nodes for incident/outgoing tables; a spread
of incident directions for half/difference ones) and reports the worst value and where;
:func:`clamp_energy` scales each offending incident row of an incident/outgoing table
down to ``rho = 1`` and records it in the provenance. ``resample``, ``table convert``,
``publish`` and ``validate`` warn above :data:`TOLERANCE`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frames import spherical_to_direction
from ..hemisphere import hemisphere_quadrature

#: Albedo above 1 + TOLERANCE is an energy gain worth a warning (quadrature error is ~1e-3).
TOLERANCE = 0.02
N_MU, N_PHI = 32, 64            # outgoing quadrature per incident direction
INCIDENT_ROWS = ("incidentOutgoing", "incidentOutgoingIsotropic")


@dataclass(frozen=True)
class EnergyCheck:
    """The directional albedo at the checked incident directions."""

    theta_i: np.ndarray          # (M,) radians
    phi_i: np.ndarray            # (M,) radians
    albedo: np.ndarray           # (M, C)
    channels: tuple[str, ...]

    @property
    def worst(self) -> float:
        return float(self.albedo.max())

    @property
    def gains(self) -> bool:
        return self.worst > 1.0 + TOLERANCE

    def where(self) -> str:
        """The incident direction and channel of the worst albedo, in degrees."""
        k, c = np.unravel_index(int(np.argmax(self.albedo)), self.albedo.shape)
        return (f"theta_i={np.degrees(self.theta_i[k]):.1f} phi_i={np.degrees(self.phi_i[k]):.1f} deg, "
                f"channel {self.channels[c]}")

    def warning(self, what: str) -> str:
        """One line for the user."""
        return (f"warning: {what}: directional albedo reaches {self.worst:.3f} (energy gain above "
                f"1 + {TOLERANCE:g}) at {self.where()}; `--energy clamp` scales those incident rows to 1")

    def to_json(self) -> dict:
        return {"albedo_max": round(self.worst, 5), "at": self.where(), "gains": self.gains}


def _incident_nodes(table) -> tuple[np.ndarray, np.ndarray]:
    if table.parameterization == "incidentOutgoing":
        t, p = np.meshgrid(table.axes[0].values, table.axes[1].values, indexing="ij")
        return t.ravel(), p.ravel()
    if table.parameterization == "incidentOutgoingIsotropic":
        theta = table.axes[0].values
        return theta, np.zeros_like(theta)
    t, p = np.meshgrid(np.radians(np.arange(0.0, 86.0, 5.0)), np.radians(np.arange(0.0, 360.0, 45.0)), indexing="ij")
    return t.ravel(), p.ravel()


def check_energy(table) -> EnergyCheck:
    """The directional albedo of ``table`` at its incident nodes (see the module docstring)."""
    theta_i, phi_i = _incident_nodes(table)
    dirs, weights = hemisphere_quadrature(N_MU, N_PHI)
    projected = weights * dirs[:, 2]
    wi_all = spherical_to_direction(theta_i, phi_i)
    rows = []
    for wi in wi_all:
        f = table.eval(np.broadcast_to(wi, dirs.shape), dirs).astype(np.float64)
        rows.append(projected @ f)
    return EnergyCheck(theta_i, phi_i, np.array(rows), tuple(table.channels))


def clamp_energy(table, check: EnergyCheck | None = None):
    """``table`` with every incident row whose albedo exceeds 1 scaled down to 1, per channel,
    and the provenance entry ``energy`` saying which; returns ``(table, rows_scaled)``.
    Only incident/outgoing tables have incident rows; other parameterizations raise."""
    from ..errors import TableError

    if table.parameterization not in INCIDENT_ROWS:
        raise TableError(f"--energy clamp: needs an incident/outgoing table ({', '.join(INCIDENT_ROWS)}), "
                         f"found {table.parameterization}")
    check = check or check_energy(table)
    scale = np.minimum(1.0, 1.0 / np.maximum(check.albedo, 1e-12))           # (M, C)
    lead = tuple(len(a) for a in table.axes[: len(table.axes) - 2])
    scale = scale.reshape(*lead, 1, 1, -1)
    rows = int(np.count_nonzero(np.any(scale < 1.0, axis=-1)))
    values = (table.values * scale).astype(np.float32)
    energy = {"clamped_rows": rows, "albedo_max_before": round(check.worst, 5), "limit": 1.0}
    return table.replace(values=values, provenance={**table.provenance, "energy": energy}), rows
