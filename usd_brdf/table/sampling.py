"""Importance sampling a BRDF table: per outgoing cell, a tabulated distribution of the
incident direction proportional to ``f cos(theta_i)``.

For each node ``wo`` of an outgoing grid (theta_o x phi_o; theta_o only for isotropic
parameterizations, whose lobes turn with phi_o), the incident hemisphere is cut into
cells equal in theta_i and phi_i. Each cell's weight is ``f(wi_c, wo) cos(theta_c)
Omega_c``, the value at its centre times its solid angle ``Omega_c = (cos a - cos b)
dphi`` (the Jacobian of the (theta, phi) cells), luminance of the channels. Sampling
draws a cell from the 2D distribution (a CDF over theta rows, then over phi within the
row) and a point uniform in solid angle inside it; so the density per steradian is
``P_cell / Omega_cell``, exactly what :meth:`TableSampler.pdf` returns. The outgoing
node is the one nearest ``wo`` for both, so sampler and pdf always agree.

Directions are in the table's local frame (normal +Z, tangent +X); densities per sr.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..color.luminance import LUMA_REC709
from ..frames import rotate_about_normal

ISOTROPIC = ("incidentOutgoingIsotropic", "halfDifferenceIsotropic")
UNIFORM_FLOOR = 1e-3            # a share of each cell's weight spread uniformly: no cell has zero density


@dataclass(frozen=True)
class TableSampler:
    """Tabulated ``f cos`` distributions for one table (see the module docstring)."""

    isotropic: bool
    theta_o: np.ndarray             # outgoing node polar angles (radians)
    phi_o: np.ndarray               # outgoing node azimuths (radians); [0] when isotropic
    n_theta: int                    # incident cells in theta_i over [0, pi/2]
    n_phi: int                      # incident cells in phi_i over [0, 2 pi)
    row_cdf: np.ndarray             # (n_out, n_theta + 1)
    cell_cdf: np.ndarray            # (n_out, n_theta, n_phi + 1) float32
    omega: np.ndarray               # (n_theta,) solid angle of a cell in each row

    @classmethod
    def build(cls, table, n_theta_o: int = 32, n_phi_o: int = 48, n_theta: int = 48, n_phi: int = 96):
        isotropic = table.parameterization in ISOTROPIC
        theta_o = (np.arange(n_theta_o) + 0.5) * (0.5 * np.pi / n_theta_o)
        phi_o = np.zeros(1) if isotropic else np.arange(n_phi_o) * (2.0 * np.pi / n_phi_o)
        edges = np.linspace(0.0, 0.5 * np.pi, n_theta + 1)
        theta_c = 0.5 * (edges[:-1] + edges[1:])
        phi_c = (np.arange(n_phi) + 0.5) * (2.0 * np.pi / n_phi)
        omega = (np.cos(edges[:-1]) - np.cos(edges[1:])) * (2.0 * np.pi / n_phi)
        tc, pc = np.meshgrid(theta_c, phi_c, indexing="ij")
        wi = np.stack([np.sin(tc) * np.cos(pc), np.sin(tc) * np.sin(pc), np.cos(tc)], axis=-1).reshape(-1, 3)
        weights = []
        for to in theta_o:
            for po in phi_o:
                wo = np.array([np.sin(to) * np.cos(po), np.sin(to) * np.sin(po), np.cos(to)])
                f = table.eval(wi, np.broadcast_to(wo, wi.shape)).astype(np.float64)
                lum = np.maximum(f @ LUMA_REC709 if f.shape[1] == 3 else f.mean(axis=1), 0.0)
                w = (lum * np.cos(tc).ravel()).reshape(n_theta, n_phi) * omega[:, None]
                total = w.sum()
                uniform = omega[:, None] * np.ones((1, n_phi)) / (omega.sum() * n_phi)
                w = (1.0 - UNIFORM_FLOOR) * w / total + UNIFORM_FLOOR * uniform if total > 0 else uniform
                weights.append(w)
        p = np.stack(weights)
        p /= p.sum(axis=(1, 2), keepdims=True)
        rows = p.sum(axis=2)
        row_cdf = np.concatenate([np.zeros((len(p), 1)), np.cumsum(rows, axis=1)], axis=1)
        row_cdf[:, -1] = 1.0
        within = p / np.maximum(rows[:, :, None], 1e-300)
        cell_cdf = np.concatenate([np.zeros(p.shape[:2] + (1,)), np.cumsum(within, axis=2)], axis=2)
        cell_cdf[:, :, -1] = 1.0
        return cls(isotropic, theta_o, phi_o, n_theta, n_phi, row_cdf, cell_cdf.astype(np.float32), omega)

    # --- the outgoing node ------------------------------------------------------

    def _node(self, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of the outgoing node nearest ``wo`` and the azimuth to rotate by (isotropic)."""
        theta = np.arccos(np.clip(wo[:, 2], -1.0, 1.0))
        phi = np.mod(np.arctan2(wo[:, 1], wo[:, 0]), 2.0 * np.pi)
        n_to = len(self.theta_o)
        it = np.clip((theta / (0.5 * np.pi) * n_to).astype(np.int64), 0, n_to - 1)
        if self.isotropic:
            return it, phi
        n_po = len(self.phi_o)
        ip = np.mod(np.rint(phi / (2.0 * np.pi) * n_po).astype(np.int64), n_po)
        return it * n_po + ip, np.zeros_like(phi)

    # --- sampling ---------------------------------------------------------------

    def sample(self, wo: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
        """Incident directions ``(N, 3)`` drawn with density :meth:`pdf` (local frame)."""
        node, rot = self._node(wo)
        rows = self.row_cdf[node]                                   # (N, n_theta + 1)
        i = np.clip((rows <= u1[:, None]).sum(axis=1) - 1, 0, self.n_theta - 1)
        lo, hi = rows[np.arange(len(i)), i], rows[np.arange(len(i)), i + 1]
        v1 = np.clip((u1 - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)
        cells = self.cell_cdf[node, i].astype(np.float64)           # (N, n_phi + 1)
        j = np.clip((cells <= u2[:, None]).sum(axis=1) - 1, 0, self.n_phi - 1)
        lo, hi = cells[np.arange(len(j)), j], cells[np.arange(len(j)), j + 1]
        v2 = np.clip((u2 - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)
        a = np.cos(i * (0.5 * np.pi / self.n_theta))
        b = np.cos((i + 1) * (0.5 * np.pi / self.n_theta))
        cos_t = a - v1 * (a - b)                                    # uniform in solid angle within the cell
        sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
        phi = (j + v2) * (2.0 * np.pi / self.n_phi)
        wi = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)
        return rotate_about_normal(wi, rot) if self.isotropic else wi

    def pdf(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Density per steradian of :meth:`sample` giving ``wi`` for ``wo``; 0 below the horizon."""
        node, rot = self._node(wo)
        w = rotate_about_normal(wi, -rot) if self.isotropic else wi
        theta = np.arccos(np.clip(w[:, 2], -1.0, 1.0))
        phi = np.mod(np.arctan2(w[:, 1], w[:, 0]), 2.0 * np.pi)
        i = np.clip((theta / (0.5 * np.pi) * self.n_theta).astype(np.int64), 0, self.n_theta - 1)
        j = np.clip((phi / (2.0 * np.pi) * self.n_phi).astype(np.int64), 0, self.n_phi - 1)
        p_row = self.row_cdf[node, i + 1] - self.row_cdf[node, i]
        p_in_row = self.cell_cdf[node, i, j + 1].astype(np.float64) - self.cell_cdf[node, i, j]
        return np.where(wi[:, 2] > 0.0, p_row * p_in_row / self.omega[i], 0.0)
