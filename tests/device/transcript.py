"""Protocol tests without hardware: a transport that plays a (sent, received) transcript.

After the driver wrote each expected command, the transport hands back the canned
reply lines. The test fails if the driver sends anything else, or leaves any pair
unused (see :meth:`TranscriptTransport.assert_done`).
"""

from __future__ import annotations

from usd_brdf.device.protocol import Command, Reply, frame, unframe


class TranscriptTransport:
    def __init__(self, pairs):
        """``pairs``: ``[(sent "VERB ARGS", [reply, ...]), ...]``; a reply is a callable ``seq -> bytes``
        or ``None`` (silence: a read times out)."""
        self.pairs = list(pairs)
        self.pending: list = []
        self.used = 0
        self.last_seq = 0

    def query(self, data: bytes, read: bool = True, deadline: float | None = None) -> bytes:
        cmd = Command.parse(unframe(data))
        assert self.used < len(self.pairs), f"unexpected extra command {cmd.verb} {' '.join(cmd.args)}"
        expected, replies = self.pairs[self.used]
        self.used += 1
        got = " ".join((cmd.verb, *cmd.args))
        assert got == expected, f"command {self.used}: sent {got!r}, expected {expected!r}"
        assert cmd.seq > self.last_seq, "sequence numbers must increase"
        self.last_seq = cmd.seq
        self.pending = [r(cmd.seq) if callable(r) else r for r in replies]
        return self.read_line() if read else b""

    def read_line(self, deadline: float | None = None) -> bytes:
        if not self.pending:
            return b""  # timeout
        line = self.pending.pop(0)
        return b"" if line is None else line

    def discard_input(self) -> None:
        self.pending = []

    def close(self) -> None:
        """Nothing to release: the transcript is in memory."""

    def reopen(self) -> None:
        """A transcript has no link to lose."""

    def assert_done(self) -> None:
        assert self.used == len(self.pairs), f"{len(self.pairs) - self.used} transcript pairs unused"


def ok(*fields):
    return lambda seq: Reply(seq, True, tuple(fields)).encode()


def err(code: int, name: str, message: str = ""):
    return lambda seq: Reply(seq, False, code=code, name=name, message=message).encode()


def stale(*fields):
    """A late reply to an earlier command."""
    return lambda seq: Reply(seq - 1, True, tuple(fields)).encode()


def corrupted(*fields):
    def make(seq):
        b = bytearray(Reply(seq, True, tuple(fields)).encode())
        b[2] ^= 0x01
        return bytes(b)
    return make


def raw(body: str):
    return lambda seq: frame(body)
