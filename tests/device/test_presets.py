"""Simulator material presets: the shipped ones load and serve; bad ones fail with the file named."""

from __future__ import annotations

import subprocess
import sys

import pytest

from usd_brdf.device.presets import PresetError, load_preset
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


def test_the_simulator_serves_a_preset():
    from usd_brdf.device.driver import Reflectometer

    proc = subprocess.Popen([sys.executable, "-m", "usd_brdf.cli", "device", "simulate", "--preset",
                             str(REPO / "assets" / "materials" / "silk_lining.toml"), "--listen", "127.0.0.1:0"],
                            stdout=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().strip()
        device = Reflectometer(url)
        try:
            assert "sim-silk_lining-0" in str(device.identify())
        finally:
            device.close()
    finally:
        proc.terminate()
        proc.wait(5)
        proc.stdout.close()
