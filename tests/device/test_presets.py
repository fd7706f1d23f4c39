"""Simulator material presets: the shipped ones load; bad ones fail with the file named; a
preset's model, seed and every defect (noise, outliers, blind spot, saturation, jitter)
reach the device the command line serves."""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usd_brdf.device.driver import DeviceError
from usd_brdf.device.presets import PresetError, load_preset
from usd_brdf.device.protocol import Command, ErrorCode, fmt_angle
from usd_brdf.device.simulator import SimulatedDevice
from usd_brdf.models import MODELS
from tests.conftest import REPO

SHIPPED = sorted((REPO / "assets" / "materials").glob("*.toml"))


def test_the_three_fabrics_are_shipped():
    assert [p.stem for p in SHIPPED] == ["cotton_shirt", "silk_lining", "wool_suit"]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_a_shipped_preset_names_a_model_and_its_defects(path):
    preset = load_preset(path)
    assert preset.material in MODELS and preset.material == path.stem
    assert 0 < preset.defects.noise < 0.05 and preset.defects.blind_spot_deg > 0


@pytest.mark.parametrize("text, message", [
    ("[preset]\nmaterial = 'velvet'\n", "not a model"),
    ("[preset]\nmaterial = 'silk_lining'\n[defects]\nnoise = -1\n", "noise must be a number >= 0"),
    ("[preset]\nmaterial = 'silk_lining'\n[defects]\nglare = 1\n", "unknown key"),
    ("[defects]\nnoise = 0.1\n", "expected \\[preset\\]"),
    ("[preset\n", "not valid TOML"),
])
def test_a_bad_preset_names_the_file_and_the_problem(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(PresetError, match=message) as info:
        load_preset(path)
    assert str(path) in str(info.value)


# --- a preset's defects reach the served device ----------------------------------------

#: Geometries (degrees: theta_i, phi_i, theta_o, phi_o) at least 18 deg from retro-reflection.
GEOMETRIES = [(ti, 0.0, to, po) for ti in (10.0, 30.0, 50.0, 70.0) for to in (15.0, 35.0, 55.0)
              for po in (90.0, 180.0, 270.0)]
#: Every defect away from its default (and from every shipped preset's).
DISTINCT = """[preset]
material = "wool_suit"
seed = 7

[defects]
noise = 0.037
outlier_rate = 0.4
blind_spot_deg = 12.0
saturation = 0.02
jitter_deg = 0.4
"""


@contextlib.contextmanager
def _served(preset: Path, truth: Path | None = None):
    """A driver connected to ``usd-brdf device simulate --preset PRESET`` (run as a process)."""
    from usd_brdf.device.driver import Reflectometer

    argv = [sys.executable, "-m", "usd_brdf.cli", "device", "simulate", "--preset", str(preset),
            "--listen", "127.0.0.1:0"] + (["--truth", str(truth)] if truth else [])
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    try:
        device = Reflectometer(proc.stdout.readline().strip())
        try:
            device.home()
            yield device
        finally:
            device.close()
    finally:
        proc.terminate()
        proc.wait(5)
        proc.stdout.close()


def _measure(device, geometry):
    """Move both arms (degrees) and read: the reached positions and the measurement."""
    ti, pi, to, po = (math.radians(x) for x in geometry)
    return device.move_source(ti, pi), device.move_detector(to, po), device.measure()


def _local_reading(local: SimulatedDevice, geometry) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """What an in-process device with the preset's settings reads at ``geometry``: values and sigma."""
    args = [fmt_angle(math.degrees(math.radians(x))) for x in geometry]
    for seq, verb, arm in ((1, "SRC", args[:2]), (2, "DET", args[2:])):
        assert local.handle(Command(seq, verb, tuple(arm))).ok
    kv = dict(f.split("=", 1) for f in local.handle(Command(3, "MEAS")).fields)
    return tuple(float(x) for x in kv["v"].split(",")), tuple(float(x) for x in kv["s"].split(","))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_a_shipped_preset_s_model_seed_and_defects_reach_the_served_device(path):
    preset = load_preset(path)
    local = SimulatedDevice(preset.material, preset.seed, preset.defects)
    local.handle(Command(0, "HOME"))
    with _served(path) as device:
        assert f"sim-{preset.material}-{preset.seed}" in str(device.identify())
        for geometry in GEOMETRIES:
            _, _, m = _measure(device, geometry)
            # Readings are a deterministic function of the material, seed, defects and geometry.
            assert (m.values, m.sigma) == _local_reading(local, geometry)
            assert np.allclose((np.array(m.sigma) - 1e-6) / np.abs(m.values), preset.defects.noise, rtol=1e-6)
        edge = preset.defects.blind_spot_deg
        _measure(device, (40.0, 0.0, 40.0 + edge + 1.0, 0.0))                  # just outside: a reading
        with pytest.raises(DeviceError) as info:
            _measure(device, (40.0, 0.0, 40.0 + edge - 1.0, 0.0))              # just inside: refused
        assert info.value.code == ErrorCode.BLIND_SPOT


def test_every_defect_of_a_preset_reaches_the_served_device(tmp_path):
    path, truth = tmp_path / "distinct.toml", tmp_path / "truth.jsonl"
    path.write_text(DISTINCT)
    preset = load_preset(path)
    with _served(path, truth) as device:
        assert "sim-wool_suit-7" in str(device.identify())
        offsets, readings = [], []
        for geometry in GEOMETRIES:
            src, det, m = _measure(device, geometry)
            offsets += [math.degrees(src[0]) - geometry[0], math.degrees(det[0]) - geometry[2]]
            readings.append(m)
        _measure(device, (40.0, 0.0, 55.0, 0.0))                               # 15 deg apart: a reading
        with pytest.raises(DeviceError) as info:
            _measure(device, (40.0, 0.0, 48.0, 0.0))                           # inside the 12 deg blind spot
        assert info.value.code == ErrorCode.BLIND_SPOT
    records = [json.loads(line) for line in truth.read_text().splitlines()]
    assert len(records) == len(readings) + 1                                            # and the one at 15 deg
    assert np.std(offsets) == pytest.approx(preset.defects.jitter_deg, rel=0.3)       # 72 draws of N(0, 0.4 deg)
    sigma_over_v = [(s - 1e-6) / abs(v) for m in readings for v, s in zip(m.values, m.sigma) if v]
    assert np.allclose(sigma_over_v, preset.defects.noise, rtol=1e-6)
    outliers = sum(r["outlier"] is not None for r in records)
    assert 0.2 * len(records) < outliers < 0.6 * len(records)                           # rate 0.4 of 37
    full_scale = [preset.defects.saturation / math.cos(m.theta_i) for m in readings]
    assert any(m.saturated for m in readings)
    assert all(max(m.values) <= fs * (1 + 1e-12) for m, fs in zip(readings, full_scale))
