"""Output paths that never destroy inputs.

Every command checks its outputs before it writes anything:

- no output may be one of the command's inputs (the same file by any name: symlinks
  and hard links are followed), :func:`refuse_inputs`;
- a folder that a command replaces whole (``compare --out``, ``demo OUT_DIR``) must be
  missing, empty, or one that usd_brdf wrote (it holds :data:`~usd_brdf.atomic.MARKER`),
  must not be a symlink or a file, and must not hold any input, :func:`replaceable_dir`.

A refusal raises :class:`OutputError` (exit 3) with one line naming the path and why;
nothing has been written by then.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from .atomic import MARKER
from .errors import UsdBrdfError


class OutputError(UsdBrdfError):
    """An output path that would overwrite an input or a folder usd_brdf did not write."""


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def refuse_inputs(outputs: Iterable[tuple[str, str | os.PathLike]], inputs: Iterable[str | os.PathLike]) -> None:
    """Raise when an output (``(option, path)`` pairs) is the same file as an input."""
    inputs = [Path(p) for p in inputs if p is not None]
    for option, out in outputs:
        if out is None:
            continue
        for src in inputs:
            if _same_file(Path(out), src):
                raise OutputError(f"{out}: {option} is an input of this command ({src}); "
                                  f"choose another output path")


def replaceable_dir(final: str | os.PathLike, inputs: Iterable[str | os.PathLike] = (),
                    option: str = "--out", legacy: frozenset[str] = frozenset()) -> Path:
    """Check that the folder ``final`` may be replaced whole; return it.

    ``legacy`` names the files a folder of this kind held before folders carried the
    marker: such a folder, holding nothing else, is recognised as ours too.
    """
    final = Path(final)
    if final.is_symlink():
        raise OutputError(f"{final}: {option} is a symlink; refusing to write through it")
    if final.exists() and not final.is_dir():
        raise OutputError(f"{final}: {option} exists and is not a folder; refusing to replace it")
    if final.is_dir():
        names = {entry.name for entry in final.iterdir()}
        ours = MARKER in names or (legacy and names <= legacy)
        if names and not ours:
            raise OutputError(f"{final}: {option} is a folder that usd-brdf did not write (no {MARKER}); "
                              f"refusing to replace it; choose a new or empty folder")
        real = final.resolve()
        for src in inputs:
            if src is not None and Path(src).resolve().is_relative_to(real):
                raise OutputError(f"{final}: {option} holds an input of this command ({src}); "
                                  f"refusing to replace it")
    return final
