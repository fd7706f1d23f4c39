"""The per-gap rules of a run's coverage (``nurbs._bridged``, ``nurbs._blind_spot``), computed
for all gaps at once, against their definitions gap by gap (the loops they replaced)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from usd_brdf.frames import spherical_to_direction
from usd_brdf.resample import nurbs


def bridged_by_definition(theta, recorded, limit):
    out = np.zeros(len(theta), dtype=bool)
    if len(recorded) == 0:
        return out
    points = np.unique(np.concatenate([theta, recorded]))
    steps = np.diff(points)
    for g in range(len(theta) - 1):
        a, b = theta[g], theta[g + 1]
        if b - a <= np.radians(nurbs.BRIDGE_MAX_DEG):
            within = (points[:-1] >= a) & (points[1:] <= b)
            out[g] = bool(np.all(steps[within] <= limit))
    return out


def blind_spot_by_definition(theta, phi_o, wi):
    out = np.zeros(len(theta), dtype=bool)
    for g in range(len(theta) - 1):
        a, b = theta[g], theta[g + 1]
        if b - a <= np.radians(nurbs.BRIDGE_MAX_DEG):
            t = np.linspace(a, b, 16)
            d = spherical_to_direction(t, np.full_like(t, phi_o)) @ wi
            out[g] = bool(np.max(d) >= np.cos(np.radians(nurbs.BLIND_SPOT_DEG)))
    return out


angles = st.lists(st.floats(0.001, 1.55), min_size=0, max_size=30)


@given(angles, st.lists(st.floats(0.001, 1.55), max_size=12), st.floats(0.005, 0.4))
def test_bridged_gaps_follow_their_definition(samples, recorded, limit):
    theta = np.unique(np.concatenate([[0.0], samples]))
    got = nurbs._bridged(theta, np.array(recorded), limit)
    assert np.array_equal(got, bridged_by_definition(theta, np.array(recorded), limit))


@given(angles, st.floats(0.0, 6.28), st.floats(0.0, 1.4), st.floats(0.0, 6.28))
def test_blind_spot_gaps_follow_their_definition(samples, phi_o, theta_i, phi_i):
    theta = np.unique(np.concatenate([[0.0], samples]))
    wi = spherical_to_direction(theta_i, phi_i)
    assert np.array_equal(nurbs._blind_spot(theta, phi_o, wi), blind_spot_by_definition(theta, phi_o, wi))


def test_a_gap_through_the_retro_reflection_direction_is_a_blind_spot():
    wi = spherical_to_direction(np.radians(30.0), 0.0)
    theta = np.radians([0.0, 10.0, 19.0, 41.0, 60.0])      # the gap 19-41 deg passes through 30 deg
    assert nurbs._blind_spot(theta, 0.0, wi).tolist() == [False, False, True, False, False]
    assert not nurbs._blind_spot(theta, np.pi / 2, wi).any()        # the same gaps 90 deg away
