"""Progress of long stages as plain lines, for logs and the demo (a terminal gets tqdm bars).

:class:`ProgressLines` has tqdm's ``update``/``close`` interface and writes one line
every ``every_s`` seconds and at the end, so a log shows that a long stage is alive.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

#: Seconds between progress lines.
EVERY_S = 10.0


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class ProgressLines:
    """``desc: done/total units (pct%), elapsed s``, every ``every_s`` seconds and at the end."""

    def __init__(self, total: int, desc: str, unit: str, initial: int = 0, write: Callable[[str], None] = _stderr,
                 every_s: float = EVERY_S):
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self.write, self.every_s = write, every_s
        self.start = self.last = time.monotonic()

    def update(self, k: int = 1) -> None:
        self.n += k
        now = time.monotonic()
        if now - self.last >= self.every_s or self.n >= self.total:
            self.last = now
            pct = 100.0 * self.n / max(self.total, 1)
            self.write(f"{self.desc}: {self.n:,}/{self.total:,} {self.unit}s ({pct:.0f}%), {now - self.start:.0f} s")

    def close(self) -> None:
        pass
