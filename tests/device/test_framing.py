"""CRC line framing: one helper, the same bytes for the wire protocol and the journal."""

from __future__ import annotations

import zlib

import pytest

from usd_brdf.device import journal, protocol
from usd_brdf.device.framing import FrameError, frame_body, frame_text


def test_the_protocol_and_the_journal_frame_lines_the_same_way():
    assert frame_text("7 IDN") == f"7 IDN*{zlib.crc32(b'7 IDN'):08X}\n"
    assert protocol.frame("7 IDN") == frame_text("7 IDN").encode()
    assert journal._line({"a": 1}) == frame_text('{"a":1}').encode()
    assert protocol.unframe(protocol.frame("7 IDN")) == "7 IDN" == frame_body(frame_text("7 IDN")[:-1])
    assert journal._body(journal._line({"a": 1})) == '{"a":1}'
    assert protocol.FrameError is FrameError


@pytest.mark.parametrize("text, message", [("7 IDN", "no CRC"), ("7 IDN*00000000", "CRC mismatch")])
def test_a_bad_frame_is_refused_by_both(text, message):
    with pytest.raises(FrameError, match=message):
        protocol.unframe(text.encode() + b"\n")
    assert journal._body(text.encode() + b"\n") is None
