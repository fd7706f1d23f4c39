"""Asset-path containment: every file a material asset depends on lies inside its root.

A material asset is a folder (its *root*, the folder of its root layer) that must be
movable and packageable as a whole. An authored asset path escapes it when it is a
URL (``file:``, ``http:``...), an absolute path, or a relative path whose resolved
real location, symlinks followed, lies outside the root (``../``, a symlink pointing
out). :func:`escapes` walks the root layer and, recursively, every layer it
composes (sublayers, references, payloads), checking each authored asset path:
composition arcs and asset-valued attributes alike. It only reads: layers are
inspected through anonymous copies, so nothing in the layer registry is dirtied.
publish (before packaging), bind (the material it binds) and validate (the tables)
all use these rules.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def authored_problem(authored: str) -> str | None:
    """Why an authored asset path is not a plain relative path, or None if it is one."""
    if URL.match(authored):
        return "is a URL"
    if os.path.isabs(authored):
        return "is absolute"
    return None


def escapes(layer_path: str | os.PathLike, root: str | os.PathLike | None = None) -> list[str]:
    """One message per asset path, in the layer at ``layer_path`` or any layer it composes,
    that is a URL, absolute, unresolvable, or resolves outside ``root`` (default: the
    layer's folder). An empty list means the asset is self-contained."""
    from pxr import Ar, Sdf

    layer_path = Path(layer_path)
    root = Path(root) if root is not None else layer_path.resolve().parent
    root_real = root.resolve()
    problems: list[str] = []
    seen: set[Path] = set()
    todo = [layer_path.resolve()]
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.add(current)
        layer = Sdf.Layer.FindOrOpen(str(current))
        if layer is None:
            problems.append(f"{current}: cannot be opened as a USD layer")
            continue
        for authored in _authored_asset_paths(current):
            where = f"{current}: @{authored}@"
            problem = authored_problem(authored)
            if problem:
                problems.append(f"{where} {problem}; asset paths must be relative to the asset root")
                continue
            anchored = Sdf.ComputeAssetPathRelativeToLayer(layer, authored)
            if not Path(os.path.normpath(anchored)).is_relative_to(root_real) and \
                    not Path(os.path.normpath(anchored)).is_relative_to(root.absolute()):
                problems.append(f"{where} climbs out of the asset root {root_real}")
                continue
            resolved = Ar.GetResolver().Resolve(anchored)
            if resolved and Ar.IsPackageRelativePath(str(resolved)):
                continue        # inside a package that was itself found inside the root
            if not resolved or not Path(str(resolved)).exists():
                problems.append(f"{where} does not resolve to a file")
                continue
            real = Path(str(resolved)).resolve()
            if not real.is_relative_to(root_real):
                problems.append(f"{where} resolves to {real} (symlinks followed), outside the asset root "
                                f"{root_real}")
                continue
            if Sdf.FileFormat.FindByExtension(real.suffix.lstrip(".")) is not None and real.suffix != ".usdz":
                todo.append(real)
    return problems


def _authored_asset_paths(path: Path) -> list[str]:
    """Every asset path authored in the layer at ``path`` (arcs and attribute values), in order."""
    from pxr import Sdf, UsdUtils

    copy = Sdf.Layer.OpenAsAnonymous(str(path))
    found: list[str] = []

    def collect(asset_path: str) -> str:
        if asset_path:
            found.append(asset_path)
        return asset_path

    UsdUtils.ModifyAssetPaths(copy, collect)
    return found


def require_contained(layer_path: str | os.PathLike, root: str | os.PathLike | None = None) -> None:
    """Raise :class:`~usd_brdf.usd.UsdError` with the first of :func:`escapes`'s messages, if any."""
    from . import UsdError

    problems = escapes(layer_path, root)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise UsdError(problems[0] + more)
