"""The non-destructive edit list: ordered operations that set sample flags.

JSON file::

    {"formatVersion": 1, "operations": [
      {"op": "auto-outliers", "method": "loo-local-fit", "params": {...},
       "author": "ana", "time": "2026-12-14T18:00:00+00:00", "reason": "default cleaning"},
      {"op": "exclude", "ids": [812, 813], "author": "ana", "time": "...", "reason": "sample holder in view"},
      {"op": "include", "ids": [977], "author": "ana", "time": "...", "reason": "real glint, not a spike"}
    ]}

Applying a list starts from the raw flags with the edit bits (AUTO_OUTLIER,
MANUAL_EXCLUDED) cleared, then runs the operations in order: ``auto-outliers`` sets
AUTO_OUTLIER where :func:`detect_outliers` finds them (excluded samples are not used
as neighbours), ``exclude`` sets MANUAL_EXCLUDED on the ids, ``include`` clears both
bits on the ids. Values are never touched and no sample is ever removed.
"""

from __future__ import annotations

import datetime
import getpass
import hashlib
import json
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import write_bytes_atomic
from ..errors import UsdBrdfError
from ..raw import Flag, RawSamples
from ..readers import finite_number, read_json
from .outliers import OutlierParams, detect_outliers

FORMAT_VERSION = 1
METHOD = "loo-local-fit"
OPS = ("auto-outliers", "exclude", "include")
EDIT_BITS = int(Flag.AUTO_OUTLIER | Flag.MANUAL_EXCLUDED)
#: The largest edit list read, in bytes (64 MiB: about 8 M ids); ``max_bytes`` raises it.
MAX_EDITS_BYTES = 1 << 26
#: The deepest JSON nesting accepted (an edit list needs 4).
MAX_DEPTH = 16
MAX_ID = (1 << 63) - 1


class EditError(UsdBrdfError):
    """An edit list that cannot be read or applied."""


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


@dataclass
class EditList:
    operations: list[dict[str, Any]] = field(default_factory=list)

    def add(self, op: str, reason: str, author: str | None = None, **fields) -> "EditList":
        self.operations.append({"op": op, **fields, "author": author or getpass.getuser(),
                                "time": _now(), "reason": reason})
        return self

    def add_auto(self, params: OutlierParams = OutlierParams(), reason: str = "automatic outlier detection",
                 author: str | None = None) -> "EditList":
        return self.add("auto-outliers", reason, author, method=METHOD, params=params.to_json())

    def has_auto(self) -> bool:
        return any(o["op"] == "auto-outliers" for o in self.operations)

    def to_json(self) -> dict[str, Any]:
        return {"formatVersion": FORMAT_VERSION, "operations": self.operations}

    def digest(self) -> str:
        text = json.dumps(self.to_json(), sort_keys=True, separators=(",", ":"))
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def read_edits(path: str | os.PathLike, max_bytes: int = MAX_EDITS_BYTES) -> EditList:
    """Read and validate an edit list JSON file (a regular file of at most ``max_bytes``)."""
    path = Path(path)
    doc = read_json(path, "edit list", EditError, max_bytes, max_depth=MAX_DEPTH)
    if not isinstance(doc, dict) or doc.get("formatVersion") != FORMAT_VERSION:
        found = doc.get("formatVersion") if isinstance(doc, dict) else type(doc).__name__
        raise EditError(f"{path}: formatVersion expected {FORMAT_VERSION}, found {found}")
    ops = doc.get("operations")
    if not isinstance(ops, list):
        raise EditError(f"{path}: operations must be a list")
    for k, op in enumerate(ops):
        _check_op(path, k, op)
    return EditList(ops)


def _check_op(path: Path, k: int, op: Any) -> None:
    where = f"{path}: operations[{k}]"
    if not isinstance(op, dict) or op.get("op") not in OPS:
        found = op.get("op") if isinstance(op, dict) else op
        raise EditError(f"{where}: op must be one of {', '.join(OPS)}, found {str(found)[:60]!r}")
    for key in ("author", "time", "reason"):
        if not isinstance(op.get(key), str):
            raise EditError(f"{where}: {key} must be a string")
    if op["op"] in ("exclude", "include"):
        ids = op.get("ids")
        if not isinstance(ids, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids):
            raise EditError(f"{where}: ids must be a list of integers")
        big = [i for i in ids if not -MAX_ID <= i <= MAX_ID]
        if big:
            raise EditError(f"{where}: ids: {big[0]} does not fit in int64")
    else:
        if op.get("method") != METHOD:
            raise EditError(f"{where}: method expected {METHOD!r}, found {str(op.get('method'))[:60]!r}")
        _check_params(where, op.get("params", {}))


def _check_params(where: str, params: Any) -> None:
    """``params`` of an auto-outliers operation: known keys, each a finite number > 0."""
    known = [f.name for f in fields(OutlierParams)]
    if not isinstance(params, dict):
        raise EditError(f"{where}: params must be an object with {', '.join(known)}")
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise EditError(f"{where}: params: unknown key(s) {', '.join(unknown)}; known: {', '.join(known)}")
    for key, value in params.items():
        if not finite_number(value) or value <= 0:
            raise EditError(f"{where}: params.{key} must be a finite number > 0, found {value!r}")


def edits_bytes(edits: EditList) -> bytes:
    """The content of the edit list file of ``edits``."""
    return (json.dumps(edits.to_json(), indent=2) + "\n").encode()


def write_edits(edits: EditList, path: str | os.PathLike) -> None:
    write_bytes_atomic(path, edits_bytes(edits))


def apply_edits(samples: RawSamples, edits: EditList, source: str = "edit list") -> RawSamples:
    """Samples with flags set by ``edits`` (see the module docstring); values untouched."""
    flags = samples.flags & ~np.uint32(EDIT_BITS)
    position = {int(i): k for k, i in enumerate(samples.ids)}
    counts = []
    for k, op in enumerate(edits.operations):
        if op["op"] == "auto-outliers":
            view = samples.with_flags(flags)
            hit = detect_outliers(view, OutlierParams(**op.get("params", {})),
                                  exclude=(flags & int(Flag.MANUAL_EXCLUDED)) != 0)
            flags = flags | np.where(hit, int(Flag.AUTO_OUTLIER), 0).astype(np.uint32)
            counts.append(int(hit.sum()))
            continue
        unknown = [i for i in op["ids"] if i not in position]
        if unknown:
            raise EditError(f"{source}: operations[{k}] ({op['op']}): ids {unknown[:10]} not in the samples")
        rows = np.array([position[i] for i in op["ids"]], dtype=np.int64)
        if op["op"] == "exclude":
            flags[rows] |= np.uint32(Flag.MANUAL_EXCLUDED)
        else:
            flags[rows] &= ~np.uint32(EDIT_BITS)
        counts.append(len(rows))
    provenance = dict(samples.provenance, edits={
        "digest": edits.digest(), "operations": len(edits.operations), "affected": counts,
        "auto_outliers": int(np.count_nonzero(flags & int(Flag.AUTO_OUTLIER))),
        "manual_excluded": int(np.count_nonzero(flags & int(Flag.MANUAL_EXCLUDED)))})
    return samples.with_flags(flags, provenance)
