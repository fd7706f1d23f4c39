"""Hostile devices, links, journals and storage for ``usd-brdf acquire`` (issue 18).

Every case: one line naming the file or the field, the documented exit code
(docs/device-protocol.md: 3 bad input, 4 interrupted, 5 storage, 6 device fault), no
traceback. Timeouts here only guard against hangs; nothing asserts wall-clock time.
"""

from __future__ import annotations

import errno
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usd_brdf.cli import main
from usd_brdf.device import acquire as acquire_module
from usd_brdf.device import journal as journal_module
from usd_brdf.device.acquire import JOURNAL, RAW, record_check
from usd_brdf.device.driver import BadReply, DeviceFault, Reflectometer, parse_measurement
from usd_brdf.device.framing import frame_text
from usd_brdf.device.journal import Journal, JournalError
from usd_brdf.device.plan import load_plan, parse_plan
from usd_brdf.device.protocol import Command, FrameError, Reply, unframe
from usd_brdf.device.simulator import Defects, SimulatedDevice
from tests.conftest import plan_text, sigint_as_in_a_terminal, warn_if_sigint_ignored
from tests.device.test_acquire import wait_until
from tests.device.transcript import TranscriptTransport, ok
from tests.hostile.util import HANG_SECONDS, MEMORY_MB, SPECIAL, refuse, run_cli, special_file

INTERRUPTED, STORAGE, DEVICE, BAD_INPUT = 4, 5, 6, 3
CLI = [sys.executable, "-m", "usd_brdf.cli"]
IDENTITY = "usd_brdf SIM-GONIO-1 sim-lambert-0 fw 1.2"


def small_plan(tmp_path: Path) -> Path:
    path = tmp_path / "plan.toml"
    path.write_text(plan_text([(30.0, 0.0, [0.0, 90.0])], 40.0))  # 2 planes x 3 theta_o = 6 points
    return path


#: A rewrite's answer that makes the fake device send garbage without end.
ENDLESS = b"<endless>"


# --- a tiny fake device server ------------------------------------------------------------


class FakeDevice:
    """A loopback TCP device in a thread: a noiseless simulated instrument whose replies a test
    rewrites. ``rewrite(cmd, reply) -> bytes | None`` (None: answer nothing), ``drip_s`` seconds
    between the bytes of the replies to ``drip_verbs``."""

    def __init__(self, rewrite=None, drip_s: float = 0.0, drip_verbs=("MEAS",)):
        self.device = SimulatedDevice("lambert", defects=Defects(noise=0.0, outlier_rate=0.0, jitter_deg=0.0))
        self.rewrite = rewrite or (lambda cmd, reply: reply.encode())
        self.drip_s, self.drip_verbs = drip_s, drip_verbs
        self.srv = socket.create_server(("127.0.0.1", 0))
        self.url = f"socket://127.0.0.1:{self.srv.getsockname()[1]}"
        self.stopped = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while not self.stopped.is_set():
            try:
                conn, _ = self.srv.accept()
            except OSError:
                return
            with conn:
                self._talk(conn)

    def _talk(self, conn):
        buf = b""
        while not self.stopped.is_set():
            try:
                chunk = conn.recv(4096)
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                cmd = Command.parse(unframe(line + b"\n"))
                out = self.rewrite(cmd, self.device.handle(cmd))
                try:
                    if out == ENDLESS:
                        while not self.stopped.is_set():
                            conn.sendall(b"x" * 4096)
                    elif out and self.drip_s and cmd.verb in self.drip_verbs:
                        for k in range(len(out)):
                            if self.stopped.wait(self.drip_s):
                                return
                            conn.sendall(out[k:k + 1])
                    elif out:
                        conn.sendall(out)
                except OSError:
                    return

    def stop(self):
        self.stopped.set()
        self.srv.close()


@pytest.fixture
def fake():
    servers = []

    def start(*args, **kw):
        servers.append(FakeDevice(*args, **kw))
        return servers[-1]

    yield start
    for s in servers:
        s.stop()


def meas_with(**fields):
    """A rewrite of MEAS replies: each ``key=value`` replaced (None removes the field)."""
    def rewrite(cmd, reply):
        if cmd.verb != "MEAS" or not reply.ok:
            return reply.encode()
        kv = dict(f.split("=", 1) for f in reply.fields)
        for key, value in fields.items():
            if value is None:
                kv.pop(key, None)
            else:
                kv[key] = value
        return Reply(reply.seq, True, tuple(f"{k}={v}" for k, v in kv.items())).encode()
    return rewrite


def acquire_cli(tmp_path, url, plan, out, *extra, timeout="0.3", sample_timeout="2"):
    return run_cli(tmp_path, "acquire", "--device", url, "--plan", plan, "--out", out, "--timeout", timeout,
                   "--sample-timeout", sample_timeout, *extra, timeout=HANG_SECONDS * 3)


def one_line(err: str, prefix: str, *names: str) -> str:
    lines = [line for line in err.splitlines() if line.startswith(prefix)]
    assert len(lines) == 1, err
    for name in names:
        assert name in lines[0], f"{name!r} not in {lines[0]!r}"
    return lines[0]


# --- 1. deadlines: drips and stalls are device faults ---------------------------------------


def test_a_device_that_drips_bytes_is_a_fault_fake_server(tmp_path, fake):
    dev = fake(drip_s=0.3)  # MEAS replies one byte every 0.3 s
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out")
    assert code == DEVICE, err
    one_line(err, "usd-brdf: device error:", "MEAS", "bytes of a reply line arrived in time", "sample timeout 2 s")


def test_a_device_that_drips_bytes_is_a_fault_simulator(tmp_path):
    sim = subprocess.Popen(CLI + ["device", "simulate", "--material", "lambert", "--listen", "127.0.0.1:0",
                                  "--drip", "0.3", "--drip-after", "4"], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, text=True)
    try:
        url = sim.stdout.readline().strip()
        # The documented defaults: a reply timeout of 0.5 s, a sample timeout of 5 s.
        code, err, _, _ = run_cli(tmp_path, "acquire", "--device", url, "--plan", small_plan(tmp_path), "--out",
                                  tmp_path / "out", timeout=HANG_SECONDS * 3)
    finally:
        sim.terminate()
        sim.wait(10)
    assert code == DEVICE, err
    one_line(err, "usd-brdf: device error:", "no complete, valid reply within the deadlines")


def test_a_device_whose_every_reply_stalls_is_a_fault(tmp_path):
    sim = subprocess.Popen(CLI + ["device", "simulate", "--material", "lambert", "--listen", "127.0.0.1:0",
                                  "--stall-after", "4", "--stall", "0.8"], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, text=True)
    try:
        url = sim.stdout.readline().strip()
        code, err, _, _ = acquire_cli(tmp_path, url, small_plan(tmp_path), tmp_path / "out")
    finally:
        sim.terminate()
        sim.wait(10)
    assert code == DEVICE, err
    one_line(err, "usd-brdf: device error:", "late reply")


def test_a_slow_but_timely_drip_completes_the_scan(tmp_path, fake):
    dev = fake(drip_s=0.001)  # a ~150-byte MEAS reply in about 0.15 s: inside a 2 s reply timeout
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out", timeout="2",
                                  sample_timeout="20")
    assert code == 0, err
    assert (tmp_path / "out" / RAW).is_file()


def test_a_silent_device_is_interrupted_not_a_fault(tmp_path, fake):
    dev = fake(rewrite=lambda cmd, reply: None if cmd.verb == "MEAS" else reply.encode())
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out")
    assert code == INTERRUPTED, err
    one_line(err, "usd-brdf: interrupted:", "no valid reply to MEAS", "--resume")


def test_the_driver_bounds_a_dripping_reply_by_the_sample_deadline():
    def drip(seq):
        return Reply(seq, True, ("1.0", "0.0")).encode()[:5]  # a partial line at every deadline

    t = TranscriptTransport([("SRC 30.0 0.0", [drip])] * 7)
    dev = Reflectometer("transcript://", timeout=0.01, backoff=0.0, transport=t)
    with pytest.raises(DeviceFault, match="only 5 bytes of a reply line arrived in time"):
        with dev.sample():
            dev.move_source(math.radians(30), 0.0)


# --- 2. device replies in range ------------------------------------------------------------

BAD_MEAS = [
    ({"v": None}, "field v is missing"),
    ({"s": None}, "field s is missing"),
    ({"src": None}, "field src is missing"),
    ({"id": None}, "field id is missing"),
    ({"v": "nan,0.1,0.1"}, "field v is nan"),
    ({"v": "inf,0.1,0.1"}, "field v is inf"),
    ({"v": "-1.0,0.1,0.1", "s": "0.001,0.001,0.001"}, "field v[0] is -1.0, negative beyond noise"),
    ({"s": "nan,0.1,0.1"}, "field s is nan"),
    ({"s": "-0.5,0.1,0.1"}, "field s[0] is -0.5"),
    ({"src": "nan,0.0"}, "field src theta is nan"),
    ({"det": "95.0,0.0"}, "field det theta is 95.0 deg, outside [0, 90]"),
    ({"det": "-3.0,0.0"}, "field det theta is -3.0 deg"),
    ({"src": "30.0,nan"}, "field src phi is nan"),
    ({"src": "30.0"}, "field src has 1 values"),
    ({"sat": "2"}, "field sat is '2'"),
    ({"s": "0.1,0.1"}, "field s has 2 values for 3 in v"),
    ({"v": "abc,0.1,0.1"}, "field v is not a number"),
]


@pytest.mark.parametrize("fields, message", BAD_MEAS, ids=[m for _, m in BAD_MEAS])
def test_bad_measurement_replies_are_retried_then_a_fault_naming_the_field(fields, message):
    good = dict(id="1.1", src="30.0,0.0", det="30.0,180.0", sat="0", v="0.1,0.1,0.1", s="0.001,0.001,0.001")
    bad = {**good, **fields}
    reply = ok(*(f"{k}={v}" for k, v in bad.items() if v is not None))
    t = TranscriptTransport([("MEAS", [reply])] * 3)
    dev = Reflectometer("transcript://", timeout=0.05, backoff=0.0, retries=2, transport=t)
    msg = refuse(dev.measure, "MEAS", "reply refused after 3 attempts", message, error=DeviceFault)
    assert dev.stats["bad_replies"] == 3 and "transcript://" in msg
    t.assert_done()


def test_a_bad_reply_once_is_retried_and_the_good_one_taken():
    good = ("id=1.1", "src=30.0,0.0", "det=30.0,180.0", "sat=0", "v=0.1", "s=0.001")
    t = TranscriptTransport([("MEAS", [ok(*good[:-1])]), ("MEAS", [ok(*good)])])
    dev = Reflectometer("transcript://", timeout=0.05, backoff=0.0, transport=t)
    assert dev.measure().values == (0.1,) and dev.stats["bad_replies"] == 1
    t.assert_done()


@pytest.mark.parametrize("reply, message", [
    (("nan", "0.0"), "field position theta is nan"),
    (("30.0",), "a move's reply has 1 fields"),
    (("30.0", "1e9"), "field position phi is 1000000000.0 deg, outside"),
])
def test_bad_move_replies_are_a_fault_naming_the_field(reply, message):
    t = TranscriptTransport([("DET 30.0 0.0", [ok(*reply)])] * 2)
    dev = Reflectometer("transcript://", timeout=0.05, backoff=0.0, retries=1, transport=t)
    refuse(lambda: dev.move_detector(math.radians(30), 0.0), "DET", message, error=DeviceFault)


CLI_BAD_MEAS = [({"v": None}, "field v is missing"), ({"src": "nan,0.0"}, "field src theta is nan"),
                ({"v": "nan,nan,nan"}, "field v is nan"), ({"s": "inf,0.1,0.1"}, "field s is inf"),
                ({"v": "-1.0,0.1,0.1", "s": "0.0,0.0,0.0"}, "negative beyond noise"),
                ({"v": "0.1,0.1", "s": "0.0,0.0"}, "the device reports 3 channels")]


@pytest.mark.parametrize("fields, message", CLI_BAD_MEAS, ids=[m for _, m in CLI_BAD_MEAS])
def test_acquire_with_bad_replies_exits_6_naming_the_field(tmp_path, fake, fields, message):
    dev = fake(rewrite=meas_with(**fields))
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out")
    assert code == DEVICE, err
    one_line(err, "usd-brdf: device error:", "MEAS", message)
    assert not (tmp_path / "out" / RAW).exists()


def replace_reply(verb, *fields):
    def rewrite(cmd, reply):
        return Reply(cmd.seq, True, fields).encode() if cmd.verb == verb else reply.encode()
    return rewrite


@pytest.mark.parametrize("verb, fields, message", [
    ("IDN", ("usd_brdf", "SIM"), "IDN reply has 2 fields"),
    ("DET", ("nan", "0.0"), "field position theta is nan"),
    ("SRC", ("30.0",), "a move's reply has 1 fields"),
    ("STATUS", ("homed=1", "channels="), "field channels is ''"),
])
def test_acquire_with_bad_command_replies_exits_6(tmp_path, fake, verb, fields, message):
    dev = fake(rewrite=replace_reply(verb, *fields))
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out")
    assert code == DEVICE, err
    one_line(err, "usd-brdf: device error:", verb, message)


def test_a_device_that_floods_one_endless_line_is_a_fault_within_memory(tmp_path, fake):
    dev = fake(rewrite=lambda cmd, reply: b"x" * 200_000 if cmd.verb == "MEAS" else reply.encode())
    code, err, peak, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out")
    assert code == DEVICE, err
    one_line(err, "usd-brdf: device error:", "MEAS")
    assert peak < MEMORY_MB


def test_a_device_that_never_stops_sending_is_a_fault(tmp_path, fake):
    dev = fake(rewrite=lambda cmd, reply: ENDLESS if cmd.verb == "MEAS" else reply.encode())
    code, err, peak, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out")
    assert code == DEVICE, err
    one_line(err, "usd-brdf: device error:", "MEAS")
    assert peak < MEMORY_MB


def test_replies_padded_with_spaces_are_understood(tmp_path, fake):
    def pad(cmd, reply):
        body = unframe(reply.encode()).replace(" ", "   ")
        return frame_text("  " + body + " \t").encode()

    dev = fake(rewrite=pad)
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out")
    assert code == 0, err
    assert (tmp_path / "out" / RAW).is_file()


TOKEN = st.text(st.characters(min_codepoint=33, max_codepoint=126, blacklist_characters="*"), min_size=1,
                max_size=12)
GAP = st.text(" \t", min_size=1, max_size=4)


@settings(max_examples=200, deadline=None)
@given(seq=st.integers(0, 10**12), fields=st.lists(TOKEN, max_size=8), gaps=st.lists(GAP, min_size=10, max_size=10),
       lead=st.text(" ", max_size=3))
def test_reply_parsing_tolerates_any_run_of_spaces(seq, fields, gaps, lead):
    words = [str(seq), "OK", *fields]
    body = lead + "".join(w + gaps[k % len(gaps)] for k, w in enumerate(words))
    reply = Reply.parse(unframe(frame_text(body).encode()))
    assert (reply.seq, reply.ok, reply.fields) == (seq, True, tuple(fields))


@settings(max_examples=300, deadline=None)
@given(body=st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=120))
def test_any_reply_body_parses_or_is_a_frame_error(body):
    try:
        Reply.parse(body)
    except FrameError:
        pass


VALUE = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), TOKEN, st.just(""))
KEYS = st.sampled_from(["id", "src", "det", "sat", "v", "s", "x"])


@settings(max_examples=300, deadline=None)
@given(items=st.lists(st.tuples(KEYS, st.lists(VALUE, min_size=1, max_size=3).map(",".join)), max_size=8))
def test_any_measurement_reply_is_checked_or_refused_naming_a_field(items):
    reply = Reply(1, True, tuple(f"{k}={v}" for k, v in items))
    try:
        m = parse_measurement(reply)
    except BadReply as e:
        assert "field" in str(e) and "\n" not in str(e)
        return
    assert all(math.isfinite(x) for x in (m.theta_i, m.phi_i, m.theta_o, m.phi_o, *m.values, *m.sigma))
    assert 0 <= m.theta_i <= math.pi / 2 and 0 <= m.theta_o <= math.pi / 2 and min(m.sigma) >= 0


# --- 3. journal records checked on resume -------------------------------------------------


def header(plan) -> dict:
    return {"type": "header", "plan_digest": plan.digest, "plan": plan.name, "plan_file": plan.source,
            "device": IDENTITY, "started": "2026-12-16T00:00:00+00:00", "points": len(plan), "sample": None,
            "operator": "test"}


def sample_record(plan, index=0) -> dict:
    p = plan.points[index]
    return {"type": "sample", "point": index, "id": f"1.{index + 1}", "src": [p.theta_i, p.phi_i],
            "det": [p.theta_o, p.phi_o], "v": [0.1, 0.1, 0.1], "s": [0.001, 0.001, 0.001], "sat": False}


def write_journal(out: Path, plan, *records) -> Path:
    """A journal of CRC-valid lines: each record a dict (JSON-encoded, NaN allowed) or raw JSON text."""
    out.mkdir(parents=True, exist_ok=True)
    lines = [header(plan), *records]
    text = "".join(frame_text(r if isinstance(r, str) else json.dumps(r, sort_keys=True)) for r in lines)
    (out / JOURNAL).write_text(text)
    return out / JOURNAL


def changed(plan, **fields):
    rec = sample_record(plan)
    for key, value in fields.items():
        if value is None:
            del rec[key]
        else:
            rec[key] = value
    return rec


def bad_records(plan):
    p = plan.points[0]
    return [
        ("missing point", changed(plan, point=None), "field point is missing"),
        ("point as text", changed(plan, point="0"), "field point is '0', not an integer"),
        ("point outside", changed(plan, point=999), "field point is 999, outside the plan's points 0..5"),
        ("negative point", changed(plan, point=-1), "field point is -1, outside"),
        ("short values", changed(plan, v=[0.1, 0.1]), "field v must be a list of 3 numbers, found 2 values"),
        ("values as dict", changed(plan, v={"r": 1}), "field v must be a list of 3 numbers, found dict"),
        ("NaN value", changed(plan, v=[float("nan"), 0.1, 0.1]), "holds NaN"),
        ("Infinity sigma", changed(plan, s=[float("inf"), 0.1, 0.1]), "holds Infinity"),
        ("negative value", changed(plan, v=[-1.0, 0.1, 0.1]), "field v[0] is -1.0, negative beyond noise"),
        ("negative sigma", changed(plan, s=[-0.1, 0.1, 0.1]), "field s[0] is -0.1"),
        ("negative theta", changed(plan, src=[-0.2, p.phi_i]), "field src theta is -11.4592 deg, outside [0, 90]"),
        ("theta over 90", changed(plan, det=[2.0, p.phi_o]), "field det theta is 114.592 deg, outside [0, 90]"),
        ("moved point", changed(plan, det=[p.theta_o + 0.3, p.phi_o]), "plan point 0 has"),
        ("sat missing", changed(plan, sat=None), "field sat is missing"),
        ("id missing", changed(plan, id=None), "field id is missing"),
        ("src short", changed(plan, src=[0.5]), "field src must be a list of 2 numbers"),
        ("list record", "[1, 2, 3]", "a record must be a JSON object, not list"),
        ("string record", '"sample"', "a record must be a JSON object, not str"),
        ("null record", "null", "a record must be a JSON object, not NoneType"),
        ("unknown type", changed(plan, type="bogus"), "record type 'bogus'"),
        ("deep nesting", "[" * 100_000 + "]" * 100_000, "nested 100000 deep"),
        ("huge integer", '{"type": "sample", "point": 1' + "0" * 5000 + "}", "an integer of 5001 digits"),
        ("missing reason", {"type": "missing", "point": 2}, "field reason of a missing point"),
    ]


def plan_of(tmp_path):
    return load_plan(small_plan(tmp_path))


#: The cases' names (their records depend on the plan's points, built in each test).
RECORD_CASES = [name for name, _, _ in bad_records(parse_plan(plan_text([(30.0, 0.0, [0.0, 90.0])], 40.0),
                                                              Path("plan.toml")))]


@pytest.mark.parametrize("case", range(len(RECORD_CASES)), ids=RECORD_CASES)
def test_invalid_journal_records_are_refused_naming_the_line(tmp_path, case):
    plan = plan_of(tmp_path)
    name, record, message = bad_records(plan)[case]
    path = write_journal(tmp_path / "out", plan, sample_record(plan, 1), record)
    refuse(lambda: Journal.resume(path, plan.digest, record_check(plan, 3)), str(path), "line 3", message,
           error=JournalError)


def test_a_point_journaled_twice_is_refused(tmp_path):
    plan = plan_of(tmp_path)
    path = write_journal(tmp_path / "out", plan, sample_record(plan, 2), sample_record(plan, 2))
    refuse(lambda: Journal.resume(path, plan.digest, record_check(plan, 3)), "line 3", "point 2 is journaled twice",
           error=JournalError)


@pytest.mark.parametrize("field", ["device", "operator", "started", "plan"])
def test_a_header_without_its_fields_is_refused(tmp_path, field):
    plan = plan_of(tmp_path)
    path = write_journal(tmp_path / "out", plan)
    head = dict(header(plan))
    del head[field]
    path.write_text(frame_text(json.dumps(head)))
    refuse(lambda: Journal.resume(path, plan.digest), "line 1", f"header field {field}", error=JournalError)


def test_a_header_that_is_a_list_is_refused(tmp_path):
    path = tmp_path / JOURNAL
    path.write_text(frame_text("[1]") + frame_text("{}"))
    refuse(lambda: Journal.resume(path, "x"), str(path), "line 1", "not list", error=JournalError)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["type", "point", "id", "src", "det", "v", "s", "sat"]),
       value=st.recursive(st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats() | st.text(max_size=5),
                          lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=3), c, max_size=3),
                          max_leaves=12))
def test_any_changed_field_is_taken_only_if_valid(tmp_path, key, value):
    plan = plan_of(tmp_path)
    rec = dict(sample_record(plan, 3), **{key: value})
    path = write_journal(tmp_path / "hyp", plan, rec)
    try:
        journal, torn = Journal.resume(path, plan.digest, record_check(plan, 3))
    except JournalError as e:
        assert str(path) in str(e) and "line 2" in str(e) and "\n" not in str(e)
        return
    journal.close()
    taken = journal.records[0]
    assert taken["type"] == "sample" and taken["point"] == 3 and torn == 0
    assert all(math.isfinite(x) for x in taken["v"] + taken["s"]) and isinstance(taken["sat"], bool)


@pytest.mark.parametrize("kind", SPECIAL)
def test_a_special_file_as_the_journal_is_refused_without_blocking(tmp_path, kind):
    plan = plan_of(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    special = special_file(tmp_path, kind)
    (out / JOURNAL).symlink_to(special)
    done = []
    worker = threading.Thread(target=lambda: done.append(refuse(
        lambda: Journal.resume(out / JOURNAL, plan.digest), str(out / JOURNAL), kind, error=JournalError)),
        daemon=True)
    worker.start()
    worker.join(HANG_SECONDS)
    assert done, f"resuming from {kind} blocked"


def test_a_journal_over_its_byte_limit_is_refused(tmp_path, fake):
    plan = plan_of(tmp_path)
    path = write_journal(tmp_path / "out", plan)
    with open(path, "ab") as f:
        f.write(b" " * (8192 * (len(plan) + 16) + 1))
    dev = fake()
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out", "--resume")
    assert code == BAD_INPUT, err
    one_line(err, "usd-brdf: error:", str(path), "more than the limit")


@pytest.mark.parametrize("case", [0, 2, 4, 6, 10, 16], ids=[RECORD_CASES[k] for k in (0, 2, 4, 6, 10, 16)])
def test_acquire_resume_refuses_a_bad_record_exit_3(tmp_path, fake, case):
    plan = plan_of(tmp_path)
    name, record, message = bad_records(plan)[case]
    path = write_journal(tmp_path / "out", plan, record)
    dev = fake()
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out", "--resume")
    assert code == BAD_INPUT, err
    one_line(err, "usd-brdf: error:", str(path), "line 2", message)


@pytest.mark.parametrize("kind", ["a FIFO", "a character device"])
def test_acquire_resume_refuses_a_special_journal_exit_3(tmp_path, fake, kind):
    out = tmp_path / "out"
    out.mkdir()
    (out / JOURNAL).symlink_to(special_file(tmp_path, kind))
    dev = fake()
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), out, "--resume")
    assert code == BAD_INPUT, err
    one_line(err, "usd-brdf: error:", str(out / JOURNAL), kind)


def test_a_valid_journal_resumes(tmp_path, fake):
    plan = plan_of(tmp_path)
    write_journal(tmp_path / "out", plan, sample_record(plan, 0), {"type": "missing", "point": 1, "reason": "x"})
    dev = fake()
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out", "--resume")
    assert code == 0, err


# --- 4. storage faults and signals ---------------------------------------------------------


def test_a_full_disk_mid_scan_exits_5_with_resume_instructions(tmp_path, fake, monkeypatch, capsys):
    dev = fake()
    plan = small_plan(tmp_path)
    calls = {"n": 0}
    real = journal_module._write

    def fills_up(fd, data):
        calls["n"] += 1
        if calls["n"] > 3:  # the header and two samples fit
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr(journal_module, "_write", fills_up)
    argv = ["acquire", "--device", dev.url, "--plan", str(plan), "--out", str(tmp_path / "out"), "--timeout", "0.5"]
    assert main(argv) == STORAGE
    err = capsys.readouterr().err
    one_line(err, "usd-brdf: error:", str(tmp_path / "out" / JOURNAL), "No space left on device", "--resume")
    assert "Traceback" not in err
    monkeypatch.setattr(journal_module, "_write", real)
    journal, torn = Journal.resume(tmp_path / "out" / JOURNAL, load_plan(plan).digest)
    journal.close()
    assert torn == 0 and len(journal.records) == 2
    assert main(argv + ["--resume"]) == 0


def test_a_full_disk_when_writing_raw_npz_exits_5(tmp_path, fake, monkeypatch, capsys):
    dev = fake()
    plan = small_plan(tmp_path)

    def full(raw, path):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(acquire_module, "write_raw_npz", full)
    argv = ["acquire", "--device", dev.url, "--plan", str(plan), "--out", str(tmp_path / "out"), "--timeout", "0.5"]
    assert main(argv) == STORAGE
    one_line(capsys.readouterr().err, "usd-brdf: error:", str(tmp_path / "out" / RAW), "No space left", "--resume")
    monkeypatch.undo()
    assert main(argv + ["--resume"]) == 0 and (tmp_path / "out" / RAW).is_file()


def test_log_to_dev_full_is_one_line_and_exit_5(tmp_path, fake):
    dev = fake()
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out", "--log", "/dev/full")
    assert code == STORAGE, err
    one_line(err, "usd-brdf: error:", "/dev/full", "cannot write the device log", "No space left")
    assert len(err.splitlines()) <= 2 and "Logging error" not in err
    assert not (tmp_path / "out").exists()  # refused before anything was sent or written


@pytest.mark.parametrize("target", ["a directory", "a missing folder"])
def test_a_log_that_cannot_be_opened_is_exit_5(tmp_path, fake, target):
    dev = fake()
    log = tmp_path if target == "a directory" else tmp_path / "no" / "such" / "device.log"
    code, err, _, _ = acquire_cli(tmp_path, dev.url, small_plan(tmp_path), tmp_path / "out", "--log", log)
    assert code == STORAGE, err
    one_line(err, "usd-brdf: error:", str(log), "cannot open the device log")


def test_a_log_that_fills_up_mid_scan_is_exit_5(tmp_path, fake, monkeypatch, capsys):
    dev = fake()
    calls = {"n": 0}
    real = acquire_module._DeviceLog.flush

    def flush(self):
        calls["n"] += 1
        if calls["n"] > 10:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(self)

    monkeypatch.setattr(acquire_module._DeviceLog, "flush", flush)
    argv = ["acquire", "--device", dev.url, "--plan", str(small_plan(tmp_path)), "--out", str(tmp_path / "out"),
            "--log", str(tmp_path / "device.log")]
    assert main(argv) == STORAGE
    err = capsys.readouterr().err
    one_line(err, "usd-brdf: error:", "device.log", "cannot write the device log", "--resume")
    assert "Logging error" not in err and "Traceback" not in err


def test_a_read_only_output_folder_is_exit_5(tmp_path, fake, monkeypatch, capsys):
    dev = fake()
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    if os.geteuid() == 0:  # root writes anyway: make the open fail as it would for anyone else
        monkeypatch.setattr(journal_module, "_open", lambda *a: (_ for _ in ()).throw(
            PermissionError(errno.EACCES, os.strerror(errno.EACCES))))
    try:
        code = main(["acquire", "--device", dev.url, "--plan", str(small_plan(tmp_path)), "--out", str(out)])
    finally:
        out.chmod(0o755)
    assert code == STORAGE
    one_line(capsys.readouterr().err, "usd-brdf: error:", str(out / JOURNAL), "Permission denied",
             f"is {out} writable?")


def test_an_output_that_is_a_file_is_exit_3(tmp_path, fake, capsys):
    dev = fake()
    (tmp_path / "file").write_text("x")
    code = main(["acquire", "--device", dev.url, "--plan", str(small_plan(tmp_path)), "--out",
                 str(tmp_path / "file")])
    assert code == BAD_INPUT
    one_line(capsys.readouterr().err, "usd-brdf: error:", str(tmp_path / "file"), "not a folder")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_scan_exits_4_and_leaves_the_journal_consistent(tmp_path, sig):
    plan = tmp_path / "big.toml"
    plan.write_text(plan_text([(30.0, 0.0, [float(k) for k in range(0, 360, 10)])], 2.0))  # 36 x 46 points
    sim = subprocess.Popen(CLI + ["device", "simulate", "--material", "lambert", "--listen", "127.0.0.1:0"],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    out = tmp_path / "out"
    try:
        url = sim.stdout.readline().strip()
        warn_if_sigint_ignored()
        proc = subprocess.Popen(CLI + ["acquire", "--device", url, "--plan", str(plan), "--out", str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=sigint_as_in_a_terminal)
        wait_until(lambda: proc.poll() is not None or (
            (out / JOURNAL).exists() and (out / JOURNAL).read_bytes().count(b"\n") > 20), HANG_SECONDS)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=HANG_SECONDS)
        assert proc.returncode == INTERRUPTED, err
        assert "Traceback" not in err
        one_line(err, "usd-brdf: interrupted", "--resume")
        journal, torn = Journal.resume(out / JOURNAL, load_plan(plan).digest, record_check(load_plan(plan), 3))
        journal.close()
        assert len(journal.records) > 10 and not (out / RAW).exists()
        again = subprocess.run(CLI + ["acquire", "--device", url, "--plan", str(plan), "--out", str(out), "--resume"],
                               capture_output=True, text=True, timeout=HANG_SECONDS * 5)
        assert again.returncode == 0, again.stderr
    finally:
        sim.terminate()
        sim.wait(10)
        sim.stdout.close()
