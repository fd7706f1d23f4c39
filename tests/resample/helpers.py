"""Simulated scans for the resampling tests: the device simulator's readings, cleaned."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_brdf.device.plan import parse_plan
from usd_brdf.device.simulator import Defects, simulate_raw
from usd_brdf.edit.outliers import detect_outliers
from usd_brdf.raw import Flag
from tests.conftest import plan_text

PLANES_10 = [float(p) for p in range(0, 360, 10)]


def scan_plan(incidents, step: float = 2.5, stop: float = 85.0, planes=PLANES_10):
    """A plan with ``incidents`` = [(theta_deg, phi_deg)], every plane of ``planes``."""
    text = plan_text([(t, p, planes) for t, p in incidents], step=step, stop=stop)
    return parse_plan(text, Path("test.toml"))


def cleaned_scan(material: str, incidents, seed: int = 1, defects: Defects | None = None, **plan):
    """(RawSamples with automatic outliers flagged, truth) for ``material``."""
    raw, truth = simulate_raw(material, scan_plan(incidents, **plan).points, seed=seed, defects=defects)
    hit = detect_outliers(raw)
    return raw.with_flags(raw.flags | np.where(hit, int(Flag.AUTO_OUTLIER), 0).astype(np.uint32)), truth


# Three rings (the pole, 30 and 60 deg) of four azimuths: 9 incident directions, ~11 k samples.
SMALL_INCIDENTS = [(0.0, 0.0)] + [(t, p) for t in (30.0, 60.0) for p in (0.0, 90.0, 180.0, 270.0)]
SMALL_GRID = "theta_i=0:60:30,phi_i=0:360:90,theta_o=0:89:1,phi_o=0:360:2"
