"""The acquisition journal: an append-only record of every sample, durable before the next command.

One line per record, ``<json>*<CRC-32 hex>\\n`` (:mod:`.framing`), fsynced before the
driver sends the next command. The first record is the header (plan digest, device,
start time); then ``sample`` and ``missing`` records, one per plan point. On resume, a torn last
line (a crash mid-write) is cut off; a bad line anywhere else means the file was
damaged, and the journal is refused. Only a regular file is read, of at most a byte
limit; every CRC-valid record is parsed by the bounded JSON reader and checked (the
caller's ``check``, :func:`usd_brdf.device.acquire.record_check`): a record that is
not what the scan wrote is an error naming the file and the line, never taken. After
a failed write or fsync the journal refuses every further record: nothing is
accepted that might not be on disk. Records are written unbuffered, so nothing is
left in memory to be flushed (and fail again) when the journal is closed.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from collections.abc import Callable

from ..errors import UsdBrdfError
from ..readers import loads_json, read_regular_bytes
from .framing import FrameError, frame_body, frame_text

#: Bytes a journal may hold per plan point on resume (a 40-band record is about 2.5 KB).
JOURNAL_BYTES_PER_POINT = 8192
#: Deepest JSON nesting of a journal record (the scan writes 2).
MAX_RECORD_DEPTH = 4


class JournalError(UsdBrdfError):
    """A journal that does not match the scan, or is damaged."""


class StorageError(UsdBrdfError):
    """An output of the scan (journal, log, raw.npz) could not be written (exit 5)."""


class JournalWriteError(StorageError):
    """A record could not be made durable (write or fsync failed)."""


# The system calls, one indirection away (tests make them fail: a full disk, a read-only folder).
_write = os.write
_fsync = os.fsync
_open = os.open


def _line(record: dict[str, Any]) -> bytes:
    return frame_text(json.dumps(record, separators=(",", ":"), sort_keys=True, allow_nan=False)).encode()


def _body(raw: bytes) -> str | None:
    """The JSON text of one line, or None when its framing or CRC is bad (or it has no line end)."""
    if not raw.endswith(b"\n"):
        return None
    try:
        return frame_body(raw[:-1].decode("utf-8", "replace"))
    except FrameError:
        return None


def _check_header(path: Path, header: dict[str, Any], digest: str) -> None:
    if header.get("type") != "header":
        raise JournalError(f"{path}: no header record (line 1 is of type {str(header.get('type'))[:40]!r})")
    if header.get("plan_digest") != digest:
        raise JournalError(f"{path}: journal is for plan {str(header.get('plan_digest'))[:80]}, "
                           f"the plan given is {digest}")
    for key in ("device", "plan", "operator", "started"):
        if not isinstance(header.get(key), str):
            raise JournalError(f"{path}: line 1: header field {key} is missing or not text")


class Journal:
    """Open with :meth:`create` (new scan) or :meth:`resume` (continue one)."""

    def __init__(self, path: Path, header: dict[str, Any], records: list[dict[str, Any]]):
        self.path = path
        self.header = header
        self.records = records
        self.failed: str | None = None
        self.write_s = 0.0  # wall time spent appending and fsyncing
        try:
            self._fd = _open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
        except OSError as e:
            raise StorageError(f"{path}: cannot open the journal for writing: {e.strerror or e} "
                               f"(is {path.parent} writable?)") from None

    @classmethod
    def create(cls, path: str | os.PathLike, header: dict[str, Any]) -> "Journal":
        path = Path(path)
        if path.exists() or path.is_symlink():
            raise JournalError(f"{path}: a journal already exists; use --resume to continue it")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise JournalError(f"{path.parent}: the output folder is not a folder") from None
        except OSError as e:
            raise StorageError(f"{path.parent}: cannot create the output folder: {e.strerror or e}") from None
        journal = cls(path, dict(header, type="header"), [])
        try:
            journal._append(journal.header)
        except JournalWriteError:
            journal.close()
            raise
        return journal

    @classmethod
    def resume(cls, path: str | os.PathLike, digest: str,
               check: Callable[[dict[str, Any]], None] | None = None,
               limit_bytes: int | None = None) -> tuple["Journal", int]:
        """Reopen ``path``; returns the journal and the number of torn bytes cut off.

        ``path`` must be a regular file of at most ``limit_bytes``; each CRC-valid record must be a
        JSON object (bounded parse), and pass ``check`` (which raises ``ValueError`` with the reason),
        else :class:`JournalError` names the file and the line."""
        path = Path(path)
        if not path.exists() and not path.is_symlink():
            raise JournalError(f"{path}: no journal to resume")
        data = read_regular_bytes(path, "the journal", JournalError,
                                  limit_bytes if limit_bytes is not None else 1 << 30)
        lines = data.splitlines(keepends=True)
        records, good_bytes = [], 0
        for k, raw in enumerate(lines):
            body = _body(raw)
            if body is None:
                if k == len(lines) - 1:
                    break  # torn tail
                raise JournalError(f"{path}: line {k + 1} is damaged (bad CRC) and is not the last line")
            where = f"{path}: line {k + 1}"
            rec = loads_json(body, where, JournalError, max_depth=MAX_RECORD_DEPTH)
            if not isinstance(rec, dict):
                raise JournalError(f"{where}: a record must be a JSON object, not {type(rec).__name__}")
            kind = rec.get("type")
            if k == 0:
                _check_header(path, rec, digest)
            if k > 0:
                if kind not in ("sample", "missing"):
                    raise JournalError(f"{where}: record type {str(kind)[:40]!r}, expected sample or missing")
                if check is not None:
                    try:
                        check(rec)
                    except (ValueError, TypeError) as e:
                        raise JournalError(f"{where}: {e}") from None
            records.append(rec)
            good_bytes += len(raw)
        if not records:
            raise JournalError(f"{path}: no header record")
        header = records[0]
        torn = len(data) - good_bytes
        if torn:
            try:
                with open(path, "r+b") as f:
                    f.truncate(good_bytes)
                    _fsync(f.fileno())
            except OSError as e:
                raise StorageError(f"{path}: cannot cut off the journal's torn tail: {e.strerror or e}") from None
        return cls(path, header, records[1:]), torn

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
            data = memoryview(_line(record))
            while data:
                data = data[_write(self._fd, data):]
            _fsync(self._fd)
            self.write_s += time.perf_counter() - t0
        except (OSError, ValueError) as e:  # ValueError: a record that is not JSON (never written)
            self.failed = str(e)
            raise JournalWriteError(f"{self.path}: cannot make the journal durable: {e}") from None

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            try:
                os.close(fd)
            except OSError:  # nothing is buffered: every record was fsynced or refused
                pass
