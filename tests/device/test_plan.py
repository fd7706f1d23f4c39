"""Scan plans: expansion, digest, and one clear error per bad field."""

from __future__ import annotations

import math

import pytest

from usd_brdf.device.plan import PlanError, load_plan, parse_plan
from tests.conftest import REPO

GOOD = """
[plan]
name = "t"
theta_o_deg = { start = 0.0, stop = 20.0, step = 10.0 }

[[incident]]
theta_deg = 30.0
phi_deg = 90.0
planes_deg = [0.0, 180.0]
"""


def test_expansion_order_and_radians(tmp_path):
    plan = parse_plan(GOOD, tmp_path / "p.toml")
    assert len(plan) == 6
    p = plan.points
    assert [pt.index for pt in p] == list(range(6))
    assert math.degrees(p[0].theta_i) == pytest.approx(30) and math.degrees(p[0].phi_i) == pytest.approx(90)
    assert [round(math.degrees(pt.theta_o)) for pt in p] == [0, 10, 20, 0, 10, 20]
    assert [round(math.degrees(pt.phi_o)) for pt in p] == [0, 0, 0, 180, 180, 180]


def test_digest_ignores_formatting_but_not_geometry(tmp_path):
    a = parse_plan(GOOD, tmp_path / "a.toml")
    b = parse_plan(GOOD.replace("theta_deg = 30.0", "theta_deg   =   30   # same"), tmp_path / "b.toml")
    c = parse_plan(GOOD.replace("theta_deg = 30.0", "theta_deg = 31.0"), tmp_path / "c.toml")
    assert a.digest == b.digest != c.digest and a.digest.startswith("sha256:")


def test_shipped_plans_load():
    for name in ("quick", "standard"):
        plan = load_plan(REPO / "assets" / "plans" / f"{name}.toml")
        assert len(plan) > 100 and plan.name == name
    assert len(load_plan(REPO / "assets" / "plans" / "standard.toml")) == 41 * 24 * 35


@pytest.mark.parametrize("text, match", [
    ("[plan\nname='x'", "not valid TOML"),
    ("[[incident]]\ntheta_deg = 1.0", r"needs a \[plan\] table"),
    ("[plan]\nname = 'x'", "at least one"),
    (GOOD.replace("theta_deg = 30.0", "theta_deg = 95.0"), r"incident\[0\].theta_deg = 95.0 deg outside \[0, 90\]"),
    (GOOD.replace("theta_deg = 30.0", "theta_deg = 'high'"), "must be a finite number"),
    (GOOD.replace("step = 10.0", "step = 0.0"), "step = 0.0 must be > 0"),
    (GOOD.replace("stop = 20.0", "stop = 100.0"), "stop = 100.0 deg outside"),
    (GOOD.replace("planes_deg = [0.0, 180.0]", "planes_deg = []"), "planes_deg must be a non-empty list"),
    (GOOD.replace("180.0]", "400.0]"), r"planes_deg\[1\] = 400.0 deg outside"),
    (GOOD.replace("theta_o_deg = { start = 0.0, stop = 20.0, step = 10.0 }", ""), "theta_o_deg must be"),
])
def test_bad_plans(text, match, tmp_path):
    with pytest.raises(PlanError, match=match) as e:
        parse_plan(text, tmp_path / "bad.toml")
    assert "bad.toml" in str(e.value)


def test_missing_plan_file(tmp_path):
    with pytest.raises(PlanError, match="no such file"):
        load_plan(tmp_path / "none.toml")


def test_device_settings_are_part_of_the_plan(tmp_path):
    base = parse_plan(GOOD, tmp_path / "a.toml")
    with_settings = parse_plan(GOOD + "\n[device]\nintegration_ms = 200\n", tmp_path / "b.toml")
    assert with_settings.settings == (("integration_ms", 200),) and base.settings == ()
    assert with_settings.digest != base.digest
    with pytest.raises(PlanError, match="must be integers"):
        parse_plan(GOOD + "\n[device]\nintegration_ms = 'long'\n", tmp_path / "c.toml")
