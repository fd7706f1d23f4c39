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
"""

from __future__ import annotations

import itertools
import logging
import math
import time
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


class SettingError(UsdBrdfError, ValueError):
    """A device setting outside its allowed values."""


# --- transport ---------------------------------------------------------------------


class SerialTransport:
    """A pyserial line transport with one public, logged method: :meth:`query`."""

    def __init__(self, url: str, timeout: float = 0.5):
        self.url = url
        self.timeout = timeout
        self.port = self._open()

    def _open(self):
        try:
            return serial.serial_for_url(self.url, timeout=self.timeout, write_timeout=self.timeout,
                                         baudrate=115200)
        except (serial.SerialException, ValueError, OSError) as e:
            raise DeviceTimeout(f"{self.url}: cannot open the device: {e}") from None

    def reopen(self) -> None:
        """Close and open the port again (after a hang-up); raises DeviceTimeout if it will not open."""
        try:
            self.port.close()
        except (serial.SerialException, OSError) as e:  # the old port is gone already
            log.info("%s: closing the lost port: %s", self.url, e)
        self.port = self._open()
        log.warning("%s: reopened the link", self.url)

    def query(self, data: bytes, read: bool = True) -> bytes:
        """Write ``data``; return the next line read (``b""`` on timeout). Both are logged."""
        log.debug("%s << %r", self.url, data)
        self._write(data)
        if not read:
            return b""
        line = self._read()
        log.debug("%s >> %r", self.url, line)
        return line

    def read_line(self) -> bytes:
        """The next line (``b""`` on timeout), logged."""
        line = self._read()
        log.debug("%s >> %r", self.url, line)
        return line

    def discard_input(self) -> None:
        self.port.reset_input_buffer()

    def close(self) -> None:
        self.port.close()

    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
            self.port.flush()
        except (serial.SerialException, OSError) as e:
            raise DeviceTimeout(f"{self.url}: link lost while writing: {e}") from None

    def _read(self) -> bytes:
        try:
            return self.port.readline(MAX_LINE + 1)
        except (serial.SerialException, OSError) as e:
            raise DeviceTimeout(f"{self.url}: link lost while reading: {e}") from None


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


class Reflectometer:
    """A gonioreflectometer on a pyserial URL; see the module docstring."""

    def __init__(self, url: str, timeout: float = 0.5, retries: int = 6, backoff: float = 0.02,
                 transport: SerialTransport | None = None):
        self.url = url
        self.timeout = timeout
        self.retries = retries
        self.backoff = backoff
        self.transport = transport or SerialTransport(url, timeout)
        self._seq = itertools.count(1)
        self.commanded: dict[str, tuple[float, float]] = {}
        self.stats = {"commands": 0, "retries": 0, "stale": 0, "garbage": 0, "rehomed": 0, "reconnects": 0,
                      "wait_s": 0.0}

    def close(self) -> None:
        self.transport.close()

    # --- framing and retries ---------------------------------------------------

    def _exchange(self, verb: str, *args: str) -> Reply:
        """One command, retried until a fresh, intact reply arrives."""
        lost = None
        for attempt in range(self.retries + 1):
            seq = next(self._seq)
            self.stats["commands"] += 1
            t0 = time.perf_counter()
            try:
                reply = self._attempt(seq, verb, args)
            except DeviceTimeout as e:  # the link itself went (hang-up, unplugged adapter)
                reply, lost = None, e
            self.stats["wait_s"] += time.perf_counter() - t0
            if reply is not None:
                return reply
            self.stats["retries"] += 1
            log.info("%s: %s attempt %d got no valid reply; retrying", self.url, verb, attempt + 1)
            time.sleep(self.backoff * (2 ** attempt))
            if lost is not None:
                lost = self._reconnect()
            else:
                self.transport.discard_input()
        why = f"the link is lost ({lost})" if lost is not None else f"timeout {self.timeout} s each"
        raise DeviceTimeout(f"{self.url}: no valid reply to {verb} after {self.retries + 1} attempts ({why})")

    def _attempt(self, seq: int, verb: str, args: tuple[str, ...]) -> Reply | None:
        """Send once; the fresh, intact reply, or None after a timeout or a BAD_FRAME answer."""
        t0 = time.perf_counter()
        line = self.transport.query(Command(seq, verb, args).encode())
        while True:
            reply = self._parse(line, seq)
            if reply is not None:
                return None if (not reply.ok and reply.code == ErrorCode.BAD_FRAME) else reply
            if not line or time.perf_counter() > t0 + self.timeout:
                return None
            line = self.transport.read_line()

    def _reconnect(self) -> DeviceTimeout | None:
        """Reopen the transport after a lost link; the error if it will not open yet."""
        try:
            self.transport.reopen()
        except DeviceTimeout as e:
            return e
        self.stats["reconnects"] += 1
        return None

    def _parse(self, line: bytes, seq: int) -> Reply | None:
        """The reply to ``seq`` in ``line``, or None for garbage, partial or stale lines."""
        if not line:
            return None
        if not line.endswith(b"\n"):
            self.stats["garbage"] += 1
            return None
        try:
            reply = Reply.parse(unframe(line))
        except FrameError as e:
            self.stats["garbage"] += 1
            log.info("%s: discarded a bad line: %s", self.url, e)
            return None
        if reply.seq != seq and not (reply.seq == 0 and reply.code == ErrorCode.BAD_FRAME):
            self.stats["stale"] += 1
            log.info("%s: discarded a stale reply to #%d while waiting for #%d", self.url, reply.seq, seq)
            return None
        return reply

    def _call(self, verb: str, *args: str) -> Reply:
        """A command that re-homes and re-positions once if the device was reset."""
        reply = self._exchange(verb, *args)
        if not reply.ok and reply.code == ErrorCode.NOT_HOMED and verb != "HOME":
            log.warning("%s: device reports NOT_HOMED (reset?); re-homing", self.url)
            self.stats["rehomed"] += 1
            self._rehome()
            reply = self._exchange(verb, *args)
        if not reply.ok:
            raise DeviceError(self.url, verb, reply)
        return reply

    def _rehome(self) -> None:
        reply = self._exchange("HOME")
        if not reply.ok:
            raise DeviceError(self.url, "HOME", reply)
        for verb, (theta, phi) in self.commanded.items():
            again = self._exchange(verb, *_deg(theta, phi))
            if not again.ok:
                raise DeviceError(self.url, verb, again)

    # --- commands --------------------------------------------------------------

    def identify(self) -> Identity:
        f = self._call("IDN").fields
        if len(f) != 4:
            raise DeviceError(self.url, "IDN", Reply(0, False, code=0, name="BAD_IDN", message=" ".join(f)))
        return Identity(*f)

    def status(self) -> dict[str, str]:
        return dict(kv.split("=", 1) for kv in self._call("STATUS").fields if "=" in kv)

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
        f = self._call(verb, *_deg(theta, phi)).fields
        return math.radians(float(f[0])), math.radians(float(f[1]))

    def measure(self) -> Measurement:
        """One reading at the current arm positions."""
        reply = self._call("MEAS")
        kv = dict(x.split("=", 1) for x in reply.fields)
        try:
            src = [math.radians(float(x)) for x in kv["src"].split(",")]
            det = [math.radians(float(x)) for x in kv["det"].split(",")]
            values = tuple(float(x) for x in kv["v"].split(","))
            sigma = tuple(float(x) for x in kv["s"].split(","))
            return Measurement(kv["id"], src[0], src[1], det[0], det[1], values, sigma, kv["sat"] == "1")
        except (KeyError, ValueError, IndexError):
            raise DeviceError(self.url, "MEAS", Reply(reply.seq, False, code=0, name="BAD_REPLY",
                                                      message=" ".join(reply.fields)[:80])) from None


def _deg(theta: float, phi: float) -> tuple[str, str]:
    return fmt_angle(math.degrees(theta)), fmt_angle(math.degrees(phi))
