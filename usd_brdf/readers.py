"""Bounded, checked reading of the small files people hand the tools.

Every text or binary input (CSV, raw ``.npz``, edit lists, plans, presets,
thresholds) is opened through :func:`open_regular`: only a regular file is read
(a FIFO, a directory, a device such as ``/dev/zero`` or a socket is refused at once,
never blocked on), and never more than a documented number of bytes. JSON goes
through :func:`loads_json`, which refuses deep nesting, huge integers and
non-finite numbers before Python's parser can raise ``RecursionError``,
``ValueError`` or ``OverflowError``; TOML through :func:`loads_toml`. Each failure
is the caller's error class (a :class:`usd_brdf.errors.UsdBrdfError`) with one
line naming the file and what it is.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

#: Default byte limit of a text input (edit list, plan, preset, thresholds): 64 MiB.
MAX_TEXT_BYTES = 1 << 26
#: The largest table file a reader accepts, in values (channels included): 2^26 (256 MiB of float32),
#: which admits the documented 18 x 36 x 90 x 180 RGB + confidence grid (usd_brdf.table.formats).
MAX_READ_VALUES = 1 << 26
#: Deepest JSON nesting accepted (an edit list needs 4, table metadata 3).
MAX_JSON_DEPTH = 64
#: Longest JSON integer, in digits (int64 needs 19).
MAX_JSON_INT_DIGITS = 64

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def file_kind(mode: int) -> str:
    """'a directory', 'a FIFO', ... for a ``st_mode`` that is not a regular file."""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def open_regular(path: str | os.PathLike, what: str, error: type[Exception],
                 limit_bytes: int | None = None) -> io.BufferedReader:
    """``path`` opened for binary reading, after checking it is a regular file of at most
    ``limit_bytes`` bytes. ``O_NONBLOCK`` + ``fstat`` on the opened descriptor: a FIFO
    never blocks, and what is checked is what is read."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{path}: no such file ({what})") from None
    except OSError as e:
        raise error(f"{path}: {what} cannot be opened: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{path}: {what} is {file_kind(st.st_mode)}, not a regular file")
        if limit_bytes is not None and st.st_size > limit_bytes:
            raise error(f"{path}: {what} is {st.st_size} bytes, more than the limit of {limit_bytes}")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular_bytes(path: str | os.PathLike, what: str, error: type[Exception],
                       limit_bytes: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit_bytes``; a file that changes size while
    being read is refused (the buffer is sized from ``fstat``, never from the limit)."""
    with open_regular(path, what, error, limit_bytes) as f:
        size = os.fstat(f.fileno()).st_size
        data = f.read(size + 1)
    if len(data) != size:
        raise error(f"{path}: {what} changed size while being read ({size} bytes, then {len(data)})")
    return data


def read_regular_text(path: str | os.PathLike, what: str, error: type[Exception],
                      limit_bytes: int = MAX_TEXT_BYTES, encoding: str = "utf-8") -> str:
    """The text of a regular file; bytes that are not ``encoding`` are an error naming the offset."""
    data = read_regular_bytes(path, what, error, limit_bytes)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as e:
        raise error(f"{path}: {what} is not {encoding.upper()} text (byte {e.start}: {data[e.start:e.start + 1]!r})") \
            from None


# --- decompression bombs -----------------------------------------------------------

#: Decoded sizes up to this many bytes are read whatever the compression (64 MiB).
FREE_DECODED_BYTES = 1 << 26


def check_inflation(path: str | os.PathLike, what: str, error: type[Exception], decoded_bytes: int,
                    max_ratio: float, limit_hint: str, free_bytes: int = FREE_DECODED_BYTES) -> None:
    """Refuse a compressed file whose header declares a decoded size over ``free_bytes`` and over
    ``max_ratio`` times its size on disk: a small file that would decode to hundreds of MB (a
    decompression bomb). Measured data never compresses that far; a legitimately uniform image or
    table is read once the caller raises its size limit (``limit_hint`` says how)."""
    size = os.stat(path).st_size
    if decoded_bytes > free_bytes and decoded_bytes > max_ratio * max(size, 1):
        raise error(f"{path}: {what} is {size} bytes on disk but declares {decoded_bytes / 2**20:.0f} MiB decoded "
                    f"(over {max_ratio:g}:1, a decompression bomb?); to read it anyway, {limit_hint}")


# --- JSON --------------------------------------------------------------------------

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.S)


def json_depth(text: str, chunk: int = 1 << 20) -> int:
    """Deepest ``[``/``{`` nesting of a JSON text, outside strings (linear, no recursion;
    ``chunk`` bytes at a time, so a large file costs a few MB)."""
    bare = _STRING.sub("", text).encode("ascii", "ignore")
    b = np.frombuffer(bare, dtype=np.uint8)
    deepest = level = 0
    for start in range(0, len(b), chunk):
        part = b[start:start + chunk]
        step = ((part == ord("[")) | (part == ord("{"))).astype(np.int32)
        step -= ((part == ord("]")) | (part == ord("}")))
        depth = np.cumsum(step, dtype=np.int64) + level
        deepest, level = max(deepest, int(depth.max())), int(depth[-1])
    return deepest


class _Refused(Exception):
    """Raised inside a JSON hook; turned into the caller's error with the file named."""


def _int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_JSON_INT_DIGITS:
        raise _Refused(f"an integer of {digits} digits (limit {MAX_JSON_INT_DIGITS})")
    return int(text)


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"a number ({text[:40]}) that overflows a double")
    return value


def _constant(name: str):
    raise _Refused(f"{name}, which is not JSON")


def loads_json(text: str, where: str, error: type[Exception], max_depth: int = MAX_JSON_DEPTH,
               at_line: bool = False) -> Any:
    """``json.loads`` bounded: nesting over ``max_depth``, integers over
    :data:`MAX_JSON_INT_DIGITS` digits, numbers that overflow, ``NaN`` and ``Infinity``
    are refused as ``error(f"{where}: ...")``. A syntax error reads ``WHERE is not valid
    JSON (...)``, or ``WHERE:LINE: not valid JSON (...)`` with ``at_line``."""
    depth = json_depth(text)
    if depth > max_depth:
        raise error(f"{where}: JSON nested {depth} deep, more than the limit of {max_depth}")
    try:
        return json.loads(text, parse_int=_int, parse_float=_float, parse_constant=_constant)
    except _Refused as e:
        raise error(f"{where}: holds {e}") from None
    except json.JSONDecodeError as e:
        if at_line:
            raise error(f"{where}:{e.lineno}: not valid JSON ({e.msg})") from None
        raise error(f"{where} is not valid JSON ({e.msg} at char {e.pos})") from None
    except (RecursionError, ValueError) as e:
        raise error(f"{where} is not valid JSON ({_first_line(e)})") from None


def _first_line(e: BaseException) -> str:
    return (str(e).splitlines() or [type(e).__name__])[0][:200]


# --- TOML --------------------------------------------------------------------------


def loads_toml(text: str, where: str, error: type[Exception]) -> dict[str, Any]:
    """``tomllib.loads`` with every failure (syntax, nesting, huge integers) as ``error``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{where}: not valid TOML: {e}") from None
    except RecursionError:
        raise error(f"{where}: not valid TOML: nested too deeply") from None
    except ValueError as e:  # e.g. an integer over Python's digit limit
        raise error(f"{where}: not valid TOML: {_first_line(e)}") from None


def read_toml(path: str | os.PathLike, what: str, error: type[Exception],
              limit_bytes: int = MAX_TEXT_BYTES) -> dict[str, Any]:
    """A regular UTF-8 TOML file of at most ``limit_bytes``, parsed."""
    return loads_toml(read_regular_text(path, what, error, limit_bytes), f"{path}", error)


def read_json(path: str | os.PathLike, what: str, error: type[Exception],
              limit_bytes: int = MAX_TEXT_BYTES, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """A regular UTF-8 JSON file of at most ``limit_bytes``, parsed by :func:`loads_json`."""
    return loads_json(read_regular_text(path, what, error, limit_bytes), f"{path}", error, max_depth, at_line=True)


def finite_number(value: Any) -> bool:
    """A real int or float (not a bool) that is finite."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
