"""The incident-light meter: the absolute scale (and white balance) of a reconstructed probe.

A merged bracket is radiance up to one unknown factor (the camera's response is
recovered only up to scale, per channel, so small errors in its shape also tint the
probe). On set the gaffer also reads a meter at the subject, dome facing up; the
probe is scaled so that the illuminance it implies on that plane equals the reading.
An illuminance meter gives one number (the luminance-weighted irradiance); a colour
meter gives the irradiance per channel, and the probe is then scaled per channel:

    E(n) = sum over lat-long pixels of L(omega) max(0, n . omega) dOmega,

with dOmega the pixel's solid angle (:func:`usd_brdf.latlong.solid_angles`; W/m^2 when
L is W/(m^2 sr); the same units as the probe, per channel).
"""

from __future__ import annotations

import numpy as np

from ..color.luminance import LUMA_REC709
from ..latlong import directions as latlong_directions
from ..latlong import solid_angles
from . import LightingError
UP = (0.0, 1.0, 0.0)                      # UsdLux DomeLight lat-long: +Y is up


def illuminance(probe: np.ndarray, normal=UP) -> np.ndarray:
    """Per-channel irradiance (3,) on a plane facing ``normal`` lit by an (H, W, 3) lat-long probe."""
    h, w = probe.shape[:2]
    dirs = latlong_directions(w, h)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    d_omega = solid_angles(w, h)
    weight = np.maximum(dirs @ n, 0.0) * d_omega
    return np.einsum("hw,hwc->c", weight, np.asarray(probe, dtype=np.float64))


def scale_to_reading(probe: np.ndarray, reading, normal=UP) -> tuple[np.ndarray, np.ndarray]:
    """The probe scaled to a meter ``reading`` on a plane facing ``normal``, and the scale.

    A scalar reading is an illuminance (Rec.709 luminance weights; one scale for all
    channels); a 3-vector is a colour meter's per-channel irradiance in the probe's
    colour space (one scale per channel).
    """
    reading = np.asarray(reading, dtype=np.float64)
    per_channel = illuminance(probe, normal)
    implied = per_channel if reading.shape == (3,) else np.asarray(per_channel @ LUMA_REC709)
    if reading.shape not in ((), (3,)):
        raise LightingError(f"a meter reading is one illuminance or 3 channel irradiances, found {reading.shape}")
    if not np.all(np.isfinite(implied)) or np.any(implied <= 0.0):
        raise LightingError(f"the probe implies no light on a plane facing {tuple(normal)}: cannot scale it")
    scale = reading / implied
    return probe * scale.astype(np.float32), scale
