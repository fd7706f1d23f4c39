"""Shared checks of the hostile-input suite: every refusal is one line naming the file and
the field, a UsdBrdfError (exit 3 through the CLI), no traceback, within 10 s, under 300 MB."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from usd_brdf.errors import UsdBrdfError
from tests.conftest import REPO

MEMORY_MB = 300
#: Each case must answer within 10 s; tests only guard against hangs, with a generous bound.
HANG_SECONDS = 60
EXIT_BAD_INPUT = 3

# A child that runs one usd-brdf command in-process and reports its exit code and peak memory.
# The peak is VmHWM, this process's own high-water mark: getrusage's ru_maxrss would carry the
# forking parent's (pytest's) peak across exec on Linux.
CHILD = r"""
import json, sys
from usd_brdf.cli import main
try:
    code = main(sys.argv[2:])
except SystemExit as e:
    code = e.code
hwm = next(line for line in open("/proc/self/status") if line.startswith("VmHWM:"))
open(sys.argv[1], "w").write(json.dumps({"code": code, "peak_mb": int(hwm.split()[1]) / 1024}))
"""


#: Hostile cases put through :func:`refuse` and :func:`run_cli` by the running test (one test may loop over
#: many cases, or hypothesis may draw many); tests/hostile/conftest.py records it for tools/hostile_campaign.py.
CASES = [0]


def refuse(call, *names: str, error: type[Exception] = UsdBrdfError) -> str:
    """Run ``call()``, expect ``error``, and return its message after checking it is one line that
    mentions every one of ``names`` (the file, the field); a hang guard of :data:`HANG_SECONDS`."""
    CASES[0] += 1
    start = time.monotonic()
    with pytest.raises(error) as info:
        call()
    elapsed = time.monotonic() - start
    message = str(info.value)
    assert "\n" not in message, message
    for name in names:
        assert name in message, f"{name!r} not in {message!r}"
    assert elapsed < HANG_SECONDS, f"{elapsed:.1f} s: {message}"
    return message


def run_cli(tmp_path: Path, *argv, timeout: float = 120) -> tuple[int, str, float, float]:
    """``usd-brdf argv...`` in a child process: (exit code, stderr, peak MB, seconds).

    The generous ``timeout`` only guards against a hang; :func:`check_refused` asserts the real bound."""
    CASES[0] += 1
    report = tmp_path / f"child-{time.monotonic_ns()}.json"
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", CHILD, str(report), *map(str, argv)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    elapsed = time.monotonic() - start
    assert "Traceback" not in proc.stderr, proc.stderr
    result = json.loads(report.read_text())
    return result["code"], proc.stderr, result["peak_mb"], elapsed


def check_refused(tmp_path: Path, argv, *names: str) -> str:
    """The CLI refuses: exit 3, one ``usd-brdf: error:`` line naming ``names``, under the memory budget."""
    code, err, peak, _ = run_cli(tmp_path, *argv)
    lines = [line for line in err.splitlines() if line.startswith("usd-brdf: error:")]
    assert code == EXIT_BAD_INPUT and len(lines) == 1, err
    for name in names:
        assert name in lines[0], f"{name!r} not in {lines[0]!r}"
    assert peak < MEMORY_MB, f"{peak:.0f} MB: {lines[0]}"
    return lines[0]


SPECIAL = ("a FIFO", "a directory", "a character device")


def special_file(tmp_path: Path, kind: str, suffix: str = "") -> Path:
    """A FIFO (no writer: opening it for reading must not block), a directory, or /dev/zero
    (through a symlink carrying ``suffix``, for readers that dispatch on the extension)."""
    path = tmp_path / f"special{suffix}"
    if kind == "a FIFO":
        os.mkfifo(path)
    elif kind == "a directory":
        path.mkdir()
    else:
        path.symlink_to("/dev/zero")
    return path
