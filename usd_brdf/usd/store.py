"""Content-addressed files of a material asset: identical bytes are stored once.

A table (or any other large file) a version uses is stored as
``<asset>/tables/<digest>.<ext>``, where ``<digest>`` is the first :data:`DIGEST_CHARS`
hex digits of the SHA-256 of the file's bytes. Every version whose table has the same
bytes names the same file, so publishing a new version of an unchanged table copies
nothing, and a usdz of the asset packs one copy. A stored file is written atomically
(a temporary name beside it, then one rename); a file already there under its name is
checked (hashed again) and rewritten if its bytes no longer match their name.

A file *derived* from a table (its coarse preview, its ``.mbsdf`` export) is named by
the source table's digest and what it is (``<digest>.preview.exr``): a derivation is a
function of the table, while its bytes need not be reproducible (an EXR records the
time it was written). It is written once, when absent (:func:`store_derived`).
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

from ..atomic import atomic_path, write_bytes_atomic

#: Hex digits of the SHA-256 kept in a stored file's name (64 bits: no collision among a
#: studio's tables by chance; the full digest is checked whenever a file is reused).
DIGEST_CHARS = 16
#: The asset's folder of content-addressed files.
FOLDER = "tables"
_CHUNK = 1 << 22


def file_digest(path: str | os.PathLike) -> str:
    """The SHA-256 of the file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def stored_name(digest: str, suffix: str) -> str:
    """``<digest prefix><suffix>`` (suffix lower-cased, with its dot)."""
    return f"{digest[:DIGEST_CHARS]}{suffix.lower()}"


def stored_path(root: Path, digest: str, suffix: str) -> Path:
    """Where a file with ``digest`` and ``suffix`` is stored in the asset ``root``."""
    return root / FOLDER / stored_name(digest, suffix)


def _holds(path: Path, digest: str) -> bool:
    return path.is_file() and not path.is_symlink() and file_digest(path) == digest


def store_file(source: str | os.PathLike, root: Path, digest: str | None = None) -> Path:
    """Store the *content* of ``source`` (a symlink's target's bytes, never the link) in the
    asset ``root``; returns the stored path. Nothing is written when it is already there."""
    source = Path(source)
    digest = digest or file_digest(source)
    target = stored_path(root, digest, source.suffix)
    if not _holds(target, digest):
        with atomic_path(target) as tmp:
            shutil.copyfile(source, tmp)
    return target


def derived_name(digest: str, kind: str, suffix: str) -> str:
    """``<source digest prefix>.<kind><suffix>``, or ``<source digest prefix><suffix>`` when
    ``kind`` is empty (the suffix tells the derivation, as ``.mbsdf``)."""
    return f"{digest[:DIGEST_CHARS]}{'.' + kind if kind else ''}{suffix.lower()}"


def store_derived(source: str | os.PathLike, root: Path, name: str) -> Path:
    """Store ``source``'s bytes as ``<root>/tables/<name>`` unless a file is there already."""
    target = root / FOLDER / name
    if not (target.is_file() and not target.is_symlink() and target.stat().st_size > 0):
        with atomic_path(target) as tmp:
            shutil.copyfile(source, tmp)
    return target


def store_bytes(data: bytes, suffix: str, root: Path) -> Path:
    """Store ``data`` as a file with ``suffix`` in the asset ``root``; returns the stored path."""
    digest = hashlib.sha256(data).hexdigest()
    target = stored_path(root, digest, suffix)
    if not _holds(target, digest):
        write_bytes_atomic(target, data)
    return target
