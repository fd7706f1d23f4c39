"""The NURBS method: per measured incident direction, smoothing B-spline curves along
the constant-azimuth runs, lofted into a closed B-spline surface, read on a regular
grid of outgoing directions by shooting rays from the origin.

For one incident direction and one channel, every valid sample is the 3D point
``r(f) wo`` (``wo`` its outgoing direction, local frame): the lobe as a radial
surface. The radius is ``r = f`` (``radius="linear"``, the seed method exactly) or
``r = log(1 + f / f_s)`` (``radius="log"``, the default), with ``f_s`` one hundredth
of the channel's median at that incident direction: the same radial surface with its
radius compressed, so that a lobe spanning decades is lofted without ringing (see
docs/resampling.md for the measured difference). The steps:

1. **Pole.** All runs meet at theta_o = 0. Its radius is read by smoothing splines
   along the diameters through the pole (a run and the run opposite it), so it is
   interpolated across the blind spot when that hides the pole (theta_i = 0); without
   opposite runs, a weighted least-squares quadric in ``(x, y)`` near the pole.
2. **Curves.** Per run, FITPACK's parametric smoothing spline (``splprep``, cubic,
   parameter theta_o) through the pole point and the run's samples, weighted by
   ``1 / sigma_r`` (the samples' uncertainty carried through ``r``), with smoothing
   ``s = m``, the expected weighted residual of ``m`` points with that noise
   (Dierckx's rule), so the smoothing comes from the noise level.
3. **Loft.** Each curve is read at common theta_o stations from 0 to 90 deg. Beyond
   a run's last sample, a station takes its radius from the runs that do reach it
   (periodic linear interpolation in azimuth), or, where none does (grazing angles
   beyond the whole scan), the run's last radius is held along its plane; the stations are interpolated by a cubic B-spline in theta_o and
   then a periodic cubic B-spline across the runs' azimuths: a surface closed in
   phi_o whose first row of control points is the pole, so it is correct through it.
4. **Rays.** For every outgoing grid direction ``d``, Embree brackets the hit of the
   ray ``t d`` on a tessellation, Newton's method refines it on the exact surface,
   and the hit distance ``t`` is the radius, so ``f = r^-1(t)``.

Missing runs are bridged by the loft, runs of any length are fitted as they are,
and holes (blind spot, excluded samples, grazing beyond the last sample) are filled
smoothly by the curves and the loft; :meth:`IncidentScan.confidence` marks them < 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import UnivariateSpline, make_interp_spline, splev, splprep

from ..errors import ResampleError
from ..frames import spherical_to_direction
from .bspline import intersect_rays
from .scan import IncidentScan

K = 3
RADII = ("log", "linear")
POLE_WEIGHT = 100.0            # the pole point's weight, relative to the heaviest sample
POLE_RADIUS_DEG = 15.0         # without opposite runs, samples within this of the pole fix its radius
MIN_ARC = 4                    # samples per half of a diameter through the pole
STATION_DEG = 1.0              # theta_o spacing of the loft's stations (finer if the scan is)


@dataclass(frozen=True)
class Radius:
    """The radial coordinate ``r(f)`` of the lobe surface and its inverse."""

    kind: str
    scale: float = 1.0           # f_s of the log radius

    def forward(self, f):
        return f if self.kind == "linear" else np.log1p(np.maximum(f, 0.0) / self.scale)

    def inverse(self, r):
        return np.maximum(r, 0.0) if self.kind == "linear" else self.scale * np.expm1(np.maximum(r, 0.0))

    def slope(self, f):
        """dr/df, to carry sigma through the radius."""
        return np.ones_like(f) if self.kind == "linear" else 1.0 / (self.scale + np.maximum(f, 0.0))


@dataclass(frozen=True)
class Lofted:
    """One channel's lofted lobe surface at one incident direction."""

    tu: np.ndarray
    tv: np.ndarray
    P: np.ndarray
    radius: Radius
    fit_chi2: float              # mean weighted squared residual of the curve fits (~1 for noise-level fits)


def resample_incident(scan: IncidentScan, wo: np.ndarray, radius: str = "log") -> tuple[np.ndarray, dict]:
    """f at outgoing directions ``wo`` (N, 3) for one measured incident direction: ``(N, C)``.

    Returns the values and diagnostics (per channel: curve-fit chi^2, Newton
    convergence fraction).
    """
    if radius not in RADII:
        raise ResampleError(f"radius: expected one of {RADII}, found {radius!r}")
    if len(scan.runs) < 3:
        raise ResampleError(f"incident direction theta_i={np.degrees(scan.theta_i):.1f} "
                            f"phi_i={np.degrees(scan.phi_i):.1f} deg: the NURBS method needs 3 runs "
                            f"with >= 4 valid samples, found {len(scan.runs)}")
    out = np.empty((len(wo), scan.values.shape[1]))
    diag = {"fit_chi2": [], "converged": []}
    n_u, n_v = 4 * len(scan.runs), 2 * len(_stations(scan))
    for c in range(scan.values.shape[1]):
        if not np.any(scan.values[:, c] > 0):      # a black channel: no lobe to loft
            out[:, c] = 0.0
            diag["converged"].append(1.0)
            continue
        surf = loft_channel(scan, c, radius)
        t, ok = intersect_rays(surf.tu, surf.tv, surf.P, K, wo, n_u, n_v)
        out[:, c] = surf.radius.inverse(t)
        diag["fit_chi2"].append(surf.fit_chi2)
        diag["converged"].append(float(ok.mean()))
    return out, diag


def loft_channel(scan: IncidentScan, c: int, radius: str = "log") -> Lofted:
    """The closed lobe surface of channel ``c``: curves per run, lofted across azimuth."""
    f, sigma = scan.values[:, c], scan.sigma[:, c]
    positive = f[f > 0]
    rad = Radius(radius, 0.01 * float(np.median(positive)) if len(positive) else 1.0)
    r = rad.forward(f)
    sigma_r = np.maximum(sigma * rad.slope(f), 1e-12)
    r_pole = _pole_radius(scan, r, sigma_r)
    stations = _stations(scan)
    rows, chi2, last = [], [], []
    for run in scan.runs:
        pts, x2, end = _run_curve(scan, run, r, sigma_r, r_pole, stations)
        rows.append(pts)
        chi2.append(x2)
        last.append(end)
    Q = _fill_short_runs(np.stack(rows), stations, np.array(last), np.array([run.phi_o for run in scan.runs]))
    along = make_interp_spline(stations, Q, k=K, axis=1)
    C = np.moveaxis(along.c, 0, 1)                       # (runs, n_v, 3)
    tu, M = _periodic_operator(tuple(run.phi_o for run in scan.runs))
    P = np.einsum("nr,rjc->njc", M, C)
    return Lofted(tu, np.ascontiguousarray(along.t), np.ascontiguousarray(P), rad, float(np.mean(chi2)))


@lru_cache(maxsize=64)
def _periodic_operator(phi: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Knots and the linear map (coefficients x runs) of periodic cubic interpolation at ``phi``.

    Interpolating the identity once costs one solve per run instead of one per
    column of the curve stations (the loft applies the same map to every column).
    """
    phi = np.asarray(phi)
    eye = np.eye(len(phi))
    across = make_interp_spline(np.concatenate([phi, [phi[0] + 2.0 * np.pi]]), np.concatenate([eye, eye[:1]]),
                                k=K, bc_type="periodic", axis=0)
    return np.ascontiguousarray(across.t), np.ascontiguousarray(across.c)


def _fill_short_runs(Q: np.ndarray, stations: np.ndarray, last: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Stations beyond a run's last sample, taken from the runs that reach them.

    ``Q`` is (runs, stations, 3). Where some runs reach a station and others stop
    short of it, the short runs' radius there is interpolated (periodic, linear in
    azimuth) from the runs that reach it; where no run reaches it, each run keeps
    its own radius held from its last sample.
    """
    covered = stations[None, :] <= last[:, None] + 1e-9
    Q = Q.copy()
    rho = np.linalg.norm(Q, axis=2)
    for j in np.flatnonzero(~covered.all(axis=0) & covered.any(axis=0)):
        have = covered[:, j]
        miss = ~have
        rho_j = np.interp(phi[miss], phi[have], rho[have, j], period=2.0 * np.pi)
        Q[miss, j] = rho_j[:, None] * spherical_to_direction(np.full(miss.sum(), stations[j]), phi[miss])
    return Q


def _stations(scan: IncidentScan) -> np.ndarray:
    step = min(np.radians(STATION_DEG), scan.theta_step / 2.0)
    n = int(np.ceil((np.pi / 2.0) / step))
    return np.linspace(0.0, np.pi / 2.0, n + 1)


def _pole_radius(scan: IncidentScan, r: np.ndarray, sigma_r: np.ndarray) -> float:
    """The radius at the pole: the median over diameters, else a quadric (:func:`_pole_quadric`).

    A run at phi_o and the run opposite it (phi_o + 180 deg) are one arc through the
    pole. A smoothing spline along that arc (signed theta_o, weights 1/sigma_r,
    s = m) reads the pole by *interpolation*, across the blind spot if it hides the
    pole, instead of extrapolating from one side.
    """
    estimates = []
    for run in scan.runs:
        if np.degrees(run.phi_o) % 360.0 >= 180.0 - 1e-6:
            continue
        opposite = _opposite(scan, run)
        if opposite is None:
            continue
        s_arc = np.concatenate([-scan.theta_o[opposite.index][::-1], scan.theta_o[run.index]])
        idx = np.concatenate([opposite.index[::-1], run.index])
        if len(idx) < 2 * MIN_ARC:
            continue
        order = np.argsort(s_arc, kind="stable")
        s_arc, idx = _strictly_increasing(s_arc[order]), idx[order]
        spline = UnivariateSpline(s_arc, r[idx], w=1.0 / sigma_r[idx], k=K, s=float(len(idx)))
        estimates.append(float(spline(0.0)))
    if estimates:
        return float(max(np.median(estimates), 0.0))
    return _pole_quadric(scan, r, sigma_r)


def _opposite(scan: IncidentScan, run):
    """The run within 2 deg of ``run.phi_o + 180 deg``, or None."""
    target = (run.phi_o + np.pi) % (2.0 * np.pi)
    best = min(scan.runs, key=lambda o: abs((o.phi_o - target + np.pi) % (2.0 * np.pi) - np.pi))
    gap = abs((best.phi_o - target + np.pi) % (2.0 * np.pi) - np.pi)
    return best if gap <= np.radians(2.0) else None


def _pole_quadric(scan: IncidentScan, r: np.ndarray, sigma_r: np.ndarray) -> float:
    """Weighted least-squares quadric in (x, y) through the samples nearest the pole, at (0, 0)."""
    limit = max(np.radians(POLE_RADIUS_DEG), 4.0 * scan.theta_step)
    near = np.flatnonzero(scan.theta_o <= limit)
    while len(near) < 12 and limit < np.pi / 2:
        limit *= 1.5
        near = np.flatnonzero(scan.theta_o <= limit)
    x, y = scan.wo[near, 0], scan.wo[near, 1]
    A = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=1)
    if len(near) < A.shape[1]:
        A = A[:, :3]
    w = 1.0 / sigma_r[near]
    coef, *_ = np.linalg.lstsq(A * w[:, None], r[near] * w, rcond=None)
    return float(max(coef[0], 0.0))


def _run_curve(scan: IncidentScan, run, r, sigma_r, r_pole: float, stations: np.ndarray):
    """The run's smoothing curve read at ``stations``: ``(len(stations), 3)``, its chi^2, its last theta_o."""
    idx = run.index
    theta = scan.theta_o[idx]
    keep = theta > np.radians(1.0)            # samples at the pole already fixed the pole point
    idx, theta = idx[keep], theta[keep]
    theta = _strictly_increasing(theta)
    pts = r[idx, None] * scan.wo[idx]
    w = 1.0 / sigma_r[idx]
    u = np.concatenate([[0.0], theta])
    xyz = np.concatenate([[[0.0, 0.0, r_pole]], pts]).T
    weights = np.concatenate([[POLE_WEIGHT * w.max()], w])
    m = len(u)
    (tck, _), fp, ier, _ = splprep(xyz, w=weights, u=u, ub=0.0, ue=u[-1], k=K, s=float(m), full_output=True, quiet=1)
    if ier > 0 and ier not in (1, 2, 3):  # 1-3 are warnings about s; >= 10 is bad input
        raise ResampleError(f"run phi_o={np.degrees(run.phi_o):.1f} deg: FITPACK splprep failed (ier={ier})")
    last = u[-1]
    inside = stations <= last
    out = np.empty((len(stations), 3))
    out[inside] = np.array(splev(stations[inside], tck)).T
    out[0] = (0.0, 0.0, r_pole)
    if not np.all(inside):
        end = np.array(splev(last, tck))
        hold = np.linalg.norm(end)
        beyond = stations[~inside]
        out[~inside] = hold * spherical_to_direction(beyond, np.full_like(beyond, run.phi_o))
    return out, float(fp) / m, float(last)


def _strictly_increasing(theta: np.ndarray) -> np.ndarray:
    """Jittered duplicates nudged apart by 1e-6 rad so FITPACK accepts the parameter."""
    out = theta.copy()
    for i in range(1, len(out)):
        if out[i] <= out[i - 1]:
            out[i] = out[i - 1] + 1e-6
    return out
