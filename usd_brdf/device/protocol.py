"""The reflectometer wire protocol: framed ASCII lines with sequence numbers and CRC-32.

Spec: docs/device-protocol.md. In short, every line in either direction is

    <body>*<CRC>\\n

where ``<CRC>`` is the CRC-32 (zlib/IEEE 802.3) of the ASCII ``<body>`` as 8
upper-case hex digits (the framing is :mod:`.framing`'s). A command body is ``<seq>
<VERB> [ARG ...]``; a reply body is ``<seq> OK [FIELD ...]`` or ``<seq> ERR <code>
<NAME> [message]``, echoing the command's sequence number. Angles on the wire are degrees.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from .framing import FrameError, frame_body, frame_text

MAX_LINE = 4096  # bytes (a 40-band spectral MEAS reply fits); anything longer is garbage on the line
#: Device settings and their allowed integer ranges (``SET <name> <value>``).
SETTINGS = {"integration_ms": (1, 10000), "averages": (1, 64)}
#: The arms' ranges on the wire, degrees: theta from the normal, phi (unwrapped moves allowed).
THETA_RANGE_DEG = (0.0, 90.0)
PHI_RANGE_DEG = (-360.0, 720.0)


class ErrorCode(enum.IntEnum):
    """Coded error replies (``ERR <code> <NAME>``)."""

    UNKNOWN_COMMAND = 10
    BAD_ARGUMENT = 11
    OUT_OF_RANGE = 12
    BAD_FRAME = 13       # the device received a line with a bad CRC or framing
    NOT_HOMED = 20       # after power-up or a reset: HOME before moving or measuring
    BLIND_SPOT = 30      # the detector would shadow the source (near retro-reflection)
    HARDWARE = 50        # an unrecoverable device fault


def frame(body: str) -> bytes:
    """``body`` (ASCII) framed as ``body*CRC\\n`` bytes."""
    return frame_text(body).encode("ascii")


def unframe(line: bytes) -> str:
    """The body of a framed line; raises :class:`FrameError` when the frame is bad."""
    if len(line) > MAX_LINE:
        raise FrameError(f"line of {len(line)} bytes exceeds {MAX_LINE}")
    try:
        text = line.decode("ascii").rstrip("\r\n")
    except UnicodeDecodeError:
        raise FrameError("non-ASCII bytes in line") from None
    return frame_body(text)


@dataclass(frozen=True)
class Command:
    seq: int
    verb: str
    args: tuple[str, ...] = ()

    def encode(self) -> bytes:
        return frame(" ".join((str(self.seq), self.verb, *self.args)))

    @classmethod
    def parse(cls, body: str) -> "Command":
        parts = body.split()
        if len(parts) < 2 or not _decimal(parts[0]):
            raise FrameError(f"command body {body[:40]!r} is not '<seq> <VERB> ...'")
        return cls(int(parts[0]), parts[1].upper(), tuple(parts[2:]))


@dataclass(frozen=True)
class Reply:
    seq: int
    ok: bool
    fields: tuple[str, ...] = ()
    code: int = 0
    name: str = ""
    message: str = ""

    def encode(self) -> bytes:
        if self.ok:
            return frame(" ".join((str(self.seq), "OK", *self.fields)))
        return frame(" ".join(x for x in (str(self.seq), "ERR", str(self.code), self.name, self.message) if x))

    @classmethod
    def parse(cls, body: str) -> "Reply":
        """A reply body; fields are separated by runs of spaces or tabs (a device that pads its
        replies is still understood)."""
        parts = body.split()
        if len(parts) < 2 or not _decimal(parts[0]) or parts[1] not in ("OK", "ERR"):
            raise FrameError(f"reply body {body[:40]!r} is not '<seq> OK|ERR ...'")
        seq = int(parts[0])
        if parts[1] == "OK":
            return cls(seq, True, tuple(parts[2:]))
        if len(parts) < 4 or not _decimal(parts[2]):
            raise FrameError(f"error reply {body[:40]!r} is not '<seq> ERR <code> <NAME> ...'")
        return cls(seq, False, code=int(parts[2]), name=parts[3], message=" ".join(parts[4:]))

    @classmethod
    def error(cls, seq: int, code: ErrorCode, message: str = "") -> "Reply":
        return cls(seq, False, code=int(code), name=code.name, message=message)


def _decimal(text: str) -> bool:
    """An ASCII decimal number of at most 20 digits (a sequence number or an error code)."""
    return 0 < len(text) <= 20 and text.isascii() and text.isdigit()


def fmt_float(x: float) -> str:
    """A float as the shortest text that parses back to the same double."""
    return repr(float(x))


def fmt_angle(degrees: float) -> str:
    """An angle in degrees at the wire's resolution of 1e-6 deg: ``30.0``, ``12.345678``."""
    text = f"{degrees:.6f}".rstrip("0")
    text = text + "0" if text.endswith(".") else text
    return "0.0" if text in ("-0.0", "0.0") else text
