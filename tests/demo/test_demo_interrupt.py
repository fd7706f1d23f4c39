"""An interrupted demo: SIGINT or SIGTERM mid-stage exits 4 (interrupted) with one line and no
traceback, and leaves neither its staging folder nor its background simulator behind; a staging
folder that a killed demo left is swept by the next run."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import REPO, sigint_as_in_a_terminal, warn_if_sigint_ignored

INTERRUPTED = 4
CLI = [sys.executable, "-m", "usd_brdf.cli"]


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/cmdline").exists() and Path(f"/proc/{pid}/cmdline").read_bytes() != b""


def _staging(parent: Path, name: str) -> list[Path]:
    return sorted(p for p in parent.iterdir() if p.name.startswith(f".{name}.staging-"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_demo_exits_4_and_leaves_nothing_behind(tmp_path, sig):
    out = tmp_path / "demo"
    stale = tmp_path / f".demo.staging-{_dead_pid()}-abc"            # what a kill -9 of an earlier demo leaves
    stale.mkdir()
    (stale / "raw.npz").write_bytes(b"x" * 1000)
    log = tmp_path / "stdout.txt"
    with open(log, "w") as stdout:
        warn_if_sigint_ignored()
        proc = subprocess.Popen(CLI + ["demo", str(out), "--quick"], cwd=tmp_path, stdout=stdout,
                                stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(REPO)),
                                start_new_session=True, preexec_fn=sigint_as_in_a_terminal)
    try:
        deadline = time.monotonic() + 120
        found = None
        while time.monotonic() < deadline and proc.poll() is None and found is None:
            found = re.search(r"simulator pid (\d+)", log.read_text())
            time.sleep(0.2)
        assert found, log.read_text()
        simulator = int(found.group(1))
        work = [p for p in _staging(tmp_path, "demo") if p != stale]
        assert not stale.exists(), "the stale staging folder of a dead demo was not swept"
        assert len(work) == 1 and (work[0] / "scan").is_dir()
        time.sleep(2.0)                                   # the scan runs in the background, the probe stage in front
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == INTERRUPTED, err[-2000:]
    assert "Traceback" not in err
    assert [line for line in err.splitlines() if line.startswith("usd-brdf: interrupted")], err[-2000:]
    assert not out.exists() and _staging(tmp_path, "demo") == []
    deadline = time.monotonic() + 10
    while _alive(simulator) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(simulator), "the demo's background simulator outlived it"
