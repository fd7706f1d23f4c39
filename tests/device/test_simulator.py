"""The simulated instrument: its commands, defects and determinism (no link involved)."""

from __future__ import annotations

import json

import numpy as np

from usd_brdf.device.protocol import Command, ErrorCode
from usd_brdf.device.simulator import Defects, Link, SimulatedDevice


def run(dev, *cmds):
    return [dev.handle(Command(k + 1, verb, tuple(args))) for k, (verb, *args) in enumerate(cmds)]


def test_must_home_before_moving_or_measuring():
    dev = SimulatedDevice("lambert")
    r = run(dev, ("SRC", "10", "0"), ("MEAS",), ("HOME",), ("SRC", "10", "0"))
    assert [x.code for x in r[:2]] == [ErrorCode.NOT_HOMED] * 2 and r[2].ok and r[3].ok


def test_range_and_argument_errors():
    dev = SimulatedDevice("lambert")
    r = run(dev, ("HOME",), ("SRC", "91", "0"), ("DET", "abc", "0"), ("DET", "10"), ("FLY",),
            ("SET", "integration_ms", "0"), ("SET", "gain", "2"), ("SET", "averages", "8"))
    assert [x.code for x in r[1:7]] == [ErrorCode.OUT_OF_RANGE, ErrorCode.BAD_ARGUMENT, ErrorCode.BAD_ARGUMENT,
                                        ErrorCode.UNKNOWN_COMMAND, ErrorCode.OUT_OF_RANGE, ErrorCode.BAD_ARGUMENT]
    assert r[7].ok and dev.settings["averages"] == 8


def test_blind_spot_near_retro_reflection():
    dev = SimulatedDevice("lambert", defects=Defects(blind_spot_deg=5.0))
    r = run(dev, ("HOME",), ("SRC", "40", "0"), ("DET", "42", "1"), ("MEAS",), ("DET", "40", "180"), ("MEAS",))
    assert r[3].code == ErrorCode.BLIND_SPOT and r[5].ok


def test_readings_are_deterministic_per_geometry_and_noisy_across_geometry(tmp_path):
    truth = open(tmp_path / "t.jsonl", "w")
    a = SimulatedDevice("lambert", seed=4, defects=Defects(noise=0.01, outlier_rate=0.0), truth=truth)
    b = SimulatedDevice("lambert", seed=4, defects=Defects(noise=0.01, outlier_rate=0.0))
    cmds = [("HOME",), ("SRC", "20", "0"), ("DET", "30", "90"), ("MEAS",), ("MEAS",)]
    ra, rb = run(a, *cmds), run(b, *cmds)
    va = [x for x in ra[3].fields if x.startswith("v=")]
    assert va == [x for x in ra[4].fields if x.startswith("v=")] == [x for x in rb[3].fields if x.startswith("v=")]
    values = []
    for k in range(200):
        r = run(a, ("DET", str(30 + k * 0.1), "90"), ("MEAS",))[1]
        values.append(float(dict(f.split("=") for f in r.fields)["v"].split(",")[0]))
    rel = np.array(values) / (0.5 / np.pi) - 1.0
    assert 0.005 < rel.std() < 0.02  # the configured 1% noise
    truth.close()
    rec = [json.loads(x) for x in open(tmp_path / "t.jsonl")]
    assert rec[0]["commanded"] == [20.0, 0.0, 30.0, 90.0] and len(rec) == 202


def test_outliers_at_the_configured_rate():
    dev = SimulatedDevice("lambert", seed=1, defects=Defects(noise=0.0, outlier_rate=0.1))
    run(dev, ("HOME",), ("SRC", "20", "0"))
    kinds = []
    for k in range(2000):
        dev.handle(Command(1, "DET", (f"{10 + (k % 700) * 0.1:.1f}", f"{(k // 700) * 60 + 90}")))
        values, _, kind, _ = dev._reading(*_dirs(dev))
        kinds.append(kind)
    rate = np.mean([k is not None for k in kinds])
    assert 0.07 < rate < 0.13 and {"spike", "dropout"} <= set(kinds)


def _dirs(dev):
    from usd_brdf.frames import spherical_to_direction

    s, d = dev._reached("source"), dev._reached("detector")
    return (spherical_to_direction(np.radians(s[0]), np.radians(s[1])),
            spherical_to_direction(np.radians(d[0]), np.radians(d[1])))


def test_link_faults_happen_at_the_configured_rate():
    dev = SimulatedDevice("lambert")
    link = Link(dev, fault_rate=0.2, seed=3, stall_s=0.0)
    line = Command(1, "IDN").encode()
    outs = [link.respond(line)[0] for _ in range(1000)]
    bad = sum(o != outs[0] for o in outs) if outs[0] else None
    assert bad is not None and 100 < bad < 300
    assert dev.boot > 1  # some faults were resets
