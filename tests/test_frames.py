"""Property tests for usd_brdf.frames: round trips, symmetries, ranges."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from usd_brdf import frames
from usd_brdf.hemisphere import hemisphere_quadrature

TOL = 1e-9  # angles and unit vectors, radians

theta_s = st.floats(0.0, np.pi / 2, allow_nan=False)
phi_s = st.floats(0.0, 2 * np.pi, exclude_max=True, allow_nan=False)
angles = st.tuples(theta_s, phi_s)


def upper_direction():
    return angles.map(lambda tp: frames.spherical_to_direction(*tp))


def angle_diff(a, b, period=2 * np.pi):
    d = np.mod(np.asarray(a) - np.asarray(b), period)
    return np.minimum(d, period - d)


@given(angles)
def test_spherical_round_trip(tp):
    theta, phi = tp
    w = frames.spherical_to_direction(theta, phi)
    assert abs(np.linalg.norm(w) - 1.0) < TOL
    t2, p2 = frames.direction_to_spherical(w)
    assert abs(t2 - theta) < 1e-7  # arccos loses digits near the pole
    if np.sin(theta) > 1e-6:
        assert angle_diff(p2, phi) < 1e-7
    assert 0.0 <= p2 < 2 * np.pi


@given(arrays(np.float64, (3,), elements=st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 1e-3),
       arrays(np.float64, (3,), elements=st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 1e-3))
@example(n=np.array([1.0, 1e-7, 0.0]), t=np.array([1.0, 0.0, 0.0]))     # nearly parallel: found by CI
def test_local_frame_is_orthonormal_and_right_handed(n, t):
    f = frames.local_frame(n, t)
    assert np.allclose(f @ f.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(f) > 0.999
    assert np.allclose(f[2], n / np.linalg.norm(n), atol=1e-12)
    w = np.array([0.3, -0.4, 0.5])
    assert np.allclose(frames.local_to_world(f, frames.world_to_local(f, w)), w, atol=1e-12)


def test_local_frame_keeps_tangent_direction():
    f = frames.local_frame(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.2, 0.5]))
    assert np.allclose(f[0], np.array([1.0, 0.2, 0.0]) / np.hypot(1.0, 0.2))
    assert np.allclose(f[1], np.cross(f[2], f[0]))


@given(upper_direction(), upper_direction())
def test_half_diff_round_trip(wi, wo):
    assume(np.linalg.norm(wi + wo) >= 1e-3)  # not an opposite grazing pair: h is defined
    th, ph, td, pd = frames.to_half_diff(wi, wo)
    wi2, wo2 = frames.from_half_diff(th, ph, td, pd)
    assert np.allclose(wi2, wi, atol=1e-7) and np.allclose(wo2, wo, atol=1e-7)


@given(upper_direction(), upper_direction())
@example(wi=frames.spherical_to_direction(1e-05, 0.0), wo=frames.spherical_to_direction(1e-05, 1.0))
def test_half_diff_ranges_and_swap(wi, wo):
    assume(np.linalg.norm(wi + wo) >= 1e-3)
    th, ph, td, pd = frames.to_half_diff(wi, wo)
    assert 0.0 <= th <= np.pi / 2 + TOL and 0.0 <= td <= np.pi / 2 + TOL
    assert 0.0 <= ph < 2 * np.pi and 0.0 <= pd < 2 * np.pi
    th2, ph2, td2, pd2 = frames.to_half_diff(wo, wi)
    assert abs(th2 - th) < TOL and abs(td2 - td) < 1e-7
    # An azimuth is ill-conditioned near its pole: about 1e-11 / sin(angle) rad of rounding.
    if np.sin(th) > 1e-4:
        assert angle_diff(ph2, ph) < 1e-7
    if np.sin(td) > 1e-4:
        assert angle_diff(pd2, pd + np.pi) < 1e-6


def test_half_diff_known_configurations():
    theta, phi = 0.7, 1.1
    wi = frames.spherical_to_direction(theta, phi)
    mirror = frames.spherical_to_direction(theta, phi + np.pi)
    th, _, td, _ = frames.to_half_diff(wi, mirror)
    assert abs(th) < TOL and abs(td - theta) < TOL  # h on the normal
    th, ph, td, _ = frames.to_half_diff(wi, wi)
    assert abs(th - theta) < TOL and angle_diff(ph, phi) < TOL and abs(td) < 1e-7  # retro: d at the pole


def test_vectorised_shapes(rng):
    w = rng.normal(size=(50, 3))
    w[:, 2] = np.abs(w[:, 2])
    w = frames.normalize(w)
    theta, phi = frames.direction_to_spherical(w)
    assert theta.shape == (50,) and phi.shape == (50,)
    assert np.allclose(frames.spherical_to_direction(theta, phi), w, atol=1e-12)
    assert frames.local_frame(w, np.tile([1.0, 0, 0], (50, 1))).shape == (50, 3, 3)
    hd = frames.to_half_diff(w, w[::-1])
    assert all(a.shape == (50,) for a in hd)


@given(st.floats(-20, 20))
def test_fold_delta_phi_mirrors(d):
    f = frames.fold_delta_phi(d)
    assert 0.0 <= f <= np.pi
    assert abs(frames.fold_delta_phi(-d) - f) < 1e-9


def test_rotate_about_normal():
    w = frames.rotate_about_normal(np.array([1.0, 0.0, 0.5]), np.pi / 2)
    assert np.allclose(w, [0.0, 1.0, 0.5])


def test_hemisphere_quadrature_moments():
    dirs, w = hemisphere_quadrature(64, 128)
    assert np.isclose(w.sum(), 2 * np.pi, rtol=1e-12)
    assert np.isclose(w @ dirs[:, 2], np.pi, rtol=1e-12)           # projected solid angle
    assert np.isclose(w @ dirs[:, 2] ** 2, 2 * np.pi / 3, rtol=1e-12)
    assert abs(w @ dirs[:, 0]) < 1e-12
