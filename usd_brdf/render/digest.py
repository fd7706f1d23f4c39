"""The content digest of a scene: what the render cache, resume checks and EXR headers name it by."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from ..usd import register


def scene_digest(path: str | os.PathLike) -> str:
    """sha256 of the flattened stage and of every table and texture file it uses."""
    register()                   # before any stage opens in this process
    from pxr import Sdf, Usd, UsdUtils

    stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    h = hashlib.sha256(stage.Flatten().ExportToString().encode())
    _, assets, _ = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(path)))
    for asset in sorted(set(assets)):
        if Path(asset).is_file():
            h.update(Path(asset).read_bytes())
    return h.hexdigest()
