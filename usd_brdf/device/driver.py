"""The reflectometer driver: pyserial transport, retries, re-homing, validated settings.

Works over any pyserial URL: a tty path (``/dev/ttyUSB0``, the simulator's pty),
``socket://127.0.0.1:PORT``, or ``loop://`` in unit tests. Angles are radians in
this API and degrees on the wire (docs/device-protocol.md).

* :class:`SerialTransport` has one public method, :meth:`~SerialTransport.query`,
  which logs what it writes and reads and calls the backend's ``_write``/``_read``.
* :class:`Reflectometer` frames commands, discards stale replies by sequence number
  and garbage by CRC, retries with exponential back-off, re-homes and re-positions
  after a device reset (``NOT_HOMED``), and raises :class:`DeviceTimeout` when the
  device stops answering. Settings are validated and a bad value is rejected,
  never clipped.

Deadlines (docs/device-protocol.md, "The driver's timing rules"): the whole reply line
must arrive within ``timeout`` of sending its command (a device that drips bytes is
caught, not just one that is silent), and every command, and every sample (the moves
and the measurement, re-homing included; :meth:`Reflectometer.sample`), must finish
within ``sample_timeout``. A device that answers nothing at all is gone
(:class:`DeviceTimeout`, resumable); one that answers, but too slowly, in pieces, or
with replies out of range every time, is at fault (:class:`DeviceFault`).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from ..errors import UsdBrdfError
from .protocol import (
    MAX_LINE, PHI_RANGE_DEG, SETTINGS, THETA_RANGE_DEG, Command, ErrorCode, FrameError, Reply, fmt_angle, unframe,
)

log = logging.getLogger("usd_brdf.device")


class DeviceError(UsdBrdfError):
    """The device answered with an error reply."""

    def __init__(self, url: str, verb: str, reply: Reply):
        self.code, self.name, self.reply = reply.code, reply.name, reply
        super().__init__(f"{url}: {verb} failed: ERR {reply.code} {reply.name} {reply.message}".rstrip())


class DeviceTimeout(UsdBrdfError):
    """The device stopped answering (or the link is gone): resumable."""


class DeviceFault(DeviceError):
    """The device answers, but not within the deadlines, or with replies that fail their checks:
    a fault a retry did not cure (exit 6)."""

    def __init__(self, url: str, verb: str, message: str):
        self.code, self.name, self.reply = 0, "FAULT", Reply(0, False, code=0, name="FAULT", message=message)
        UsdBrdfError.__init__(self, f"{url}: {verb}: {message}")


class BadReply(ValueError):
    """A reply whose fields fail their checks (missing, malformed, non-finite, out of range)."""


class SettingError(UsdBrdfError, ValueError):
    """A device setting outside its allowed values."""


# --- transport ---------------------------------------------------------------------


class SerialTransport:
    """A pyserial line transport with one public, logged method: :meth:`query`."""

    #: The longest a single read blocks (s): deadlines are checked at least this often.
    POLL_S = 0.05

    def __init__(self, url: str, timeout: float = 0.5):
        self.url = url
        self.timeout = timeout
        self._buf = b""
        self.port = self._open()

    def _open(self):
        try:
            return serial.serial_for_url(self.url, timeout=min(self.timeout, self.POLL_S),
                                         write_timeout=self.timeout, baudrate=115200)
        except (serial.SerialException, ValueError, OSError) as e:
            raise DeviceTimeout(f"{self.url}: cannot open the device: {e}") from None

    def reopen(self) -> None:
        """Close and open the port again (after a hang-up); raises DeviceTimeout if it will not open."""
        try:
            self.port.close()
        except (serial.SerialException, OSError) as e:  # the old port is gone already
            log.info("%s: closing the lost port: %s", self.url, e)
        self._buf = b""
        self.port = self._open()
        log.warning("%s: reopened the link", self.url)

    def query(self, data: bytes, read: bool = True, deadline: float | None = None) -> bytes:
        """Write ``data``; return the next line read by ``deadline`` (:meth:`read_line`). Both are logged."""
        log.debug("%s << %r", self.url, data)
        self._write(data)
        if not read:
            return b""
        return self.read_line(deadline)

    def read_line(self, deadline: float | None = None) -> bytes:
        """The next whole line if all of it arrives by ``deadline`` (``time.monotonic()``; default:
        ``timeout`` from now); else what arrived of it (no line end; ``b""`` if nothing), logged."""
        deadline = time.monotonic() + self.timeout if deadline is None else deadline
        line = self._read(deadline)
        log.debug("%s >> %r", self.url, line)
        return line

    def discard_input(self) -> None:
        """Drop what has arrived, for at most :data:`POLL_S` (pyserial's own reset of a socket would
        read for ever from a device that never stops sending); stale lines left are dropped by number."""
        self._buf = b""
        stop = time.monotonic() + self.POLL_S
        try:
            while time.monotonic() < stop and (waiting := self.port.in_waiting):
                self.port.read(min(waiting, MAX_LINE + 1))
        except (serial.SerialException, OSError) as e:
            raise DeviceTimeout(f"{self.url}: link lost: {e}") from None

    def close(self) -> None:
        self.port.close()

    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
            self.port.flush()
        except (serial.SerialException, OSError) as e:
            raise DeviceTimeout(f"{self.url}: link lost while writing: {e}") from None

    def _read(self, deadline: float) -> bytes:
        while True:
            end = self._buf.find(b"\n")
            if end >= 0 or len(self._buf) > MAX_LINE:
                cut = end + 1 if end >= 0 else len(self._buf)
                line, self._buf = self._buf[:cut], self._buf[cut:]
                return line
            if time.monotonic() >= deadline:
                line, self._buf = self._buf, b""
                return line  # a partial line (or nothing): the deadline passed
            try:
                chunk = self.port.read(min(max(self.port.in_waiting, 1), MAX_LINE + 1))
            except (serial.SerialException, OSError) as e:
                raise DeviceTimeout(f"{self.url}: link lost while reading: {e}") from None
            self._buf += chunk


# --- settings ----------------------------------------------------------------------


def strict_range(value, lo, hi, kind=int):
    """``value`` as ``kind`` if it lies in [lo, hi]; otherwise :class:`SettingError` (never clipped)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and value != int(value)):
        raise SettingError(f"expected {kind.__name__} in [{lo}, {hi}], got {value!r}")
    if not (lo <= value <= hi) or not math.isfinite(value):
        raise SettingError(f"{value!r} outside [{lo}, {hi}]")
    return kind(value)


# --- the driver --------------------------------------------------------------------


@dataclass(frozen=True)
class Identity:
    vendor: str
    model: str
    serial: str
    firmware: str

    def __str__(self) -> str:
        return f"{self.vendor} {self.model} {self.serial} fw {self.firmware}"


@dataclass(frozen=True)
class Measurement:
    """One reading: where the arms really were (radians) and f with its sigma (1/sr)."""

    id: str
    theta_i: float
    phi_i: float
    theta_o: float
    phi_o: float
    values: tuple[float, ...]
    sigma: tuple[float, ...]
    saturated: bool


#: Default bound (s) on one command with its retries, and on one sample (moves + measurement).
SAMPLE_TIMEOUT = 5.0
#: A value below ``-NEGATIVE_SIGMAS * sigma`` (and below -1e-12) is not noise: the reply is refused.
NEGATIVE_SIGMAS = 5.0


class Reflectometer:
    """A gonioreflectometer on a pyserial URL; see the module docstring."""

    def __init__(self, url: str, timeout: float = 0.5, retries: int = 6, backoff: float = 0.02,
                 transport: SerialTransport | None = None, sample_timeout: float = SAMPLE_TIMEOUT):
        self.url = url
        self.timeout = strict_range(timeout, 1e-3, 3600.0, float)
        self.sample_timeout = strict_range(sample_timeout, 1e-3, 86400.0, float)
        self.retries = retries
        self.backoff = backoff
        self.transport = transport or SerialTransport(url, timeout)
        self._seq = itertools.count(1)
        self._deadline: float | None = None   # of the sample in progress (time.monotonic())
        self._sample_heard: list[str] = []    # what the sample's commands heard that was not their reply
        self.commanded: dict[str, tuple[float, float]] = {}
        self.stats = {"commands": 0, "retries": 0, "stale": 0, "garbage": 0, "rehomed": 0, "reconnects": 0,
                      "bad_replies": 0, "wait_s": 0.0}

    def close(self) -> None:
        self.transport.close()

    # --- framing and retries ---------------------------------------------------

    @contextlib.contextmanager
    def sample(self):
        """One sample's commands (moves, measurement, any re-homing) must finish within ``sample_timeout``."""
        self._deadline = time.monotonic() + self.sample_timeout
        self._sample_heard = []
        try:
            yield
        finally:
            self._deadline = None

    def _exchange(self, verb: str, *args: str, check: Callable[[Reply], object] | None = None) -> Reply:
        """One command, retried until a fresh, intact reply arrives (that passes ``check`` if it is OK).

        Ends by the sample's deadline, or ``sample_timeout`` from now outside a sample: silence all
        along raises :class:`DeviceTimeout`; late, partial or refused replies :class:`DeviceFault`."""
        lost, heard, why_bad = None, [], None
        deadline = self._deadline if self._deadline is not None else time.monotonic() + self.sample_timeout
        attempts = 0
        for attempt in range(self.retries + 1):
            if time.monotonic() >= deadline:
                break
            attempts += 1
            seq = next(self._seq)
            self.stats["commands"] += 1
            t0 = time.perf_counter()
            try:
                reply = self._attempt(seq, verb, args, min(deadline, time.monotonic() + self.timeout), heard)
            except DeviceTimeout as e:  # the link itself went (hang-up, unplugged adapter)
                reply, lost = None, e
            self.stats["wait_s"] += time.perf_counter() - t0
            if reply is not None and reply.ok and check is not None:
                try:
                    check(reply)
                except BadReply as e:
                    self.stats["bad_replies"] += 1
                    why_bad = str(e)
                    log.warning("%s: %s reply refused: %s", self.url, verb, e)
                    reply = None
            if reply is not None:
                if self._deadline is not None:
                    self._sample_heard.extend(heard)
                return reply
            self.stats["retries"] += 1
            log.info("%s: %s attempt %d got no valid reply; retrying", self.url, verb, attempt + 1)
            time.sleep(max(0.0, min(self.backoff * (2 ** attempt), deadline - time.monotonic())))
            if lost is not None:
                lost = self._reconnect()
            else:
                try:
                    self.transport.discard_input()
                except DeviceTimeout as e:
                    lost = e
        if lost is not None:
            raise DeviceTimeout(f"{self.url}: no valid reply to {verb} after {attempts} attempts "
                                f"(the link is lost ({lost}))")
        if why_bad is not None:
            raise DeviceFault(self.url, verb, f"reply refused after {attempts} attempts: {why_bad}")
        if not heard and self._deadline is not None and time.monotonic() >= deadline:
            heard = list(self._sample_heard)  # the sample's earlier, slow commands used up its time
        if heard:
            raise DeviceFault(self.url, verb, f"no complete, valid reply within the deadlines after {attempts} "
                                              f"attempts ({heard[-1]}; reply timeout {self.timeout:g} s, "
                                              f"sample timeout {self.sample_timeout:g} s)")
        raise DeviceTimeout(f"{self.url}: no valid reply to {verb} after {attempts} attempts "
                            f"(timeout {self.timeout:g} s each)")

    def _attempt(self, seq: int, verb: str, args: tuple[str, ...], deadline: float, heard: list[str]) -> Reply | None:
        """Send once; the fresh, intact reply by ``deadline``, or None after a timeout or a BAD_FRAME answer.

        What was heard that was not the reply (a partial line, a stale or damaged one) is noted in ``heard``."""
        line = self.transport.query(Command(seq, verb, args).encode(), deadline=deadline)
        while True:
            reply = self._parse(line, seq, heard)
            if reply is not None:
                if not reply.ok and reply.code == ErrorCode.BAD_FRAME:
                    heard.append("the device reported a damaged command")
                    return None
                return reply
            if not line or time.monotonic() >= deadline:
                return None
            line = self.transport.read_line(deadline)

    def _reconnect(self) -> DeviceTimeout | None:
        """Reopen the transport after a lost link; the error if it will not open yet."""
        try:
            self.transport.reopen()
        except DeviceTimeout as e:
            return e
        self.stats["reconnects"] += 1
        return None

    def _parse(self, line: bytes, seq: int, heard: list[str] | None = None) -> Reply | None:
        """The reply to ``seq`` in ``line``, or None for garbage, partial or stale lines (noted in ``heard``)."""
        heard = [] if heard is None else heard
        if not line:
            return None
        if not line.endswith(b"\n"):
            self.stats["garbage"] += 1
            heard.append(f"only {len(line)} bytes of a reply line arrived in time")
            return None
        try:
            reply = Reply.parse(unframe(line))
        except FrameError as e:
            self.stats["garbage"] += 1
            heard.append(f"a bad line: {e}")
            log.info("%s: discarded a bad line: %s", self.url, e)
            return None
        if reply.seq != seq and not (reply.seq == 0 and reply.code == ErrorCode.BAD_FRAME):
            self.stats["stale"] += 1
            heard.append(f"a late reply to #{reply.seq} while waiting for #{seq}")
            log.info("%s: discarded a stale reply to #%d while waiting for #%d", self.url, reply.seq, seq)
            return None
        return reply

    def _call(self, verb: str, *args: str, check: Callable[[Reply], object] | None = None) -> Reply:
        """A command that re-homes and re-positions once if the device was reset."""
        reply = self._exchange(verb, *args, check=check)
        if not reply.ok and reply.code == ErrorCode.NOT_HOMED and verb != "HOME":
            log.warning("%s: device reports NOT_HOMED (reset?); re-homing", self.url)
            self.stats["rehomed"] += 1
            self._rehome()
            reply = self._exchange(verb, *args, check=check)
        if not reply.ok:
            raise DeviceError(self.url, verb, reply)
        return reply

    def _rehome(self) -> None:
        reply = self._exchange("HOME")
        if not reply.ok:
            raise DeviceError(self.url, "HOME", reply)
        for verb, (theta, phi) in self.commanded.items():
            again = self._exchange(verb, *_deg(theta, phi), check=_position_reply)
            if not again.ok:
                raise DeviceError(self.url, verb, again)

    # --- commands --------------------------------------------------------------

    def identify(self) -> Identity:
        return Identity(*self._call("IDN", check=_idn_reply).fields)

    def status(self) -> dict[str, str]:
        return _status_reply(self._call("STATUS", check=_status_reply))

    def home(self) -> None:
        self._call("HOME")
        self.commanded.clear()

    def set(self, name: str, value) -> None:
        """A device setting, validated here first: a bad value is rejected, never clipped."""
        if name not in SETTINGS:
            raise SettingError(f"unknown setting {name!r}; known: {sorted(SETTINGS)}")
        value = strict_range(value, *SETTINGS[name])
        self._call("SET", name, str(value))

    def move_source(self, theta_i: float, phi_i: float) -> tuple[float, float]:
        """Move the source to (theta_i, phi_i) radians; returns the position reached."""
        return self._move("SRC", theta_i, phi_i)

    def move_detector(self, theta_o: float, phi_o: float) -> tuple[float, float]:
        """Move the detector to (theta_o, phi_o) radians; returns the position reached."""
        return self._move("DET", theta_o, phi_o)

    def _move(self, verb, theta, phi):
        theta = strict_range(theta, *(math.radians(x) for x in THETA_RANGE_DEG), float)
        phi = strict_range(phi, *(math.radians(x) for x in PHI_RANGE_DEG), float)
        self.commanded[verb] = (theta, phi)
        return _position_reply(self._call(verb, *_deg(theta, phi), check=_position_reply))

    def measure(self) -> Measurement:
        """One reading at the current arm positions; a reply that fails :func:`parse_measurement` is
        retried, then a :class:`DeviceFault` naming the field."""
        return parse_measurement(self._call("MEAS", check=parse_measurement))


# --- reply checks: each raises BadReply naming the field -------------------------------


def _number(field: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise BadReply(f"field {field} is not a number ({text[:40]!r})") from None
    if not math.isfinite(value):
        raise BadReply(f"field {field} is {value} (must be finite)")
    return value


def _angles(field: str, text: str) -> tuple[float, float]:
    """A ``theta,phi`` pair in degrees on the wire (finite, in the arms' ranges) as radians."""
    parts = text.split(",")
    if len(parts) != 2:
        raise BadReply(f"field {field} has {len(parts)} values, expected theta,phi ({text[:40]!r})")
    return _angle_pair(field, *parts)


def _angle_pair(field: str, theta_text: str, phi_text: str) -> tuple[float, float]:
    theta, phi = _number(f"{field} theta", theta_text), _number(f"{field} phi", phi_text)
    if not THETA_RANGE_DEG[0] <= theta <= THETA_RANGE_DEG[1]:
        raise BadReply(f"field {field} theta is {theta} deg, outside [{THETA_RANGE_DEG[0]:g}, {THETA_RANGE_DEG[1]:g}]")
    if not PHI_RANGE_DEG[0] <= phi <= PHI_RANGE_DEG[1]:
        raise BadReply(f"field {field} phi is {phi} deg, outside [{PHI_RANGE_DEG[0]:g}, {PHI_RANGE_DEG[1]:g}]")
    return math.radians(theta), math.radians(phi)


def _position_reply(reply: Reply) -> tuple[float, float]:
    """A move's reply: the position reached, ``<theta> <phi>`` degrees, as radians."""
    if len(reply.fields) != 2:
        raise BadReply(f"a move's reply has {len(reply.fields)} fields, expected <theta> <phi> "
                       f"({' '.join(reply.fields)[:60]!r})")
    return _angle_pair("position", *reply.fields)


def _idn_reply(reply: Reply) -> None:
    if len(reply.fields) != 4:
        raise BadReply(f"IDN reply has {len(reply.fields)} fields, expected <vendor> <model> <serial> <firmware> "
                       f"({' '.join(reply.fields)[:60]!r})")


#: Most channels a device may report (a 40-band spectral instrument).
MAX_CHANNELS = 40


def _status_reply(reply: Reply) -> dict[str, str]:
    status = dict(kv.split("=", 1) for kv in reply.fields if "=" in kv)
    channels = status.get("channels", "R,G,B").split(",")
    if not 1 <= len(channels) <= MAX_CHANNELS or not all(c.isprintable() and c for c in channels):
        raise BadReply(f"field channels is {status.get('channels', '')[:60]!r} (1 to {MAX_CHANNELS} names)")
    return status


def parse_measurement(reply: Reply) -> Measurement:
    """A MEAS reply's fields, checked: every field present once, positions finite and in range, values
    finite and not negative beyond noise (:data:`NEGATIVE_SIGMAS`), sigma finite and non-negative, one
    sigma per value, ``sat`` 0 or 1. Raises :class:`BadReply` naming the field."""
    kv: dict[str, str] = {}
    for item in reply.fields:
        key, eq, value = item.partition("=")
        if not eq:
            raise BadReply(f"field {item[:40]!r} is not KEY=VALUE")
        if key in kv:
            raise BadReply(f"field {key} appears twice")
        kv[key] = value
    missing = [k for k in ("id", "src", "det", "sat", "v", "s") if k not in kv]
    if missing:
        raise BadReply(f"field {missing[0]} is missing (reply: {' '.join(reply.fields)[:60]!r})")
    if not kv["id"] or not kv["id"].isprintable():
        raise BadReply(f"field id is {kv['id'][:40]!r} (empty or not printable)")
    if kv["sat"] not in ("0", "1"):
        raise BadReply(f"field sat is {kv['sat'][:20]!r}, expected 0 or 1")
    src, det = _angles("src", kv["src"]), _angles("det", kv["det"])
    values = tuple(_number("v", x) for x in kv["v"].split(","))
    sigma = tuple(_number("s", x) for x in kv["s"].split(","))
    if len(values) != len(sigma) or len(values) > MAX_CHANNELS:
        raise BadReply(f"field s has {len(sigma)} values for {len(values)} in v")
    for k, (v, s) in enumerate(zip(values, sigma)):
        if s < 0:
            raise BadReply(f"field s[{k}] is {s} (negative)")
        if v < -max(NEGATIVE_SIGMAS * s, 1e-12):
            raise BadReply(f"field v[{k}] is {v}, negative beyond noise (sigma {s})")
    return Measurement(kv["id"], *src, *det, values, sigma, kv["sat"] == "1")


def _deg(theta: float, phi: float) -> tuple[str, str]:
    return fmt_angle(math.degrees(theta)), fmt_angle(math.degrees(phi))
