"""CRC line framing: the one home of ``<body>*<CRC>\\n``.

Both the wire protocol (:mod:`.protocol`) and the acquisition journal
(:mod:`.journal`) frame their lines so: ``<CRC>`` is the CRC-32 (zlib / IEEE 802.3)
of the UTF-8 bytes of ``<body>`` as 8 upper-case hex digits. The body is the text
before the last ``*``; the line ends with one ``\\n``. What a body may contain
(ASCII on the wire, JSON in the journal) and how long a line may be are for each
user to say.
"""

from __future__ import annotations

import zlib


class FrameError(ValueError):
    """A line that is not a well-formed frame (bad CRC, bad syntax, too long)."""


def crc32_hex(body: str) -> str:
    """The CRC-32 of ``body``'s UTF-8 bytes as 8 upper-case hex digits."""
    return f"{zlib.crc32(body.encode()) & 0xFFFFFFFF:08X}"


def frame_text(body: str) -> str:
    """``body`` framed: ``body*CRC\\n``."""
    return f"{body}*{crc32_hex(body)}\n"


def frame_body(text: str) -> str:
    """The body of a framed line ``text`` (its line end already stripped); raises
    :class:`FrameError` when there is no ``*`` or the CRC does not match."""
    body, star, crc = text.rpartition("*")
    if not star:
        raise FrameError(f"no CRC in {text[:40]!r}")
    if crc != crc32_hex(body):
        raise FrameError(f"CRC mismatch in {text[:40]!r}: expected {crc32_hex(body)}, found {crc!r}")
    return body
