"""Simulator material presets: a named sample on the simulated instrument.

A preset (``assets/materials/<name>.toml``) says which ground-truth model of
:mod:`usd_brdf.models` the simulator measures and with which device defects::

    [preset]
    material = "silk_lining"          # a model name
    description = "..."
    seed = 0

    [defects]                         # optional; the Defects defaults otherwise
    noise = 0.01                      # relative measurement noise
    outlier_rate = 0.002
    blind_spot_deg = 5.0
    saturation = 50.0                 # f cos(theta_i), 1/sr
    jitter_deg = 0.03                 # positioning jitter of both arms, one standard deviation

``usd-brdf device simulate --preset FILE`` serves it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from pathlib import Path

from ..errors import UsdBrdfError
from ..readers import finite_number, read_toml
from .simulator import Defects


class PresetError(UsdBrdfError):
    """A preset file cannot be read as a simulator preset."""


@dataclass(frozen=True)
class Preset:
    name: str
    material: str
    description: str
    seed: int
    defects: Defects


#: The largest preset file read, in bytes (1 MiB); ``max_bytes`` raises it.
MAX_PRESET_BYTES = 1 << 20
#: Defects that are fractions (of the value, of the samples) must lie in [0, 1].
FRACTIONS = ("noise", "outlier_rate")
#: Angles (degrees) must lie in [0, 90].
ANGLES_DEG = ("blind_spot_deg", "jitter_deg")
#: The largest seed: numpy takes any integer >= 0; this keeps it a 64-bit one.
MAX_SEED = (1 << 64) - 1


def load_preset(path: str | os.PathLike, max_bytes: int = MAX_PRESET_BYTES) -> Preset:
    """Read and check a preset (a regular UTF-8 TOML file of at most ``max_bytes``)."""
    from ..models import MODELS

    path = Path(path)
    data = read_toml(path, "preset", PresetError, max_bytes)
    unknown = sorted(set(data) - {"preset", "defects"})
    if unknown or not isinstance(data.get("preset"), dict) or not isinstance(data.get("defects", {}), dict):
        raise PresetError(f"{path}: expected [preset] and optional [defects] tables, found {sorted(data)}")
    head, defects = data["preset"], data.get("defects", {})
    material = head.get("material")
    if not isinstance(material, str) or material not in MODELS:
        raise PresetError(f"{path}: [preset] material {str(material)[:60]!r} is not a model; "
                          f"known: {', '.join(sorted(MODELS))}")
    _check_defects(path, defects)
    seed = head.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed <= MAX_SEED:
        raise PresetError(f"{path}: [preset] seed must be an integer in [0, 2^64), found {str(seed)[:40]}")
    description = head.get("description", "")
    if not isinstance(description, str):
        raise PresetError(f"{path}: [preset] description must be a string")
    return Preset(path.stem, material, description, seed, Defects(**{k: float(v) for k, v in defects.items()}))


def _check_defects(path: Path, defects: dict) -> None:
    known = {f.name for f in fields(Defects)}
    bad = sorted(set(defects) - known)
    if bad:
        raise PresetError(f"{path}: [defects] unknown key(s) {', '.join(bad)}; known: {', '.join(sorted(known))}")
    for key, value in defects.items():
        if not finite_number(value) or value < 0:
            raise PresetError(f"{path}: [defects] {key} must be a number >= 0, found {str(value)[:40]}")
        hi = 1.0 if key in FRACTIONS else 90.0 if key in ANGLES_DEG else None
        if hi is not None and value > hi:
            raise PresetError(f"{path}: [defects] {key} must lie in [0, {hi:g}], found {value}")
