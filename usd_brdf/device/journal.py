"""The acquisition journal: an append-only record of every sample, durable before the next command.

One line per record, ``<json>*<CRC-32 hex>\\n`` (:mod:`.framing`), fsynced before the
driver sends the next command. The first record is the header (plan digest, device,
start time); then ``sample`` and ``missing`` records, one per plan point. On resume, a torn last
line (a crash mid-write) is cut off; a bad line anywhere else means the file was
damaged, and the journal is refused. After a failed write or fsync the journal
refuses every further record: nothing is accepted that might not be on disk.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from ..errors import UsdBrdfError
from .framing import FrameError, frame_body, frame_text


class JournalError(UsdBrdfError):
    """A journal that does not match the scan, or is damaged."""


class JournalWriteError(UsdBrdfError):
    """A record could not be made durable (write or fsync failed)."""


def _line(record: dict[str, Any]) -> bytes:
    return frame_text(json.dumps(record, separators=(",", ":"), sort_keys=True)).encode()


def _parse(raw: bytes) -> dict[str, Any] | None:
    """The record in one line, or None when its framing or CRC is bad."""
    if not raw.endswith(b"\n"):
        return None
    try:
        return json.loads(frame_body(raw[:-1].decode("utf-8", "replace")))
    except (FrameError, json.JSONDecodeError):
        return None


class Journal:
    """Open with :meth:`create` (new scan) or :meth:`resume` (continue one)."""

    def __init__(self, path: Path, header: dict[str, Any], records: list[dict[str, Any]]):
        self.path = path
        self.header = header
        self.records = records
        self.failed: str | None = None
        self.write_s = 0.0  # wall time spent appending and fsyncing
        self._f = open(path, "ab")

    @classmethod
    def create(cls, path: str | os.PathLike, header: dict[str, Any]) -> "Journal":
        path = Path(path)
        if path.exists():
            raise JournalError(f"{path}: a journal already exists; use --resume to continue it")
        path.parent.mkdir(parents=True, exist_ok=True)
        journal = cls(path, dict(header, type="header"), [])
        journal._append(journal.header)
        return journal

    @classmethod
    def resume(cls, path: str | os.PathLike, digest: str) -> tuple["Journal", int]:
        """Reopen ``path``; returns the journal and the number of torn bytes cut off."""
        path = Path(path)
        if not path.exists():
            raise JournalError(f"{path}: no journal to resume")
        data = path.read_bytes()
        lines = data.splitlines(keepends=True)
        records, good_bytes = [], 0
        for k, raw in enumerate(lines):
            rec = _parse(raw)
            if rec is None:
                if k == len(lines) - 1:
                    break  # torn tail
                raise JournalError(f"{path}: line {k + 1} is damaged (bad CRC) and is not the last line")
            records.append(rec)
            good_bytes += len(raw)
        torn = len(data) - good_bytes
        if torn:
            with open(path, "r+b") as f:
                f.truncate(good_bytes)
                os.fsync(f.fileno())
        if not records or records[0].get("type") != "header":
            raise JournalError(f"{path}: no header record")
        if records[0].get("plan_digest") != digest:
            raise JournalError(f"{path}: journal is for plan {records[0].get('plan_digest')}, "
                               f"the plan given is {digest}")
        return cls(path, records[0], records[1:]), torn

    def done(self) -> set[int]:
        return {r["point"] for r in self.records if r.get("type") in ("sample", "missing")}

    def append(self, record: dict[str, Any]) -> None:
        """Append one record and make it durable; after any failure, refuse all records."""
        self._append(record)
        self.records.append(record)

    def _append(self, record: dict[str, Any]) -> None:
        if self.failed:
            raise JournalWriteError(f"{self.path}: journal failed earlier ({self.failed}); no record accepted")
        t0 = time.perf_counter()
        try:
            self._f.write(_line(record))
            self._f.flush()
            os.fsync(self._f.fileno())
            self.write_s += time.perf_counter() - t0
        except OSError as e:
            self.failed = str(e)
            raise JournalWriteError(f"{self.path}: cannot make the journal durable: {e}") from None

    def close(self) -> None:
        self._f.close()
