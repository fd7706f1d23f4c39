"""Shared test fixtures: paths to the real data, seeded generators, hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

# Compiled kernels make the first call slow; CI runs are derandomised (reproducible).
settings.register_profile("dev", deadline=None, max_examples=200)
settings.register_profile("ci", deadline=None, max_examples=200, derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
MBSDF_DIR = SHARED_DATA / "mbsdf"
SHIPPED_PROBE = REPO / "assets" / "hdri" / "courtyard.exr"     # the CC0 probe the repository ships


def shared_file(*parts: str) -> Path:
    """A file of the real test data beside the repository (../shared/data); the test skips,
    saying so, where that folder is not provided (CI provides it)."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.is_file():
        pytest.skip(f"{path} not found: the real test data (CC0 probes, measured BSDFs) lives in "
                    f"{SHARED_DATA}, beside the repository")
    return path


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def mbsdf_files() -> list[Path]:
    files = sorted(MBSDF_DIR.glob("*.mbsdf"))
    if not files:
        pytest.skip(f"real .mbsdf data not found in {MBSDF_DIR}")
    return files


def hemisphere(rng: np.random.Generator, n: int, min_cos: float = 0.0) -> np.ndarray:
    """Directions uniform over the upper hemisphere with cos(theta) > min_cos, (n, 3)."""
    out = np.empty((0, 3))
    while len(out) < n:
        v = rng.normal(size=(2 * n, 3))
        v[:, 2] = np.abs(v[:, 2])
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        out = np.concatenate([out, v[v[:, 2] > min_cos]])
    return out[:n]


def plan_text(incidents, step: float, stop: float = 80.0, name: str = "test") -> str:
    """A scan plan TOML: ``incidents`` is a list of (theta_deg, phi_deg, planes_deg)."""
    rows = ["[plan]", f'name = "{name}"', f"theta_o_deg = {{ start = 0.0, stop = {stop}, step = {step} }}", ""]
    for theta, phi, planes in incidents:
        rows += ["[[incident]]", f"theta_deg = {float(theta)}", f"phi_deg = {float(phi)}",
                 "planes_deg = [" + ", ".join(f"{float(p)}" for p in planes) + "]", ""]
    return "\n".join(rows)


def run_cli(capsys, *argv):
    """``usd-brdf argv...`` in-process: (exit code, stdout, stderr)."""
    from usd_brdf.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err
