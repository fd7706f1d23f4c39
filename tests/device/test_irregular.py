"""Irregular scan plans: holes in plans, uneven azimuths per incident direction, the
shipped plans as the tool writes them, and positioning jitter from the preset."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.device.irregular import IrregularScan, irregular_azimuths, irregular_plan_text
from usd_brdf.device.plan import PlanError, load_plan, parse_plan
from usd_brdf.device.simulator import Defects, SimulatedDevice
from tests.conftest import REPO

HEAD = '[plan]\nname = "h"\ntheta_o_deg = { start = 0.0, stop = 80.0, step = 10.0 }\n'


def _plan(incident: str):
    return parse_plan(HEAD + "[[incident]]\ntheta_deg = 30.0\nphi_deg = 0.0\n" + incident, Path("h.toml"))


def test_holes_skip_their_points_and_may_wrap_through_zero():
    whole = _plan("planes_deg = [0.0, 90.0, 350.0]\n")
    holed = _plan("planes_deg = [0.0, 90.0, 350.0]\n"
                  "holes = [ { phi_deg = [340.0, 5.0], theta_o_deg = [20.0, 50.0] } ]\n")
    assert len(whole) == 27 and len(holed) == 27 - 2 * 4
    assert not any(np.degrees(p.phi_o) % 360 in (0.0, 350.0) and 20 <= np.degrees(p.theta_o) <= 50
                   for p in holed.points)
    assert holed.digest != whole.digest


@pytest.mark.parametrize("holes, field", [
    ('holes = { phi_deg = [0, 1], theta_o_deg = [0, 1] }', "holes must be a list"),
    ('holes = [ { phi_deg = [0, 1] } ]', "holes[0] must be"),
    ('holes = [ { phi_deg = [0, 400], theta_o_deg = [0, 1] } ]', "holes[0].phi_deg[1] = 400.0 deg outside"),
    ('holes = [ { phi_deg = [0, 1], theta_o_deg = [50, 10] } ]', "high is below low"),
    ('holes = [ { phi_deg = [0], theta_o_deg = [0, 1] } ]', "phi_deg must be a list of two numbers"),
])
def test_bad_holes_are_refused_naming_the_field(holes, field):
    with pytest.raises(PlanError, match=None) as info:
        _plan("planes_deg = [0.0]\n" + holes + "\n")
    assert field in str(info.value) and "h.toml" in str(info.value)


def test_irregular_azimuths_are_uneven_and_a_half_span_keeps_the_incidence_plane():
    rng = np.random.default_rng(0)
    full = np.array(irregular_azimuths(rng, 30, (0.0, 360.0), 0.0))
    gaps = np.diff(np.concatenate([full, [full[0] + 360.0]]))
    assert len(full) == 30 and gaps.max() > 2 * gaps.min() and gaps.min() > 0.3 * 12.0
    half = np.array(irregular_azimuths(rng, 30, (0.0, 180.0), 20.0))   # phi_i = 20: planes from 200 to 20
    rel = np.mod(half - 20.0, 360.0)
    assert np.all((rel >= 180.0 - 1e-6) | (rel <= 1e-6)) and {200.0, 20.0} <= set(np.round(half, 6))


def test_every_incident_direction_gets_its_own_azimuths_and_holes():
    spec = IrregularScan("t", ((20.0, 0.0), (40.0, 0.0), (60.0, 0.0)), seed=3)
    plan = parse_plan(irregular_plan_text(spec), Path("t.toml"))
    sets = [frozenset(round(np.degrees(p.phi_o), 2) for p in plan.points if abs(np.degrees(p.theta_i) - t) < 1e-6)
            for t in (20.0, 40.0, 60.0)]
    assert len({len(s) for s in sets} | {0}) > 1 and len(sets[0] & sets[1]) < 3
    assert irregular_plan_text(spec) == irregular_plan_text(spec)              # seeded


def test_the_shipped_irregular_plans_are_what_the_tool_writes(tmp_path):
    subprocess.run([sys.executable, str(REPO / "tools" / "make_plans.py"), str(tmp_path)], check=True,
                   capture_output=True, cwd=REPO)
    for name in ("irregular_coating", "irregular_fabric"):
        assert (tmp_path / f"{name}.toml").read_text() == (REPO / "assets" / "plans" / f"{name}.toml").read_text()
        plan = load_plan(REPO / "assets" / "plans" / f"{name}.toml")
        assert 1500 < len(plan) < 20000


def test_positioning_jitter_is_the_devices_setting():
    reached = []
    for k in range(400):
        dev = SimulatedDevice("lambert", seed=1, defects=Defects(jitter_deg=0.1))
        dev.detector = (40.0 + 0.01 * k, 100.0)
        reached.append(dev._reached("detector")[0] - dev.detector[0])
    assert np.std(reached) == pytest.approx(0.1, rel=0.15)
