"""Transcript tests: every driver command as (sent, received) pairs, all consumed."""

from __future__ import annotations

import logging
import math
import time

import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

from usd_brdf.device.driver import (
    DeviceError, DeviceFault, DeviceTimeout, Reflectometer, SerialTransport, SettingError,
)
from usd_brdf.device.protocol import Command, ErrorCode, FrameError, Reply, frame, unframe
from tests.device.transcript import TranscriptTransport, corrupted, err, ok, stale


def driver(pairs, **kw):
    t = TranscriptTransport(pairs)
    return Reflectometer("transcript://", timeout=0.05, backoff=0.0, transport=t, **kw), t


def test_identify_status_home():
    dev, t = driver([
        ("IDN", [ok("usd_brdf", "SIM-GONIO-1", "sim-silk-0", "1.2")]),
        ("STATUS", [ok("homed=0", "boot=1", "source=0.0,0.0", "detector=0.0,0.0", "channels=R,G,B")]),
        ("HOME", [ok()]),
    ])
    ident = dev.identify()
    assert (ident.model, ident.serial, ident.firmware) == ("SIM-GONIO-1", "sim-silk-0", "1.2")
    assert dev.status()["channels"] == "R,G,B"
    dev.home()
    t.assert_done()


def test_moves_send_degrees_and_return_radians():
    dev, t = driver([
        ("SRC 30.0 0.0", [ok("30.01", "359.99")]),
        ("DET 45.0 180.0", [ok("44.98", "180.02")]),
    ])
    assert dev.move_source(math.radians(30), 0.0) == pytest.approx((math.radians(30.01), math.radians(359.99)))
    assert dev.move_detector(math.radians(45), math.pi) == pytest.approx((math.radians(44.98), math.radians(180.02)))
    t.assert_done()


def test_measure_parses_positions_values_and_sigma():
    dev, t = driver([("MEAS", [ok("id=1.7", "src=30.01,0.02", "det=44.9,180.1", "sat=1",
                                  "v=0.5,0.25,0.125", "s=0.005,0.0025,0.00125")])])
    m = dev.measure()
    assert m.id == "1.7" and m.saturated
    assert m.theta_i == pytest.approx(math.radians(30.01)) and m.phi_o == pytest.approx(math.radians(180.1))
    assert m.values == (0.5, 0.25, 0.125) and m.sigma == (0.005, 0.0025, 0.00125)
    t.assert_done()


def test_set_is_validated_before_sending():
    dev, t = driver([("SET integration_ms 250", [ok("integration_ms=250")])])
    dev.set("integration_ms", 250)
    t.assert_done()
    for name, value, match in [("integration_ms", 0, "outside"), ("integration_ms", 20000, "outside"),
                               ("integration_ms", 2.5, "expected int"), ("averages", True, "expected int"),
                               ("gain", 3, "unknown setting")]:
        with pytest.raises(SettingError, match=match):
            dev.set(name, value)
    with pytest.raises(SettingError, match="outside"):
        dev.move_source(math.radians(95), 0.0)  # rejected, never clipped to 90
    t.assert_done()  # nothing was sent for the rejected values


def test_error_replies_raise_with_the_code():
    dev, t = driver([("MEAS", [err(30, "BLIND_SPOT", "detector_shadows_source")]),
                     ("SET averages 65", [err(12, "OUT_OF_RANGE", "averages=65")])])
    with pytest.raises(DeviceError, match="ERR 30 BLIND_SPOT") as e:
        dev.measure()
    assert e.value.code == ErrorCode.BLIND_SPOT
    with pytest.raises(DeviceError, match="OUT_OF_RANGE"):
        dev._call("SET", "averages", "65")
    t.assert_done()


def test_stale_and_garbage_lines_are_discarded():
    dev, t = driver([("IDN", [stale("old", "reply", "x", "y"), corrupted("a", "b", "c", "d"),
                              lambda seq: b"half a line without newline",
                              ok("usd_brdf", "M", "S", "1")])])
    assert dev.identify().model == "M"
    assert dev.stats["stale"] == 1 and dev.stats["garbage"] == 2
    t.assert_done()


def test_retry_after_timeout_and_bad_frame():
    dev, t = driver([("IDN", [None]), ("IDN", [err(13, "BAD_FRAME")]), ("IDN", [ok("v", "m", "s", "f")])])
    assert dev.identify().vendor == "v"
    assert dev.stats["retries"] == 2
    t.assert_done()


def test_device_that_stops_answering():
    dev, t = driver([("HOME", [None])] * 4, retries=3)
    with pytest.raises(DeviceTimeout, match="no valid reply to HOME after 4 attempts"):
        dev.home()
    t.assert_done()


def test_reset_is_detected_and_the_arms_re_positioned():
    dev, t = driver([
        ("SRC 30.0 0.0", [ok("30.0", "0.0")]),
        ("DET 45.0 180.0", [ok("45.0", "180.0")]),
        ("MEAS", [err(20, "NOT_HOMED", "HOME_first")]),   # the device was reset
        ("HOME", [ok()]),
        ("SRC 30.0 0.0", [ok("30.0", "0.0")]),              # re-positioned before measuring again
        ("DET 45.0 180.0", [ok("45.0", "180.0")]),
        ("MEAS", [ok("id=2.1", "src=30.0,0.0", "det=45.0,180.0", "sat=0", "v=1.0", "s=0.01")]),
    ])
    dev.move_source(math.radians(30), 0.0)
    dev.move_detector(math.radians(45), math.pi)
    assert dev.measure().id == "2.1"
    assert dev.stats["rehomed"] == 1
    t.assert_done()


def test_transcript_fails_on_an_unused_pair():
    dev, t = driver([("IDN", [ok("a", "b", "c", "d")]), ("HOME", [ok()])])
    dev.identify()
    with pytest.raises(AssertionError, match="1 transcript pairs unused"):
        t.assert_done()


def test_serial_transport_over_loop_url_logs_both_ways(caplog):
    # pyserial's loop:// echoes what is written: the real transport code path, no device.
    t = SerialTransport("loop://", timeout=0.05)
    line = Command(7, "IDN").encode()
    with caplog.at_level(logging.DEBUG, logger="usd_brdf.device"):
        assert t.query(line) == line
    assert any("<<" in r.message for r in caplog.records) and any(">>" in r.message for r in caplog.records)
    assert t.read_line() == b""  # timeout
    t.close()


def test_unopenable_port_is_a_clear_error():
    with pytest.raises(DeviceTimeout, match="/dev/does-not-exist: cannot open"):
        SerialTransport("/dev/does-not-exist")


def test_framing_round_trip_and_rejection():
    body = "12 OK a=1 b=2"
    assert unframe(frame(body)) == body
    with pytest.raises(FrameError, match="CRC mismatch"):
        unframe(frame(body).replace(b"a=1", b"a=2"))
    with pytest.raises(FrameError, match="no CRC"):
        unframe(b"12 OK\n")
    r = Reply.parse(unframe(Reply.error(5, ErrorCode.NOT_HOMED, "HOME_first").encode()))
    assert (r.seq, r.ok, r.code, r.name, r.message) == (5, False, 20, "NOT_HOMED", "HOME_first")
    assert serial.__version__  # pyserial is the transport


def test_a_lost_link_is_reopened_and_the_command_resent():
    class HangsUpOnce(TranscriptTransport):
        reopened = 0

        def query(self, data, read=True, deadline=None):
            if not self.reopened:
                raise DeviceTimeout("transcript://: link lost while reading: socket disconnected")
            return super().query(data, read, deadline)

        def reopen(self):
            self.reopened += 1

    t = HangsUpOnce([("IDN", [ok("v", "m", "s", "f")])])
    dev = Reflectometer("transcript://", timeout=0.05, backoff=0.0, transport=t)
    assert dev.identify().vendor == "v"
    assert dev.stats["reconnects"] == 1 and t.reopened == 1
    t.assert_done()


def test_a_link_that_will_not_come_back():
    class Gone(TranscriptTransport):
        def query(self, data, read=True, deadline=None):
            raise DeviceTimeout("transcript://: link lost while writing")

        def reopen(self):
            raise DeviceTimeout("transcript://: cannot open the device")

    dev = Reflectometer("transcript://", timeout=0.05, backoff=0.0, retries=2, transport=Gone([]))
    with pytest.raises(DeviceTimeout, match="the link is lost"):
        dev.home()


class ChunkedPort:
    """A port that delivers ``data`` in the given chunk sizes, one chunk per read."""

    def __init__(self, data: bytes, sizes):
        self.data, self.sizes = data, list(sizes)

    @property
    def in_waiting(self) -> int:
        return min(self.sizes[0] if self.sizes else len(self.data), len(self.data))

    def read(self, n: int) -> bytes:
        n = min(n, self.in_waiting)
        if self.sizes:
            self.sizes.pop(0)
        out, self.data = self.data[:n], self.data[n:]
        return out

    def close(self) -> None:
        """Nothing to release."""


@settings(max_examples=200, deadline=None)
@given(bodies=st.lists(st.text(st.characters(min_codepoint=33, max_codepoint=126), min_size=1, max_size=60),
                       min_size=1, max_size=6),
       sizes=st.lists(st.integers(1, 50), max_size=40))
def test_the_transport_reassembles_lines_from_any_chunking(bodies, sizes):
    lines = [frame(f"{k} OK {b}") for k, b in enumerate(bodies)]
    t = SerialTransport("loop://", timeout=0.05)
    t.port.close()
    t.port = ChunkedPort(b"".join(lines), sizes)
    got = [t.read_line(time.monotonic() + 5) for _ in lines]
    assert got == lines
    assert t.read_line(time.monotonic()) == b""  # nothing more, deadline passed: no wait


def test_a_sample_slowed_by_earlier_commands_is_a_fault_not_silence():
    def partial(seq):  # part of a line (what a dripping device shows), then the reply
        return Reply(seq, True, ("30.0", "0.0")).encode()[:4]

    def silent_past_the_deadline(seq):
        time.sleep(0.1)
        return b""

    t = TranscriptTransport([("SRC 30.0 0.0", [partial, ok("30.0", "0.0")]),
                             ("DET 30.0 180.0", [silent_past_the_deadline])])
    dev = Reflectometer("transcript://", timeout=0.05, backoff=0.0, retries=0, transport=t, sample_timeout=0.05)
    with pytest.raises(DeviceFault, match="DET: no complete, valid reply .*only 4 bytes"):
        with dev.sample():
            dev.move_source(math.radians(30), 0.0)
            dev.move_detector(math.radians(30), math.pi)
    t.assert_done()


def test_silence_within_a_sample_is_a_timeout():
    t = TranscriptTransport([("SRC 30.0 0.0", [None])] * 3)
    dev = Reflectometer("transcript://", timeout=0.01, backoff=0.0, retries=2, transport=t)
    with pytest.raises(DeviceTimeout, match="no valid reply to SRC after 3 attempts"):
        with dev.sample():
            dev.move_source(math.radians(30), 0.0)
