"""The incident-light meter: the absolute scale of a reconstructed probe.

A merged bracket is radiance up to one unknown factor (the camera's response is
recovered only up to scale). On set the gaffer also reads an incident-light meter
at the subject, dome facing up; the probe is scaled so that the illuminance it
implies on that plane equals the reading:

    E(n) = sum over lat-long pixels of L(omega) max(0, n . omega) dOmega,

with dOmega = (2 pi / W)(pi / H) cos(latitude) per pixel (W/m^2 when L is W/(m^2 sr);
the same units as the probe, per channel).
"""

from __future__ import annotations

import numpy as np

from . import LightingError
from .mirrorball import latlong_directions

LUMA_REC709 = np.array([0.2126, 0.7152, 0.0722])
UP = (0.0, 1.0, 0.0)                      # UsdLux DomeLight lat-long: +Y is up


def illuminance(probe: np.ndarray, normal=UP) -> np.ndarray:
    """Per-channel irradiance (3,) on a plane facing ``normal`` lit by an (H, W, 3) lat-long probe."""
    h, w = probe.shape[:2]
    dirs = latlong_directions(w, h)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    lat = 0.5 * np.pi - np.pi * (np.arange(h) + 0.5) / h
    d_omega = (2.0 * np.pi / w) * (np.pi / h) * np.cos(lat)[:, None]
    weight = np.maximum(dirs @ n, 0.0) * d_omega
    return np.einsum("hw,hwc->c", weight, np.asarray(probe, dtype=np.float64))


def scale_to_reading(probe: np.ndarray, reading: float, normal=UP) -> tuple[np.ndarray, float]:
    """The probe scaled so that its luminance-weighted illuminance on ``normal`` is ``reading``."""
    implied = float(illuminance(probe, normal) @ LUMA_REC709)
    if not np.isfinite(implied) or implied <= 0.0:
        raise LightingError(f"the probe implies no light on a plane facing {tuple(normal)}: cannot scale it")
    scale = reading / implied
    return probe * np.float32(scale), scale
