"""Every command of the README and docs runs as written (issue 18, "first use").

The ``sh`` blocks of README.md (in order) and then docs/*.md (alphabetically) are run
in one temporary folder holding a link to the repository's ``assets/``, the way a user
pastes them after cloning. Synopses with ``[optional]`` parts are ``text`` blocks,
not commands. A line ending in ``&`` starts in the background (the simulator) and the
next line waits for it to announce its URL. A non-zero exit fails the test unless the
line's comment announces it (``# exit 0/10/11``). The two quick-start commands (marked
``<!-- main-command -->`` and ``<!-- test-command -->``) are .ci/run's to run.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

from tests.conftest import REPO

BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
MARKED = ("<!-- main-command -->", "<!-- test-command -->")


def sh_blocks(path: Path) -> list[str]:
    """The ``sh`` blocks of a Markdown file, without the quick-start ones."""
    text = path.read_text()
    out = []
    for m in BLOCK.finditer(text):
        before = text[:m.start()].rstrip().splitlines()[-1:] or [""]
        if m.group(1) == "sh" and before[0].strip() not in MARKED:
            out.append(m.group(2))
    return out


def commands(block: str) -> list[str]:
    """Shell lines of a block, continuations joined, comment-only lines dropped."""
    lines, current = [], ""
    for raw in block.splitlines():
        current += raw.rstrip()
        if current.endswith("\\"):
            current = current[:-1] + " "
            continue
        if current.strip() and not current.lstrip().startswith("#"):
            lines.append(current.strip())
        current = ""
    return lines


def announced(line: str) -> set[int]:
    """Exit codes the line's comment announces (``# exit 0/10/11: pass/warn/fail``,
    ``# exit 0 clean, 10 warnings, 11 errors``): every number after the word "exit"."""
    m = re.search(r"#.*?\bexit\b(.*)$", line)
    return {int(c) for c in re.findall(r"\b\d+\b", m.group(1))} if m else set()


def test_announced_exit_codes_are_read_from_the_comment():
    assert announced("usd-brdf compare ... --out review/   # exit 0/10/11: pass/warn/fail") == {0, 10, 11}
    assert announced("usd-brdf validate a.usda   # the asset; exit 0 clean, 10 warnings, 11 errors") == {0, 10, 11}
    assert announced("usd-brdf clean raw.npz --out clean.npz   # flags outliers") == set()


def _documents() -> list[Path]:
    return [REPO / "README.md"] + sorted((REPO / "docs").glob("*.md"))


def test_the_documents_hold_commands_and_synopses_are_not_sh():
    every = [c for d in _documents() for b in sh_blocks(d) for c in commands(b)]
    assert sum(c.startswith("usd-brdf") for c in every) >= 13     # the README example and the validate line
    for doc in _documents():
        for block in sh_blocks(doc):
            assert not re.search(r"\[--", block), f"{doc.name}: a synopsis in an sh block: {block[:80]}"


def test_every_documented_command_runs_as_written(tmp_path):
    (tmp_path / "assets").symlink_to(REPO / "assets")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    background = []
    try:
        for doc in _documents():
            for block in sh_blocks(doc):
                for line in commands(block):
                    _run(line, tmp_path, env, background, doc.name)
    finally:
        for proc in background:
            proc.terminate()
            proc.wait(10)


def _run(line: str, cwd: Path, env: dict, background: list, where: str) -> None:
    command = line.split(" #", 1)[0].strip()
    if command.endswith("&"):
        log = open(cwd / f"background-{len(background)}.log", "w")
        background.append(subprocess.Popen(["bash", "-c", command[:-1]], cwd=cwd, env=env, stdout=log,
                                           stderr=subprocess.STDOUT))
        _wait_for_url(Path(log.name))
        return
    run = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    allowed = {0} | announced(line)
    assert run.returncode in allowed, (f"{where}: `{shlex.split(command)[:3]}...` exited {run.returncode}:\n"
                                       f"{run.stderr[-1500:]}")
    assert "Traceback" not in run.stderr, run.stderr[-1500:]


def _wait_for_url(log: Path, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while "socket://" not in log.read_text():
        assert time.monotonic() < deadline, f"no URL from the background command: {log.read_text()[-500:]}"
        time.sleep(0.1)
