"""Kill a usd-brdf command just before its k-th file-system step, for every k, cheaply.

A *step* is a call of ``os.rename``, ``os.replace``, ``os.unlink``, ``os.rmdir`` or ``os.mkdir`` on a
path inside the campaign's ``root``, or any ``os.fsync`` or ``usd_brdf.atomic._exchange`` (the
``renameat2`` swap). A step is named by its function and paths relative to ``root`` (an fsync by
the path of its file descriptor). A run killed before step k dies by ``os._exit(137)``, as ``kill -9`` would: no
``finally``, no ``atexit``, nothing flushed.

Each run is a fresh child process, as with ``python -c`` per run, but forked from one server process
that imported usd_brdf and the modules the command imports lazily (learnt from the first run) once,
so a run costs the command's own work, not Python's start-up and imports. The server reaps each child
before the next starts, so a killed run's process id is gone when the next run sweeps its leftovers.

Pure computations that precede every step (publish's two fits) may be memoised on disk by the server
(``memo=``): the first run that finishes one stores it, later runs load it. The files written, their
order and the steps are unchanged; only the minutes a fit takes are not spent again in every run.
"""

from __future__ import annotations

import json
import os
import select
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from tests.conftest import REPO

KILLED = 137
#: A run taking longer than this is a hang (the runs here take seconds; as the per-run timeout before).
HANG_SECONDS = 120

SERVER = r"""
import hashlib, importlib, json, os, pickle, posix, sys
import usd_brdf.atomic as atomic
root, memo_dir = sys.argv[1], sys.argv[2]
state = {"count": 0, "kill_at": 0, "trace": False, "modules": None}
def _dump_modules():
    if state["modules"]:
        with open(state["modules"], "w") as f:
            json.dump(sorted(m for m in sys.modules if not m.startswith("__") and not m.endswith("__main__")), f)
def _label(fn, args):
    paths = [os.path.relpath(os.fsdecode(a), root) for a in args if isinstance(a, (str, bytes, os.PathLike))]
    if fn.__name__ == "fsync" and args and isinstance(args[0], int):      # the file or folder it syncs
        try:
            paths = [os.path.relpath(os.readlink(f"/proc/self/fd/{args[0]}"), root)]
        except OSError:                    # the descriptor is gone: the step is named without its file
            paths = []
    return " ".join([fn.__name__, *paths])
def step(fn):
    def wrapped(*args, **kwargs):
        if any(isinstance(a, (str, bytes, os.PathLike)) and os.fsdecode(a).startswith(root) for a in args) \
                or fn.__name__ in ("fsync", "_exchange"):
            state["count"] += 1
            if state["count"] == state["kill_at"]:
                os.write(2, f"killed before step {state['count']}: {_label(fn, args)}\n".encode())
                _dump_modules()
                os._exit(137)
            if state["trace"]:
                os.write(2, f"step {state['count']}: {_label(fn, args)}\n".encode())
        return fn(*args, **kwargs)
    return wrapped
for name in ("rename", "replace", "unlink", "rmdir", "mkdir", "fsync"):
    setattr(os, name, step(getattr(os, name)))
atomic._exchange = step(atomic._exchange)
from usd_brdf.cli import main

def memoised(fn):
    def wrapped(*args, **kwargs):
        key = hashlib.sha256(pickle.dumps((fn.__module__, fn.__name__, args, kwargs))).hexdigest()[:32]
        path = os.path.join(memo_dir, f"{fn.__name__}-{key}.pickle")
        if os.path.exists(path):
            with open(path, "rb") as f:
                os.write(2, f"memo: {fn.__name__}\n".encode())
                return pickle.load(f)
        result = fn(*args, **kwargs)
        with open(path + ".part", "wb") as f:
            f.write(pickle.dumps(result))
        posix.replace(path + ".part", path)          # outside root and unwrapped: not a step
        return result
    return wrapped
for spec in sys.argv[3:]:
    module, name = spec.split(":")
    module = importlib.import_module(module)
    setattr(module, name, memoised(getattr(module, name)))

proto = os.fdopen(os.dup(1), "w")
for line in sys.stdin:
    request = json.loads(line)
    for module in request.get("warm", ()):          # the parent only imports: no work, no threads
        try:
            importlib.import_module(module)
        except Exception:                       # the run imports it again and reports the error itself
            continue
    out, err = request["out"], request["err"]
    proto.flush()
    pid = os.fork()
    if pid == 0:                                     # the run: a fresh process image but for imports
        proto.close()
        sys.stdin = open(os.devnull)
        for fd, path in ((1, out), (2, err)):
            handle = posix.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            posix.dup2(handle, fd)
            posix.close(handle)
        os.chdir(request["cwd"])
        state.update(count=0, kill_at=request["kill_at"], trace=request.get("trace", False),
                     modules=request.get("modules"))
        code = main(request["argv"])
        _dump_modules()
        sys.stdout.flush()
        print(f"steps: {state['count']}", file=sys.stderr)
        sys.exit(code)                               # a normal exit: atexit handlers run, as before
    proto.write(json.dumps({"pid": pid}) + "\n")
    proto.flush()
    _, status = os.waitpid(pid, 0)
    proto.write(json.dumps({"code": os.waitstatus_to_exitcode(status)}) + "\n")
    proto.flush()
"""


@dataclass
class Run:
    """One run's exit code (137 if it was killed) and what it printed."""

    returncode: int
    stdout: str
    stderr: str

    @property
    def killed_at(self) -> str | None:
        """``"<function> <paths>"`` of the step the run was killed before, or None."""
        lines = [line for line in self.stderr.splitlines() if line.startswith("killed before step ")]
        return lines[-1].split(": ", 1)[1] if lines else None

    @property
    def steps(self) -> list[str]:
        """The steps a traced run took, in order (``"<function> <paths>"``)."""
        return [line.split(": ", 1)[1] for line in self.stderr.splitlines() if line.startswith("step ")]


class Killer:
    """A server forking one usd-brdf run per :meth:`run` inside ``root`` (its working directory)."""

    def __init__(self, root: Path, memo: tuple[str, ...] = ()):
        self.root = Path(root)
        self._scratch = self.root.parent / f".{self.root.name}-killer"
        self._scratch.mkdir(exist_ok=True)
        self._runs = 0
        self._warm: list[str] | None = None
        (self._scratch / "tmp").mkdir(exist_ok=True)     # what killed runs leave in TMPDIR goes with the rest
        env = dict(os.environ, PYTHONPATH=str(REPO), TMPDIR=str(self._scratch / "tmp"))
        self._proc = subprocess.Popen([sys.executable, "-c", SERVER, str(self.root), str(self._scratch), *memo],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0, env=env,
                                      cwd=self.root)

    def run(self, kill_at: int, *argv, trace: bool = False) -> Run:
        """``usd-brdf argv...`` killed just before step ``kill_at`` (a large number: never)."""
        self._runs += 1
        out, err = self._scratch / f"{self._runs}.out", self._scratch / f"{self._runs}.err"
        modules = self._scratch / "modules.json"
        request = {"kill_at": kill_at, "argv": [str(a) for a in argv], "cwd": str(self.root),
                   "out": str(out), "err": str(err), "trace": trace}
        if self._warm is None and modules.exists():
            self._warm = json.loads(modules.read_text())
            request["warm"] = self._warm
        if self._warm is None:
            request["modules"] = str(modules)
        self._proc.stdin.write((json.dumps(request) + "\n").encode())
        pid = json.loads(self._readline())["pid"]
        if not select.select([self._proc.stdout], [], [], HANG_SECONDS)[0]:
            os.kill(pid, signal.SIGKILL)                  # a hang: end the run, then fail the test
            self._readline()
            raise AssertionError(f"usd-brdf {' '.join(request['argv'])} hung for {HANG_SECONDS} s (killed at "
                                 f"step {kill_at}): {err.read_text()[-2000:]}")
        run = Run(json.loads(self._readline())["code"], out.read_text(), err.read_text())
        out.unlink()
        err.unlink()
        return run

    def _readline(self) -> str:
        line = self._proc.stdout.readline()           # unbuffered: select() sees what is not read yet
        assert line, "the kill server died"
        return line.decode()

    def campaign(self, argv: list, check, ok: int = 0) -> list[str]:
        """Run ``argv`` killed before each of its steps in turn, then once to the end; ``check(killed=)``
        after every run must find the outputs consistent. Returns the step each kill fell before, in
        order; the run that was not killed must exit ``ok`` having taken fewer steps than the last kill."""
        reached = []
        while True:
            run = self.run(len(reached) + 1, *argv)
            check(killed=run.returncode == KILLED)
            if run.returncode != KILLED:
                assert run.returncode == ok, run.stderr
                return reached
            assert run.killed_at is not None, run.stderr
            reached.append(run.killed_at)

    def close(self) -> None:
        self._proc.stdin.close()
        self._proc.wait(timeout=60)
        shutil.rmtree(self._scratch)

    def __enter__(self) -> Killer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
