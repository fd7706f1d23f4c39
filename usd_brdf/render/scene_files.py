"""What a render may read, checked from the scene's files before the stage is composed.

:func:`check_scene_files` walks the scene's layer stack with
:func:`usd_brdf.usd.layers.walk` (every layer a readable, non-empty regular file, no
layer naming itself or closing a cycle, bounded depth and count, crate arrays and usdz
packages bounded from their headers by :data:`~.scene_meshes.MAX_TRIANGLES`). With
``confine`` (``render --confine DIR``, repeatable; ``approve`` confines to the manifest's
folder), the scene itself and every file it names (layers, payloads, tables, textures,
dome textures) must lie under one of those folders, symlinks followed: anything else
is a :class:`~usd_brdf.errors.SceneError` naming the layer and the path, raised before
that file is opened.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import SceneError
from .scene_meshes import MAX_TRIANGLES

#: Elements an array may hold per allowed triangle (faceVertexIndices: at most 3 per triangle).
ELEMENTS_PER_TRIANGLE = 3


def confine_roots(confine) -> list[Path] | None:
    """The ``--confine`` folders as paths, each checked to be a folder; None when none are given."""
    if not confine:
        return None
    roots = [Path(d) for d in confine]
    for root in roots:
        if not root.is_dir():
            raise SceneError(f"--confine {root}: not a folder")
    return roots


def check_scene_files(scene: str | os.PathLike, confine=None, max_triangles: int = MAX_TRIANGLES):
    """Raise :class:`SceneError` for the first problem of the scene's files (see the module
    docstring): every problem with ``confine``; without, those that make composing unsafe
    (a layer not readable, a cycle, a crate array over the limit). Returns the walk."""
    from ..usd.layers import walk

    roots = confine_roots(confine)
    if not Path(scene).exists():
        raise SceneError(f"{scene}: not found")
    result = walk(scene, roots, error=SceneError, max_elements=ELEMENTS_PER_TRIANGLE * max_triangles,
                  root_word="--confine folders")
    problems = result.problems if roots is not None else result.layer_problems
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise SceneError(problems[0].line() + more)
    return result
