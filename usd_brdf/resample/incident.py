"""Interpolation across incident directions, so that a highlight moves with the light.

Each measured incident direction ``wi_k`` has been resampled onto a regular grid of
outgoing directions. A table node ``wi`` that was not measured gets

    f(wi, wo) = sum_k lambda_k s_k(wo) f_k(wo_k)

over the (up to four) measured directions around it. ``lambda_k`` are bilinear
weights in (theta_i, phi_i): between the two rings of measured theta_i that bracket
``wi`` and, on each ring, the two measured azimuths that bracket phi_i. ``wo_k`` is
the outgoing direction that *corresponds* to ``wo`` for ``wi_k`` (``s_k`` a factor
carried with it), so that a lobe moves continuously with the incident direction
instead of cross-fading two lobes in place (two half-bright highlights). Four
correspondences:

- ``mirror``: ``wo_k = R wo``, the rotation that carries the mirror direction of
  ``wi`` onto that of ``wi_k`` (a tilt in the plane of incidence, then a turn about
  the normal). Exact across azimuth for isotropic materials; measure-preserving, so
  diffuse materials keep their energy.
- ``retro``: the rotation carrying ``wi`` itself onto ``wi_k``: a retro-reflection
  lobe (wool, dusty and velvety fabrics) follows the light; measure-preserving too.
- ``half-vector``: ``wo_k = 2 (h . wi_k) h - wi_k``, the same half vector ``h`` in
  the material frame: anisotropic highlights, tied to the threads, stay put.
- ``microfacet``: the half-vector correspondence with ``s_k = cos(theta_ik)
  cos(theta_ok) / (cos(theta_i) cos(theta_o))``, which carries a microfacet lobe's
  ``D(h) G F / (4 cos cos)`` over exactly up to G and F.

Which one suits a material is decided from its own measurement: each is scored by
leave-one-out prediction of measured directions (:func:`self_leave_one_out`, no
ground truth needed) and the lowest error wins; the scores are stored with the
table. Corresponding directions below the horizon read the grazing row.

Beyond the measured range of theta_i the outermost ring is used. The coverage
confidence is interpolated with the same weights, times ``min(1, spacing / d)``,
``d`` the angle to the nearest measured incident direction and ``spacing`` the
half-diagonal of the incident sampling (1 between measured directions), and at most
``(ring step / 2) / (theta_i - outermost ring)`` beyond the measured theta_i range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..frames import spherical_to_direction

RING_TOLERANCE_DEG = 1.0


@dataclass(frozen=True)
class MeasuredIncident:
    """One measured incident direction resampled on a regular outgoing grid."""

    theta_i: float
    phi_i: float
    theta_o: np.ndarray        # (Jt,) increasing, clamped
    phi_o: np.ndarray          # (Jp,) increasing in [0, 2 pi), periodic
    values: np.ndarray         # (Jt, Jp, C) f in 1/sr
    confidence: np.ndarray     # (Jt, Jp)


@numba.njit(cache=True, nogil=True)
def _bracket(nodes, x):
    """Index ``j`` and fraction ``a`` with ``x`` between nodes ``j`` and ``j + 1`` (clamped)."""
    n = len(nodes)
    if n == 1 or x <= nodes[0]:
        return 0, 0.0
    if x >= nodes[n - 1]:
        return n - 2, 1.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x < nodes[mid]:
            hi = mid
        else:
            lo = mid
    return lo, (x - nodes[lo]) / (nodes[lo + 1] - nodes[lo])


@numba.njit(cache=True, nogil=True)
def _accumulate(wo_k, scale, weight, theta_nodes, phi_nodes, values, conf, out, out_conf):
    """``out += weight * scale * f_k(wo_k)``, ``out_conf += weight * confidence_k(wo_k)``.

    Bilinear in theta_o (clamped: below-horizon ``wo_k`` read the grazing row) and
    phi_o (periodic).
    """
    nt, npd, nc = values.shape
    two_pi = 2.0 * np.pi
    for i in range(wo_k.shape[0]):
        x, y, z = wo_k[i, 0], wo_k[i, 1], wo_k[i, 2]
        theta = np.arccos(min(max(z, -1.0), 1.0))
        phi = np.arctan2(y, x)
        if phi < 0.0:
            phi += two_pi
        if nt == 1:
            jt, at = 0, 0.0
        else:
            jt, at = _bracket(theta_nodes, theta)
        jt1 = min(jt + 1, nt - 1)
        # periodic phi: between the last node and the first one plus 2 pi
        if npd == 1:
            jp, jp1, ap = 0, 0, 0.0
        elif phi < phi_nodes[0] or phi >= phi_nodes[npd - 1]:
            jp, jp1 = npd - 1, 0
            span = phi_nodes[0] + two_pi - phi_nodes[npd - 1]
            d = phi - phi_nodes[npd - 1]
            if d < 0.0:
                d += two_pi
            ap = d / span
        else:
            jp, ap = _bracket(phi_nodes, phi)
            jp1 = jp + 1
        w00 = (1.0 - at) * (1.0 - ap)
        w01 = (1.0 - at) * ap
        w10 = at * (1.0 - ap)
        w11 = at * ap
        for ch in range(nc):
            out[i, ch] += weight * scale[i] * (w00 * values[jt, jp, ch] + w01 * values[jt, jp1, ch]
                                    + w10 * values[jt1, jp, ch] + w11 * values[jt1, jp1, ch])
        out_conf[i] += weight * (w00 * conf[jt, jp] + w01 * conf[jt, jp1] + w10 * conf[jt1, jp] + w11 * conf[jt1, jp1])


def half_vector_correspondence(theta, phi, theta_k, phi_k, wo: np.ndarray):
    """``wo_k = 2 (h . wi_k) h - wi_k``: the direction with the same half vector ``h`` for ``wi_k``."""
    wi, wi_k = spherical_to_direction(theta, phi), spherical_to_direction(theta_k, phi_k)
    h = wi + wo
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    return 2.0 * (h @ wi_k)[:, None] * h - wi_k, None


def microfacet_correspondence(theta, phi, theta_k, phi_k, wo: np.ndarray):
    """The half-vector correspondence with the microfacet foreshortening carried over.

    A microfacet lobe is ``D(h) G F / (4 cos(theta_i) cos(theta_o))``: keeping ``h``
    keeps ``D``; the factor ``cos(theta_ik) cos(theta_ok) / (cos(theta_i) cos(theta_o))``
    carries the neighbour's ``1 / (4 cos cos)`` over to the target.
    """
    wo_k, _ = half_vector_correspondence(theta, phi, theta_k, phi_k, wo)
    num = np.cos(theta_k) * np.clip(wo_k[:, 2], 1e-3, 1.0)
    den = np.cos(theta) * np.clip(wo[:, 2], 1e-3, 1.0)
    return wo_k, num / np.maximum(den, 1e-6)


def _tilt_turn(alpha: float, phi: float, phi_k: float, wo: np.ndarray) -> np.ndarray:
    """``wo`` tilted by ``alpha`` about the axis (-sin phi, cos phi, 0), then turned by ``phi_k - phi``."""
    ax = np.array([-np.sin(phi), np.cos(phi), 0.0])
    K = np.array([[0.0, -ax[2], ax[1]], [ax[2], 0.0, -ax[0]], [-ax[1], ax[0], 0.0]])
    tilt = np.eye(3) + np.sin(alpha) * K + (1.0 - np.cos(alpha)) * (K @ K)
    g = phi_k - phi
    turn = np.array([[np.cos(g), -np.sin(g), 0.0], [np.sin(g), np.cos(g), 0.0], [0.0, 0.0, 1.0]])
    return wo @ (turn @ tilt).T


def mirror_correspondence(theta, phi, theta_k, phi_k, wo: np.ndarray):
    """``wo_k = R wo``, ``R`` carrying the mirror direction of ``wi`` onto that of ``wi_k``.

    A tilt by ``theta - theta_k`` in the plane of incidence of ``wi``, then a turn by
    ``phi_k - phi`` about the normal (exact for isotropic materials across azimuth).
    """
    if theta_k < np.radians(RING_TOLERANCE_DEG):
        phi_k = phi
    return _tilt_turn(theta - theta_k, phi, phi_k, wo), None


def retro_correspondence(theta, phi, theta_k, phi_k, wo: np.ndarray):
    """``wo_k = R wo``, ``R`` carrying ``wi`` itself onto ``wi_k``: retro-reflection lobes move with the light."""
    if theta_k < np.radians(RING_TOLERANCE_DEG):
        phi_k = phi
    return _tilt_turn(theta_k - theta, phi, phi_k, wo), None


CORRESPONDENCES = {"half-vector": half_vector_correspondence, "microfacet": microfacet_correspondence,
                   "mirror": mirror_correspondence, "retro": retro_correspondence}


class IncidentInterpolator:
    """f(wi, wo) for any incident direction from the resampled measured ones (module docstring)."""

    def __init__(self, measured: list[MeasuredIncident], correspondence: str = "half-vector"):
        self.correspond = CORRESPONDENCES[correspondence]
        self.correspondence = correspondence
        if not measured:
            raise ValueError("no measured incident directions")
        self.measured = list(measured)
        theta = np.array([m.theta_i for m in measured])
        order = np.argsort(theta, kind="stable")
        tol = np.radians(RING_TOLERANCE_DEG)
        self.rings: list[list[int]] = []
        for k in order:
            if self.rings and theta[k] - theta[self.rings[-1][0]] <= tol:
                self.rings[-1].append(int(k))
            else:
                self.rings.append([int(k)])
        self.ring_theta = np.array([theta[r].mean() for r in self.rings])
        for r in self.rings:
            r.sort(key=lambda k: measured[k].phi_i)
        self.n_channels = measured[0].values.shape[2]
        self.wi = np.array([spherical_to_direction(m.theta_i, m.phi_i) for m in measured])
        ring_steps = np.diff(self.ring_theta)
        self.ring_step = float(np.median(ring_steps)) if len(ring_steps) else np.pi / 2
        gaps = [np.diff(np.concatenate([[measured[k].phi_i for k in r], [measured[r[0]].phi_i + 2 * np.pi]]))
                for r in self.rings if len(r) > 1]
        self.azimuth_step = float(np.median(np.concatenate(gaps))) if gaps else 2 * np.pi

    def is_pole(self, ring: int) -> bool:
        return self.ring_theta[ring] < np.radians(RING_TOLERANCE_DEG)

    def weights(self, theta: float, phi: float) -> list[tuple[int, float]]:
        """``[(k, lambda_k)]``: the measured directions around (theta, phi) and their bilinear weights."""
        rt = self.ring_theta
        if len(rt) == 1 or theta <= rt[0]:
            pairs = [(0, 1.0)]
        elif theta >= rt[-1]:
            pairs = [(len(rt) - 1, 1.0)]
        else:
            j = int(np.searchsorted(rt, theta, side="right") - 1)
            a = (theta - rt[j]) / (rt[j + 1] - rt[j])
            pairs = [(j, 1.0 - a), (j + 1, a)]
        out = []
        for ring, w_ring in pairs:
            if w_ring <= 0.0:
                continue
            for k, w in self._on_ring(ring, phi):
                if w > 0.0:
                    out.append((k, w_ring * w))
        return out

    def _on_ring(self, ring: int, phi: float) -> list[tuple[int, float]]:
        members = self.rings[ring]
        if len(members) == 1 or self.is_pole(ring):
            return [(members[0], 1.0)]
        az = np.array([self.measured[k].phi_i for k in members])
        x = np.mod(phi - az[0], 2 * np.pi)
        rel = np.mod(az - az[0], 2 * np.pi)
        j = int(np.searchsorted(rel, x, side="right") - 1)
        nxt = (j + 1) % len(members)
        span = (rel[nxt] if nxt else 2 * np.pi) - rel[j]
        a = (x - rel[j]) / span
        return [(members[j], 1.0 - a), (members[nxt], a)]

    def eval(self, theta: float, phi: float, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``f (N, C)`` and coverage confidence ``(N,)`` at incident (theta, phi) and outgoing ``wo``."""
        wo = np.ascontiguousarray(wo, dtype=np.float64)
        out = np.zeros((len(wo), self.n_channels))
        conf = np.zeros(len(wo))
        for k, w in self.weights(theta, phi):
            m = self.measured[k]
            wo_k, scale = self.correspond(theta, phi, m.theta_i, m.phi_i, wo)
            scale = np.ones(len(wo)) if scale is None else np.ascontiguousarray(scale, dtype=np.float64)
            _accumulate(np.ascontiguousarray(wo_k), scale, w, m.theta_o, m.phi_o, m.values, m.confidence, out, conf)
        return out, conf * self.incident_confidence(theta, phi)

    def incident_confidence(self, theta: float, phi: float) -> float:
        """``min(1, spacing / d)``: 1 within the measured incident directions, < 1 beyond them."""
        wi = spherical_to_direction(theta, phi)
        d = float(np.arccos(np.clip(self.wi @ wi, -1.0, 1.0)).min())
        spacing = 0.5 * np.hypot(self.ring_step, self.azimuth_step * np.sin(theta))
        beyond = theta - float(self.ring_theta.max())
        return min(1.0, spacing / max(d, 1e-12), 0.5 * self.ring_step / max(beyond, 1e-12))


def self_leave_one_out(measured: list[MeasuredIncident], correspondence: str, n: int = 1000,
                       seed: int = 0) -> float:
    """How well ``correspondence`` re-predicts measured directions from the others.

    No ground truth is needed. Two kinds of hold-out: each measured direction off the
    pole and inside the theta_i range predicted from all the others (interpolation
    across azimuth), and each interior ring of theta_i predicted from the rings around
    it (interpolation across theta_i). Predictions are compared at ``n`` seeded nodes
    (theta_o <= 80 deg) of the held-out direction's own grid with what the method read
    there. Returns the mean over the two kinds of their median relative error, so that
    neither kind outvotes the other.
    """
    rng = np.random.default_rng(seed)
    full = IncidentInterpolator(measured, correspondence)
    top = full.ring_theta.max() - 1e-6
    kinds = {
        "azimuth": [[k] for k, m in enumerate(measured) if np.radians(RING_TOLERANCE_DEG) <= m.theta_i < top],
        "theta": [ring for j, ring in enumerate(full.rings) if 0 < j < len(full.rings) - 1],
    }
    medians = []
    for held in kinds.values():
        errs = []
        for out in held:
            others = IncidentInterpolator([m for k, m in enumerate(measured) if k not in out], correspondence)
            for k in out:
                m = measured[k]
                jt = rng.integers(0, len(m.theta_o), n)
                jp = rng.integers(0, len(m.phi_o), n)
                keep = m.theta_o[jt] <= np.radians(80.0)
                jt, jp = jt[keep], jp[keep]
                f, _ = others.eval(m.theta_i, m.phi_i, spherical_to_direction(m.theta_o[jt], m.phi_o[jp]))
                ref = m.values[jt, jp]
                errs.append((np.abs(f - ref) / np.maximum(ref, 1e-12)).ravel())
        if errs:
            medians.append(float(np.median(np.concatenate(errs))))
    return float(np.mean(medians)) if medians else 0.0


def choose_correspondence(measured: list[MeasuredIncident]) -> tuple[str, dict[str, float]]:
    """The correspondence with the lowest self leave-one-out error, and every one's error."""
    if len(measured) < 3:
        return "mirror", {}
    scores = {name: self_leave_one_out(measured, name) for name in CORRESPONDENCES}
    return min(scores, key=scores.get), scores
