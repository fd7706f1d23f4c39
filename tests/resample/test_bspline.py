"""Tensor-product B-spline surfaces: evaluation, derivatives, ray intersection."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from usd_brdf.frames import spherical_to_direction
from usd_brdf.resample import bspline


def _lofted(radius, n_runs=12, n_theta=30, seed=0, even=False):
    """A closed surface interpolating radius(phi, theta) * w on runs (irregular unless ``even``), as the loft does."""
    phi = (np.arange(n_runs) * (2 * np.pi / n_runs) if even
           else np.sort(np.random.default_rng(seed).uniform(0, 2 * np.pi, n_runs)))
    theta = np.linspace(0, np.pi / 2, n_theta)
    w = spherical_to_direction(*np.broadcast_arrays(theta[None, :], phi[:, None]))
    Q = radius(phi[:, None], theta[None, :])[..., None] * w
    along = make_interp_spline(theta, Q, k=3, axis=1)
    C = np.moveaxis(along.c, 0, 1)
    across = make_interp_spline(np.append(phi, phi[0] + 2 * np.pi), np.concatenate([C, C[:1]]), k=3,
                                bc_type="periodic", axis=0)
    return across.t, along.t, np.ascontiguousarray(across.c)


def test_evaluation_matches_scipy_and_derivatives_match_differences(rng):
    tu, tv, P = _lofted(lambda p, t: 1 + 0.3 * np.cos(p) * np.sin(t) + 0.2 * np.sin(2 * t))
    u, v = rng.uniform(-1, 8, 300), rng.uniform(0, np.pi / 2, 300)      # u outside one period wraps
    S, Su, Sv = bspline.evaluate(tu, tv, P, 3, u, v)
    outer = BSpline(tu, P, 3, extrapolate="periodic")
    ref = np.array([BSpline(tv, outer(a), 3)(b) for a, b in zip(u, v)])
    assert np.abs(S - ref).max() < 1e-12
    h = 1e-6
    S_u, _, _ = bspline.evaluate(tu, tv, P, 3, u + h, v)
    S_v, _, _ = bspline.evaluate(tu, tv, P, 3, u, np.minimum(v + h, np.pi / 2))
    step_v = np.minimum(v + h, np.pi / 2) - v
    assert np.abs((S_u - S) / h - Su).max() < 1e-4
    ok = step_v > 0
    assert np.abs((S_v[ok] - S[ok]) / step_v[ok, None] - Sv[ok]).max() < 1e-4


def test_rays_hit_a_sphere_at_its_radius(rng):
    tu, tv, P = _lofted(lambda p, t: 2.0 + 0.0 * p * t, n_runs=16, n_theta=46, even=True)
    d = spherical_to_direction(rng.uniform(0, np.radians(89.5), 5000), rng.uniform(0, 2 * np.pi, 5000))
    t, ok = bspline.intersect_rays(tu, tv, P, 3, d, 64, 60)
    assert ok.mean() > 0.999
    # cubic splines through 16 x 46 points of a sphere are not exactly a sphere: ~1e-4 relative
    assert np.abs(t - 2.0).max() < 1e-3


def test_newton_refines_beyond_the_tessellation(rng):
    radius = lambda p, t: 1 + 0.5 * np.cos(2 * p) * np.sin(t) ** 2
    tu, tv, P = _lofted(radius, n_runs=24, n_theta=40)
    d = spherical_to_direction(rng.uniform(0.05, 1.4, 2000), rng.uniform(0, 2 * np.pi, 2000))
    t, ok = bspline.intersect_rays(tu, tv, P, 3, d, 8, 6)              # a deliberately coarse tessellation
    assert ok.all()
    # the refined hits lie on the exact surface: S(u, v) = t d has a solution at these t
    fine, _ = bspline.intersect_rays(tu, tv, P, 3, d, 400, 300)
    assert np.abs(t - fine).max() < 1e-7
