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
   a run's last sample and inside its holes (gaps wider than 1.5 scan steps), the run
   keeps its own end radii plus the rise that the runs covering the station show from
   there (:func:`_fill_uncovered`), or, where none does (grazing angles beyond the
   whole scan), its end radius is held along its plane. The stations are interpolated
   by a cubic B-spline in theta_o and then a periodic cubic B-spline across the runs'
   azimuths: a surface closed in phi_o whose first row of control points is the pole,
   so it is correct through it. Between runs the surface is bounded by the curves
   around it (:meth:`Lofted.bound`).
4. **Rays.** For every outgoing grid direction ``d``, Embree brackets the hit of the
   ray ``t d`` on a tessellation, Newton's method refines it on the exact surface,
   and the hit distance ``t`` is the radius, so ``f = r^-1(t)``.

Missing runs are bridged by the loft, runs of any length are fitted as they are,
and holes (blind spot, excluded samples, grazing beyond the last sample) are filled
smoothly by the curves and the loft; :meth:`IncidentScan.confidence` marks them < 1.
"""

from __future__ import annotations

import warnings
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
MAX_LOG_RADIUS = 700.0         # exp(700) is near float64's top: inverse() stays finite
MERGE_STEPS = 0.25             # samples of a run closer than this many scan steps in theta_o are merged
GAP_STEPS = 1.5                # a run's samples farther apart than this many scan steps leave a hole
BRIDGE_MAX_DEG = 25.0          # ... unless excluded samples were recorded across it, up to this wide
BLIND_SPOT_DEG = 10.0          # ... or a gap that passes this close to the retro-reflection direction
END_TOLERANCE_DEG = 0.5        # a station this close to a run's sample is covered by it (jitter)
ENVELOPE_MARGIN = 1.0          # the loft may leave the curves' local range by at most that range again
UNEVEN_GAP_RATIO = 1.5         # ... across azimuth gaps whose neighbours' widths differ by more than this


@dataclass(frozen=True)
class Radius:
    """The radial coordinate ``r(f)`` of the lobe surface and its inverse."""

    kind: str
    scale: float = 1.0           # f_s of the log radius

    def forward(self, f):
        return f if self.kind == "linear" else np.log1p(np.maximum(f, 0.0) / self.scale)

    def inverse(self, r):
        if self.kind == "linear":
            return np.maximum(r, 0.0)
        return self.scale * np.expm1(np.clip(r, 0.0, MAX_LOG_RADIUS))     # never overflows to inf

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
    phi: np.ndarray              # (runs,) the runs' azimuths, sorted
    stations: np.ndarray         # (stations,) theta_o of the loft's stations
    rho: np.ndarray              # (runs, stations) the curves' radii at the stations

    def _brackets(self, wo: np.ndarray):
        theta = np.arccos(np.clip(wo[:, 2], -1.0, 1.0))
        phi = np.mod(np.arctan2(wo[:, 1], wo[:, 0]), 2.0 * np.pi)
        k1 = np.searchsorted(self.phi, phi) % len(self.phi)
        return theta, (k1 - 1) % len(self.phi), k1

    def envelope(self, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The lowest and highest radius of the curves around each direction ``wo`` (N, 3):
        the two runs bracketing its azimuth, each at the two stations bracketing its
        theta_o. Between runs the surface is held near this range (:meth:`bound`)."""
        theta, k0, k1 = self._brackets(wo)
        j0 = np.clip(np.searchsorted(self.stations, theta, side="right") - 1, 0, len(self.stations) - 2)
        corners = np.stack([self.rho[k, j] for k in (k0, k1) for j in (j0, j0 + 1)])
        return corners.min(axis=0), corners.max(axis=0)

    def uneven(self, wo: np.ndarray) -> np.ndarray:
        """True where the azimuth gap bracketing ``wo`` (N, 3) and the gaps on either side of
        it differ by more than :data:`UNEVEN_GAP_RATIO` (largest over smallest): where the
        periodic cubic across the runs can ring. Evenly spaced runs (a plan's constant
        planes, jittered) are never uneven; one missing run between even ones is."""
        _, k0, _ = self._brackets(wo)
        n = len(self.phi)
        gaps = np.diff(np.concatenate([self.phi, [self.phi[0] + 2.0 * np.pi]]))
        around = np.stack([gaps[(k0 - 1) % n], gaps[k0], gaps[(k0 + 1) % n]])
        return around.max(axis=0) > UNEVEN_GAP_RATIO * around.min(axis=0)

    def bound(self, t: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Ray distances ``t`` held inside the :meth:`envelope` widened by ENVELOPE_MARGIN times
        its width, where the runs around ``wo`` are :meth:`uneven`: a highlight between two
        planes survives, ringing of the cubic loft across unevenly spaced planes does not.
        Between evenly spaced runs ``t`` is returned as it is (the loft of a tidy scan does not
        ring, and the clip only cut real highlights between its planes)."""
        out = np.array(t, dtype=np.float64, copy=True)
        sel = self.uneven(wo)
        if sel.any():
            lo, hi = self.envelope(wo[sel])
            margin = ENVELOPE_MARGIN * (hi - lo)
            out[sel] = np.clip(out[sel], lo - margin, hi + margin)
        return out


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
    diag = {"fit_chi2": [], "converged": [], "bounded": []}
    n_u, n_v = 4 * len(scan.runs), 2 * len(_stations(scan))
    for c in range(scan.values.shape[1]):
        if not np.any(scan.values[:, c] > 0):      # a black channel: no lobe to loft
            out[:, c] = 0.0
            diag["converged"].append(1.0)
            continue
        surf = loft_channel(scan, c, radius)
        t, ok = intersect_rays(surf.tu, surf.tv, surf.P, K, wo, n_u, n_v)
        bounded = surf.bound(t, wo)
        diag["bounded"].append(float(np.mean(bounded != t)))
        out[:, c] = surf.radius.inverse(bounded)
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
    rows, chi2 = [], []
    for run in scan.runs:
        pts, x2 = _run_curve(scan, run, r, sigma_r, r_pole, stations)
        rows.append(pts)
        chi2.append(x2)
    Q = _fill_uncovered(np.stack(rows), stations, run_coverage(scan, stations),
                        np.array([run.phi_o for run in scan.runs]))
    along = make_interp_spline(stations, Q, k=K, axis=1)
    C = np.moveaxis(along.c, 0, 1)                       # (runs, n_v, 3)
    tu, M = _periodic_operator(tuple(run.phi_o for run in scan.runs))
    P = np.einsum("nr,rjc->njc", M, C)
    phi = np.array([run.phi_o for run in scan.runs])
    return Lofted(tu, np.ascontiguousarray(along.t), np.ascontiguousarray(P), rad, float(np.mean(chi2)),
                  phi, stations, np.linalg.norm(Q, axis=2))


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


def run_coverage(scan: IncidentScan, stations: np.ndarray) -> np.ndarray:
    """Which stations each run's own samples cover: ``(runs, stations)`` booleans.

    A station is covered when it lies between two consecutive samples of the run (the
    pole counts as a sample of every run) no more than :data:`GAP_STEPS` scan steps
    apart, or within :data:`END_TOLERANCE_DEG` of one (positioning jitter at a run's
    ends). Stations in wider gaps (holes) and beyond the last sample are not covered,
    except in a gap the run *recorded* samples across, every :data:`GAP_STEPS` steps,
    that were then excluded (outliers, the retro-reflection blind spot, manual
    exclusions), up to :data:`BRIDGE_MAX_DEG` wide, and a gap of the retro-reflection
    blind spot (:func:`_blind_spot`): the run's own curve bridges those, constrained by
    the run on both sides, as on a tidy scan, where no other gap occurs.
    """
    limit = GAP_STEPS * scan.theta_step
    tol = np.radians(END_TOLERANCE_DEG)
    out = np.zeros((len(scan.runs), len(stations)), dtype=bool)
    for k, run in enumerate(scan.runs):
        theta = np.unique(np.concatenate([[0.0], scan.theta_o[run.index]]))
        near = np.min(np.abs(stations[:, None] - theta[None, :]), axis=1) <= tol
        j = np.clip(np.searchsorted(theta, stations, side="right") - 1, 0, len(theta) - 1)
        interior = j < len(theta) - 1
        nxt = theta[np.minimum(j + 1, len(theta) - 1)]
        bridged = _bridged(theta, run.theta_recorded, limit) | _blind_spot(theta, run.phi_o, scan.wi)
        inside = interior & ((nxt - theta[j] <= limit) | bridged[j])
        out[k] = near | inside
    return out


def _blind_spot(theta: np.ndarray, phi_o: float, wi: np.ndarray) -> np.ndarray:
    """Per gap ``theta[g] -> theta[g + 1]`` between a run's valid samples (plane ``phi_o``):
    True when the gap, at most :data:`BRIDGE_MAX_DEG` wide, passes within
    :data:`BLIND_SPOT_DEG` of the retro-reflection direction ``wi``, where the detector
    shadows the source on every instrument: a gap the run's own curve bridges (across the
    pole too, where the blind spot of theta_i = 0 lies). Each gap is probed at 16 evenly
    spaced polar angles, ends included."""
    out = np.zeros(len(theta), dtype=bool)
    g = np.flatnonzero(_narrow_gaps(theta))
    if len(g) == 0:
        return out
    t = np.linspace(theta[g], theta[g + 1], 16, axis=1)
    d = spherical_to_direction(t, np.full_like(t, phi_o)) @ np.asarray(wi, dtype=np.float64)
    out[g] = np.max(d, axis=1) >= np.cos(np.radians(BLIND_SPOT_DEG))
    return out


def _narrow_gaps(theta: np.ndarray) -> np.ndarray:
    """Per gap ``theta[g] -> theta[g + 1]``: at most :data:`BRIDGE_MAX_DEG` wide (``len(theta) - 1``)."""
    return np.diff(theta) <= np.radians(BRIDGE_MAX_DEG)


def _bridged(theta: np.ndarray, recorded: np.ndarray, limit: float) -> np.ndarray:
    """Per gap ``theta[g] -> theta[g + 1]`` between a run's valid samples: True when the run
    recorded (excluded) samples across it no more than ``limit`` apart and the gap is at
    most :data:`BRIDGE_MAX_DEG` wide. The last entry (no gap after it) is False."""
    out = np.zeros(len(theta), dtype=bool)
    if len(recorded) == 0:
        return out
    points = np.unique(np.concatenate([theta, recorded]))
    wide = np.concatenate([[0], np.cumsum(np.diff(points) > limit)])   # steps wider than limit, up to each point
    ia, ib = np.searchsorted(points, theta[:-1]), np.searchsorted(points, theta[1:])
    out[:-1] = _narrow_gaps(theta) & (wide[ib] == wide[ia])
    return out


def _fill_uncovered(Q: np.ndarray, stations: np.ndarray, covered: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Stations a run does not cover (holes, beyond its last sample), from the run's own
    ends and the shape of the runs that do cover them.

    ``Q`` is (runs, stations, 3). Inside a hole from station ``a`` to station ``b`` (the
    covered stations around it), the radius is ``rho(a) + rise(a -> theta)`` blended
    linearly in theta with ``rho(b) + rise(b -> theta)``, where ``rise`` is the change the
    covering runs show (periodic linear interpolation in azimuth between the nearest
    covering runs on either side); beyond the last covered station only the first term
    is used. So a run is continuous where its samples stop and takes the shape of its
    neighbours, never their level. Where no run covers a station (grazing angles beyond
    the whole scan, a hole every run shares), the run's own curve (or its end radius,
    held) stays.
    """
    Q = Q.copy()
    rho = np.linalg.norm(Q, axis=2)
    out = rho.copy()
    for k in range(len(Q)):
        for j in np.flatnonzero(~covered[k]):
            have = covered[:, j]
            left = np.flatnonzero(covered[k, :j])
            right = np.flatnonzero(covered[k, j + 1:]) + j + 1
            if not have.any():
                if not len(right) and len(left):
                    out[k, j] = rho[k, left[-1]]        # beyond everything: the end radius held
                continue
            ends = [(a, 1.0) for a in left[-1:]] + [(b, 1.0) for b in right[:1]]
            if len(ends) == 2:
                (a, _), (b, _) = ends
                w_b = (stations[j] - stations[a]) / (stations[b] - stations[a])
                ends = [(a, 1.0 - w_b), (b, w_b)]
            value = 0.0
            for anchor, weight in ends:
                rise = rho[have, j] - rho[have, anchor]
                value += weight * (rho[k, anchor] + np.interp(phi[k], phi[have], rise, period=2.0 * np.pi))
            out[k, j] = max(value, 0.0)
    changed = out != rho
    theta = np.broadcast_to(stations, rho.shape)
    phis = np.broadcast_to(phi[:, None], rho.shape)
    Q[changed] = out[changed][:, None] * spherical_to_direction(theta[changed], phis[changed])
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
        side = order >= len(opposite.index)          # True: a sample of the run, False: of the opposite run
        s_arc, r_arc, w_arc = _merge_sides(s_arc[order], r[idx[order], None], 1.0 / sigma_r[idx[order]],
                                           side, MERGE_STEPS * scan.theta_step)
        if len(s_arc) <= K:
            continue
        with warnings.catch_warnings():  # FITPACK's "maxit reached" still returns a usable smoothing fit;
            warnings.simplefilter("ignore", UserWarning)  # the pole is the median over arcs, so one is no risk
            spline = UnivariateSpline(s_arc, r_arc[:, 0], w=w_arc, k=K, s=float(len(s_arc)))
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
    """The run's smoothing curve read at ``stations``: ``(len(stations), 3)``, and its chi^2; beyond
    its last sample its end radius is held (:func:`_fill_uncovered` replaces that where it can)."""
    idx = run.index
    theta = scan.theta_o[idx]
    keep = theta > np.radians(1.0)            # samples at the pole already fixed the pole point
    idx, theta = idx[keep], theta[keep]
    theta, pts, w = merge_stations(theta, r[idx, None] * scan.wo[idx], 1.0 / sigma_r[idx],
                                   MERGE_STEPS * scan.theta_step)
    if len(theta) < K:
        raise ResampleError(f"run phi_o={np.degrees(run.phi_o):.1f} deg: {len(theta)} distinct theta_o stations, "
                            f"a cubic curve needs {K} besides the pole")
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
    return out, float(fp) / m


def merge_stations(u: np.ndarray, values: np.ndarray, w: np.ndarray, tol: float):
    """Samples of a curve (sorted parameter ``u``, ``values`` (n, d), weights ``w`` = 1/sigma)
    closer than ``tol`` in ``u`` merged into one: their weighted mean (weights w^2), with
    weight ``sqrt(sum w^2)``. Repeated readings and runs merged from planes a fraction of a
    degree apart give such near-duplicates; a spline forced through each of them rings."""
    u, values, w = np.asarray(u, dtype=np.float64), np.asarray(values, dtype=np.float64), np.asarray(w, dtype=np.float64)
    if len(u) == 0 or not np.any(np.diff(u) <= tol):
        return u, values, w             # nothing to merge: the samples as they are, bit for bit
    group = np.concatenate([[0], np.cumsum(np.diff(u) > tol)])
    w2 = w * w
    total = np.bincount(group, w2)
    u_out = np.bincount(group, w2 * u) / total
    v_out = np.stack([np.bincount(group, w2 * values[:, d]) for d in range(values.shape[1])], axis=1) / total[:, None]
    return u_out, v_out, np.sqrt(total)


def _merge_sides(s: np.ndarray, values: np.ndarray, w: np.ndarray, side: np.ndarray, tol: float):
    """:func:`merge_stations` on the samples of each run of an arc through the pole
    separately (sorted signed theta_o ``s``; ``side`` tells the run's samples from the
    opposite run's): the readings of two planes are never merged into one, even at the
    pole, where a tidy scan's two planes each read it once. Readings left equal in ``s``
    are nudged 1e-6 rad apart, so that the parameter increases strictly. Returns the
    merged ``s``, ``values`` and ``w``, sorted by ``s``."""
    parts = [merge_stations(s[m], values[m], w[m], tol) for m in (~side, side)]
    s_out = np.concatenate([p[0] for p in parts])
    order = np.argsort(s_out, kind="stable")
    s_out = s_out[order]
    for i in range(1, len(s_out)):
        if s_out[i] <= s_out[i - 1]:
            s_out[i] = s_out[i - 1] + 1e-6
    return s_out, np.concatenate([p[1] for p in parts])[order], np.concatenate([p[2] for p in parts])[order]
