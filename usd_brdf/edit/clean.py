"""The clean stage: a raw file's outliers flagged (automatic and by an edit list), never deleted.

:func:`clean_file` writes the cleaned ``.npz`` and the edit list it applied
(``CLEAN.edits.json`` beside it) together, through one commit record
(:func:`usd_brdf.atomic.write_files_atomic`): both appear, or neither.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_files_atomic
from ..outputs import refuse_inputs
from ..raw import Flag, read_raw_npz
from ..raw.samples import MAX_SAMPLES, raw_npz_bytes
from .edits import EditList, apply_edits, edits_bytes, read_edits


@dataclass(frozen=True)
class Cleaned:
    """What :func:`clean_file` wrote."""

    out: Path
    edits_path: Path
    samples: int
    auto_outliers: int
    manual_excluded: int
    not_used: int        # samples any flag keeps out of resampling

    def summary(self) -> str:
        return (f"wrote {self.out}: {self.samples} samples, {self.auto_outliers} automatic outliers, "
                f"{self.manual_excluded} excluded by hand, {self.not_used} not used for resampling; "
                f"edits in {self.edits_path}")


def edits_path_for(out: str | os.PathLike) -> Path:
    """The edit list written beside a cleaned file: ``CLEAN.edits.json``."""
    out = Path(out)
    return out.with_name(out.stem + ".edits.json")


def clean_file(raw: str | os.PathLike, out: str | os.PathLike, edits: str | os.PathLike | None = None,
               auto: bool = True, author: str | None = None, max_samples: int = MAX_SAMPLES) -> Cleaned:
    """Flag ``raw``'s outliers into ``out`` (and its edit list); see the module docstring.

    ``edits`` is a manual edit list applied after the automatic detection (which is put
    first unless ``auto`` is False or the list already holds one).
    """
    out = Path(out)
    edits_out = edits_path_for(out)
    refuse_inputs([("--out", out), ("the edit list written beside --out", edits_out)], [raw, edits])
    samples = read_raw_npz(raw, max_samples=max_samples)
    manual = read_edits(edits) if edits else EditList()
    ops = EditList(list(manual.operations))
    if auto and not ops.has_auto():
        ops = EditList(EditList().add_auto(author=author).operations + ops.operations)
    cleaned = apply_edits(samples, ops, source=str(edits or "edit list"))
    write_files_atomic({out: raw_npz_bytes(cleaned), edits_out: edits_bytes(ops)})  # both or neither
    e = cleaned.provenance["edits"]
    return Cleaned(out, edits_out, len(cleaned), e["auto_outliers"], e["manual_excluded"],
                   int(np.count_nonzero(cleaned.flags & Flag.excluded())))
