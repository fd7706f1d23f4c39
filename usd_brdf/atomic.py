"""Crash-safe writes: single files, groups of files, and whole folders.

Every writer here leaves, after a kill at any instant, either the old output or the
new one, never a mixture and never a half-written file under its final name:

- :func:`atomic_path` / :func:`write_bytes_atomic`: one file, through a temporary file
  in the target's folder, fsync, ``os.replace``.
- :func:`write_files_atomic`: several files that belong together (``clean``'s
  ``.npz`` and its edit list). All are written as temporary files, then a commit
  record naming them is written atomically, then they are renamed into place and the
  record removed. A kill before the record leaves the old files; a kill after it is
  rolled forward by :func:`finish_commit`, which the next writer of the group runs and
  which readers can check with :func:`pending_commit`.
- :func:`staging_dir` / :func:`replace_dir`: a folder built beside its final place and
  swapped in by one ``renameat2(RENAME_EXCHANGE)`` (Linux), so the old and the new
  folder trade places in one step. Where the call does not exist, two renames are
  used and :func:`recover_dir` puts the old folder back if a kill fell between them.

Temporary names start with a dot and carry the writer's process id; the next writer
removes those whose process is gone (:func:`sweep_stale`), so an interrupted run
leaves nothing behind for long. Modes follow the umask, as ``open`` and ``mkdir``
would make them (``mkstemp`` and ``mkdtemp`` make owner-only ones).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

#: The file every folder that usd_brdf builds and replaces whole carries; a folder
#: without it is never replaced (:mod:`usd_brdf.outputs`).
MARKER = ".usd-brdf-output"

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
_STALE = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|staging|old)-(?P<pid>\d+)-[^/]*$")


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        _fsync_path(path)


def _target_mode(path: Path) -> int:
    """The mode the finished file gets: the old file's, else 0o666 minus the umask."""
    try:
        return path.stat().st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _tmp_prefix(path: Path, kind: str) -> str:
    return f".{path.name}.{kind}-{os.getpid()}-"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it into place.

    The temporary name keeps ``path``'s extension, so writers that pick a format
    from the file name (OpenImageIO) write the right format. If the body raises,
    the temporary file is removed and ``path`` is left untouched. A symlink at
    ``path`` is replaced by the file, never written through.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale(path)
    tmp = _new_tmp(path)
    try:
        yield tmp
        _seal(tmp, path)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def _new_tmp(path: Path) -> Path:
    fd, name = tempfile.mkstemp(prefix=_tmp_prefix(path, "tmp"), suffix=path.suffix, dir=path.parent)
    os.close(fd)
    return Path(name)


def _seal(tmp: Path, path: Path) -> None:
    """Give the finished temporary file its final mode and make its content durable."""
    os.chmod(tmp, _target_mode(path))  # mkstemp makes 0600 files
    _fsync_path(tmp)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


# --- groups of files -------------------------------------------------------------------


def commit_record(first: str | os.PathLike) -> Path:
    """The commit record of the group of files whose first member is ``first``."""
    first = Path(first)
    return first.with_name(f".{first.name}.commit.json")


def write_files_atomic(files: dict[str | os.PathLike, bytes]) -> None:
    """Write every ``path: data`` pair so that after a kill at any point either all the old
    files or all the new ones are in place (see the module docstring). The group is named
    by its first path; an interrupted earlier commit of it is finished first."""
    paths = [Path(p) for p in files]
    record = commit_record(paths[0])
    finish_commit(paths[0])
    for path in (*paths, record):
        sweep_stale(path)
    tmps: list[Path] = []
    try:
        for path, data in zip(paths, files.values()):
            path.parent.mkdir(parents=True, exist_ok=True)
            tmps.append(_new_tmp(path))
            tmps[-1].write_bytes(data)
            _seal(tmps[-1], path)
        pairs = [[str(t.resolve()), str(p.resolve())] for t, p in zip(tmps, paths)]
        write_bytes_atomic(record, json.dumps({"replace": pairs}).encode())
    except BaseException:
        for tmp in tmps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise
    finish_commit(paths[0])


def pending_commit(path: str | os.PathLike) -> Path | None:
    """The commit record left by an interrupted :func:`write_files_atomic` whose group
    ``path`` heads, or None."""
    record = commit_record(path)
    return record if record.exists() else None


def finish_commit(first: str | os.PathLike) -> None:
    """Roll an interrupted group commit forward: every temporary file the record names that
    is still there is renamed into place, then the record is removed."""
    record = commit_record(first)
    if not record.exists():
        return
    for tmp, final in json.loads(record.read_text())["replace"]:
        if os.path.exists(tmp):
            os.replace(tmp, final)
    _fsync_dir(record.parent)
    record.unlink()
    _fsync_dir(record.parent)


# --- whole folders ---------------------------------------------------------------------


def staging_dir(final: str | os.PathLike) -> Path:
    """A new empty folder beside ``final`` (a hidden name carrying this process's id) to
    build it in, with the umask's mode and the :data:`MARKER` file; stale staging folders
    of ``final`` from dead processes are removed first, and an interrupted swap undone."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    recover_dir(final)
    sweep_stale(final)
    staging = Path(tempfile.mkdtemp(prefix=_tmp_prefix(final, "staging"), dir=final.parent))
    os.chmod(staging, 0o777 & ~_umask())        # as mkdir would make it, not mkdtemp's 0700
    (staging / MARKER).write_bytes(b"")
    return staging


def replace_dir(staging: str | os.PathLike, final: str | os.PathLike) -> None:
    """Move the finished folder ``staging`` (built beside ``final``) into place, replacing an
    existing ``final`` whole: a reader sees the old folder or the new one, at every instant.
    A symlink at ``final`` is replaced by the folder, never followed; a file is refused."""
    staging, final = Path(staging), Path(final)
    if not final.is_symlink() and final.exists() and not final.is_dir():
        raise OSError(errno.EEXIST, f"{final}: not a folder; refusing to replace it")
    if not final.is_symlink() and not final.exists():
        os.rename(staging, final)
    elif _exchange(staging, final):
        _remove(staging)                        # the old folder (or link), now under the staging name
    else:
        trash = final.with_name(_tmp_prefix(final, "old") + staging.name.rsplit("-", 1)[-1])
        os.rename(final, trash)
        os.rename(staging, final)
        _remove(trash)
    _fsync_dir(final.parent)


def _remove(path: Path) -> None:
    if path.is_symlink() or not path.is_dir():
        path.unlink()
    else:
        shutil.rmtree(path)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically with ``renameat2(RENAME_EXCHANGE)``; False where the
    system has no such call (the caller falls back to two renames)."""
    libc = _libc()
    if libc is None:
        return False
    if libc.renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, f"cannot swap {a} and {b}: {os.strerror(err)}")


@contextlib.contextmanager
def _no_libc():     # for tests: the two-rename fallback
    global _LIBC
    saved, _LIBC = _LIBC, False
    try:
        yield
    finally:
        _LIBC = saved


_LIBC: object = None


def _libc():
    global _LIBC
    if _LIBC is None:
        try:
            lib = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
            _LIBC = lib if hasattr(lib, "renameat2") else False
        except OSError:
            _LIBC = False
    return _LIBC or None


def recover_dir(final: str | os.PathLike) -> None:
    """Undo a two-rename swap that a kill interrupted: if ``final`` is missing and a dead
    process's ``old`` folder of it exists, it is put back."""
    final = Path(final)
    if final.exists() or final.is_symlink() or not final.parent.is_dir():
        return
    for trash in _stale_of(final, "old"):
        os.rename(trash, final)
        _fsync_dir(final.parent)
        return


def sweep_stale(final: str | os.PathLike) -> None:
    """Remove the temporary files and staging or old folders of ``final`` that a process
    which no longer runs left behind."""
    for kind in ("tmp", "staging", "old"):
        for path in _stale_of(Path(final), kind):
            with contextlib.suppress(FileNotFoundError):
                _remove(path)


def _stale_of(final: Path, kind: str) -> list[Path]:
    if not final.parent.is_dir():
        return []
    found = []
    for entry in final.parent.iterdir():
        m = _STALE.match(entry.name)
        if m and m["name"] == final.name and m["kind"] == kind and not _alive(int(m["pid"])):
            found.append(entry)
    return sorted(found)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
