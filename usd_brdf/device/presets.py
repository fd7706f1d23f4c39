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
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from ..errors import UsdBrdfError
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


def load_preset(path: str | os.PathLike) -> Preset:
    from ..models import MODELS

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise PresetError(f"{path}: preset not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise PresetError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"preset", "defects"})
    if unknown or "preset" not in data:
        raise PresetError(f"{path}: expected [preset] and optional [defects] tables, found {sorted(data)}")
    head, defects = data["preset"], data.get("defects", {})
    material = head.get("material")
    if material not in MODELS:
        raise PresetError(f"{path}: [preset] material {material!r} is not a model; known: {', '.join(sorted(MODELS))}")
    known = {f.name for f in fields(Defects)}
    bad = sorted(set(defects) - known)
    if bad:
        raise PresetError(f"{path}: [defects] unknown key(s) {', '.join(bad)}; known: {', '.join(sorted(known))}")
    for key, value in defects.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0:
            raise PresetError(f"{path}: [defects] {key} must be a number >= 0, found {value!r}")
    seed = head.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise PresetError(f"{path}: [preset] seed must be an integer, found {seed!r}")
    return Preset(path.stem, material, str(head.get("description", "")), seed,
                  Defects(**{k: float(v) for k, v in defects.items()}))
