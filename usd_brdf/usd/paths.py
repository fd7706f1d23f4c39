"""Asset-path containment: every file a material asset depends on lies inside its root.

A material asset is a folder (its *root*, the folder of its root layer) that must be
movable and packageable as a whole. An authored asset path escapes it when it is a
URL (``file:``, ``http:``...), an absolute path, or a relative path whose resolved
real location, symlinks followed, lies outside the root (``../``, a symlink pointing
out). :func:`escapes` walks the root layer and, recursively, every layer it
composes (sublayers, references, payloads), checking each authored asset path:
composition arcs and asset-valued attributes alike, with :func:`usd_brdf.usd.layers.walk`:
layers are read from their files into anonymous layers, checked before they are opened,
and nothing is composed.
publish (before packaging), bind (the material it binds) and validate (the tables)
all use these rules.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from .layers import URL, walk

_VERSION_FOLDER = re.compile(r"^v\d{3,}$")


def authored_problem(authored: str) -> str | None:
    """Why an authored asset path is not a plain relative path, or None if it is one."""
    if URL.match(authored):
        return "is a URL"
    if os.path.isabs(authored):
        return "is absolute"
    return None


def asset_root(layer_path: str | os.PathLike) -> Path:
    """The folder of the asset a layer belongs to: for a layer of a published version
    (``NAME/vNNN/*.usda`` beside the asset's root layer ``NAME/NAME.usda``) the asset's
    folder ``NAME``, whose ``tables`` and ``shaders`` its versions share; else the layer's folder."""
    folder = Path(os.path.abspath(layer_path)).parent
    if _VERSION_FOLDER.match(folder.name) and (folder.parent / f"{folder.parent.name}.usda").is_file():
        return folder.parent
    return folder


def inside_asset(authored: str, layer_path: str | os.PathLike) -> bool:
    """Whether the relative path ``authored``, anchored at the layer's folder, stays inside
    :func:`asset_root` once normalised (``..`` may climb to the asset root, never out of it)."""
    root = asset_root(layer_path)
    where = Path(os.path.normpath(Path(os.path.abspath(layer_path)).parent / authored))
    return where.is_relative_to(root)


def escapes(layer_path: str | os.PathLike, root: str | os.PathLike | None = None) -> list[str]:
    """One message per asset path, in the layer at ``layer_path`` or any layer it composes,
    that is a URL, absolute, unresolvable, not a regular file, resolves outside ``root``
    (default: the layer's folder), or closes a cycle of layers; layers are read from their
    files (:func:`usd_brdf.usd.layers.walk`), nothing is composed and nothing outside the
    root is opened. An empty list means the asset is self-contained."""
    layer_path = Path(layer_path)
    root = Path(root) if root is not None else asset_root(layer_path).resolve()
    return [p.line() for p in walk(layer_path, [root], relative_only=True).problems]


def require_contained(layer_path: str | os.PathLike, root: str | os.PathLike | None = None) -> None:
    """Raise :class:`~usd_brdf.usd.UsdError` with the first of :func:`escapes`'s messages, if any."""
    from . import UsdError

    problems = escapes(layer_path, root)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise UsdError(problems[0] + more)
